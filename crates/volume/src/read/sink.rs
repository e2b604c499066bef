//! Where a reader's decoded bytes go: the whole-volume [`Sink`] that turns
//! them into native samples, and the length errors every reader reports
//! against what the dims need.

use super::progress::Progress;
use super::ReadOptions;
use crate::{voxel_count, FileError, Result, Samples, Volume, VoxelType};
use std::path::Path;

/// Bytes that `dims` voxels of type `vt` take, or an error naming `path`
/// when the dims are zero or too large.
pub(crate) fn need_bytes(dims: [usize; 3], vt: VoxelType, path: &Path) -> Result<usize> {
    // voxel_count keeps the count ≤ isize::MAX / 8, so this cannot overflow.
    Ok(voxel_count(dims, path)? * vt.size())
}

/// Collects the stored values of a volume from bytes in any chunking,
/// converting them to native order; it holds exactly the bytes the dims need.
pub(crate) struct Sink {
    samples: Samples,
    vt: VoxelType,
    big: bool,
    dims: [usize; 3],
    need: usize,
    got: usize,
    carry: [u8; 8],
    carry_len: usize,
    progress: Progress,
}

impl Sink {
    /// A sink for `dims` voxels of type `vt`, stored big-endian when `big`;
    /// the dims are checked and the memory reserved before any data is read.
    pub(crate) fn new(
        dims: [usize; 3],
        vt: VoxelType,
        big: bool,
        path: &Path,
        opts: &ReadOptions,
    ) -> Result<Sink> {
        let n = voxel_count(dims, path)?;
        // voxel_count keeps n ≤ isize::MAX / 8, so this cannot overflow.
        let need = n * vt.size();
        let fail = || {
            FileError::new(
                path,
                format!(
                    "cannot allocate {need} bytes for {}x{}x{} {} voxels",
                    dims[0],
                    dims[1],
                    dims[2],
                    vt.name()
                ),
            )
        };
        macro_rules! alloc {
            ($var:ident) => {{
                let mut v = Vec::new();
                v.try_reserve_exact(n).map_err(|_| fail())?;
                Samples::$var(v)
            }};
        }
        let samples = match vt {
            VoxelType::U8 => alloc!(U8),
            VoxelType::I8 => alloc!(I8),
            VoxelType::U16 => alloc!(U16),
            VoxelType::I16 => alloc!(I16),
            VoxelType::U32 => alloc!(U32),
            VoxelType::I32 => alloc!(I32),
            VoxelType::F32 => alloc!(F32),
            VoxelType::F64 => alloc!(F64),
        };
        Ok(Sink {
            samples,
            vt,
            big,
            dims,
            need,
            got: 0,
            carry: [0; 8],
            carry_len: 0,
            progress: Progress::new(need as u64, path, opts),
        })
    }

    /// Bytes the dims need in all.
    pub(crate) fn need(&self) -> usize {
        self.need
    }

    /// Bytes still to come.
    pub(crate) fn remaining(&self) -> usize {
        self.need - self.got
    }

    /// "256x256x113 int16", for messages.
    pub(crate) fn what(&self) -> String {
        format!(
            "{}x{}x{} {}",
            self.dims[0],
            self.dims[1],
            self.dims[2],
            self.vt.name()
        )
    }

    /// Appends bytes; anything past what the dims need is dropped (callers
    /// check lengths before and report excess themselves).
    pub(crate) fn push(&mut self, data: &[u8]) {
        let mut data = &data[..data.len().min(self.remaining())];
        self.got += data.len();
        self.progress.inc(data.len() as u64);
        let size = self.vt.size();
        if self.carry_len > 0 {
            let take = (size - self.carry_len).min(data.len());
            self.carry[self.carry_len..self.carry_len + take].copy_from_slice(&data[..take]);
            self.carry_len += take;
            data = &data[take..];
            if self.carry_len == size {
                let one = self.carry;
                extend(&mut self.samples, &one[..size], self.big);
                self.carry_len = 0;
            }
        }
        let whole = data.len() / size * size;
        extend(&mut self.samples, &data[..whole], self.big);
        let rest = &data[whole..];
        self.carry[..rest.len()].copy_from_slice(rest);
        self.carry_len += rest.len();
    }

    /// The samples, once every byte has come.
    pub(crate) fn finish(self, path: &Path) -> Result<Samples> {
        if self.got != self.need {
            return Err(short(path, self.need, self.got, &self.what()));
        }
        Ok(self.samples)
    }
}

/// Where a reader puts the bytes of a volume's data, in storage order: the
/// whole volume ([`Sink`]) or a box of it ([`super::boxed::BoxSink`]).
pub(crate) trait ByteSink {
    /// Appends the next bytes of the data.
    fn push(&mut self, data: &[u8]);
}

impl ByteSink for Sink {
    fn push(&mut self, data: &[u8]) {
        Sink::push(self, data)
    }
}

/// Converts whole elements of `bytes` and appends them.
fn extend(samples: &mut Samples, bytes: &[u8], big: bool) {
    macro_rules! conv {
        ($v:expr, $t:ty, $n:literal) => {{
            let it = bytes.chunks_exact($n).map(|c| {
                let mut a = [0u8; $n];
                a.copy_from_slice(c);
                a
            });
            if big {
                $v.extend(it.map(<$t>::from_be_bytes))
            } else {
                $v.extend(it.map(<$t>::from_le_bytes))
            }
        }};
    }
    match samples {
        Samples::U8(v) => v.extend_from_slice(bytes),
        Samples::I8(v) => v.extend(bytes.iter().map(|&b| b as i8)),
        Samples::U16(v) => conv!(v, u16, 2),
        Samples::I16(v) => conv!(v, i16, 2),
        Samples::U32(v) => conv!(v, u32, 4),
        Samples::I32(v) => conv!(v, i32, 4),
        Samples::F32(v) => conv!(v, f32, 4),
        Samples::F64(v) => conv!(v, f64, 8),
    }
}

/// The error for data that ends before the dims are filled.
pub(crate) fn short(path: &Path, need: usize, got: usize, what: &str) -> FileError {
    FileError::new(
        path,
        format!("data ends early: {what} needs {need} bytes, found {got}"),
    )
}

/// The error for data longer than the dims need.
pub(crate) fn long(path: &Path, need: usize, found: &str, what: &str) -> FileError {
    FileError::new(
        path,
        format!("data is longer than the dims say: {what} needs {need} bytes, found {found}"),
    )
}

/// Checks that `len` bytes of data (a file less its header) are exactly what
/// the sink needs, before anything is allocated or read.
pub(crate) fn check_len(path: &Path, len: u64, need: usize, what: &str) -> Result<()> {
    use std::cmp::Ordering::*;
    match len.cmp(&(need as u64)) {
        Less => Err(short(path, need, len as usize, what)),
        Greater => Err(long(path, need, &len.to_string(), what)),
        Equal => Ok(()),
    }
}

/// The volume for a reader's result: `extent = dims × spacing`.
pub(crate) fn volume(dims: [usize; 3], spacing: [f64; 3], samples: Samples, path: &Path) -> Volume {
    Volume {
        dims,
        spacing,
        extent: crate::extent_of(dims, spacing),
        samples,
        path: path.to_path_buf(),
    }
}
