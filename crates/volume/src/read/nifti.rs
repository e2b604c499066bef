//! NIfTI-1 single files (`.nii`, `.nii.gz`): the 348-byte header (either
//! byte order, told by `sizeof_hdr`), the data at `vox_offset`, stored
//! values kept before `scl_slope`/`scl_inter` (docs/design.md: stored units).

use super::boxed::{read_parts, stream_from, BoxSink, Part, Region};
use super::files::open_file;
use super::inflate::check_inflatable;
use super::sink::{check_len, need_bytes, volume, Sink};
use super::streams::{fill_from, skip, Codec, CHUNK};
use super::{Header, ReadOptions};
use crate::{FileError, Orientation, Result, Samples, Space, Volume, VoxelType};
use std::io::{BufReader, Read};
use std::path::Path;

const HEADER: usize = 348;

fn datatype(code: i16) -> std::result::Result<VoxelType, &'static str> {
    Ok(match code {
        2 => VoxelType::U8,
        4 => VoxelType::I16,
        8 => VoxelType::I32,
        16 => VoxelType::F32,
        64 => VoxelType::F64,
        256 => VoxelType::I8,
        512 => VoxelType::U16,
        768 => VoxelType::U32,
        1 => return Err("binary"),
        32 => return Err("complex64"),
        128 => return Err("rgb24"),
        1024 => return Err("int64"),
        1280 => return Err("uint64"),
        1536 => return Err("float128"),
        1792 => return Err("complex128"),
        2048 => return Err("complex256"),
        2304 => return Err("rgba32"),
        _ => return Err("unknown"),
    })
}

/// What the header says.
struct Parsed {
    dims: [usize; 3],
    spacing: [f64; 3],
    vt: VoxelType,
    big: bool,
    gz: bool,
    /// Where the data begin (in the decompressed stream for `.gz`).
    vox: u64,
    /// The file's length.
    len: u64,
    /// From the sform, else the qform (RAS), when their code is set.
    orientation: Option<Orientation>,
}

/// The header's dims, type and spacing (for `.nii.gz`, only the header is
/// inflated).
pub(crate) fn header(path: &Path) -> Result<Header> {
    let (p, _) = parse(path)?;
    let mut h = Header::of_grid(p.dims, p.vt, p.spacing);
    h.orientation = p.orientation;
    Ok(h)
}

/// Reads the header; returns what it says and the stream just after it.
fn parse(path: &Path) -> Result<(Parsed, Box<dyn Read>)> {
    let gz = path
        .file_name()
        .is_some_and(|n| n.to_string_lossy().to_ascii_lowercase().ends_with(".gz"));
    let (file, len) = open_file(path)?;
    let reader = BufReader::with_capacity(CHUNK, file);
    let mut src: Box<dyn Read> = if gz {
        Box::new(flate2::bufread::MultiGzDecoder::new(reader))
    } else {
        Box::new(reader)
    };

    let mut h = [0u8; HEADER];
    let mut got = 0;
    while got < HEADER {
        match src.read(&mut h[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) if gz && e.kind() == std::io::ErrorKind::UnexpectedEof => {
                return Err(FileError::new(path, "truncated gzip stream"))
            }
            Err(e) if gz => return Err(FileError::new(path, format!("corrupt gzip stream: {e}"))),
            Err(e) => return Err(FileError::io(path, &e)),
        }
    }
    if got < HEADER {
        return Err(FileError::new(
            path,
            format!("not a NIfTI-1 file: {got} bytes, shorter than the 348-byte header"),
        ));
    }
    let big = match (
        i32::from_le_bytes([h[0], h[1], h[2], h[3]]),
        i32::from_be_bytes([h[0], h[1], h[2], h[3]]),
    ) {
        (348, _) => false,
        (_, 348) => true,
        (540, _) | (_, 540) => {
            return Err(FileError::new(path, "a NIfTI-2 file: only NIfTI-1 is read"))
        }
        (n, _) => {
            return Err(FileError::new(
                path,
                format!("not a NIfTI-1 file: sizeof_hdr is {n}, not 348"),
            ))
        }
    };
    let i16_at = |o: usize| {
        let b = [h[o], h[o + 1]];
        if big {
            i16::from_be_bytes(b)
        } else {
            i16::from_le_bytes(b)
        }
    };
    let f32_at = |o: usize| {
        let b = [h[o], h[o + 1], h[o + 2], h[o + 3]];
        if big {
            f32::from_be_bytes(b)
        } else {
            f32::from_le_bytes(b)
        }
    };
    match &h[344..348] {
        b"n+1\0" => {}
        b"ni1\0" => {
            return Err(FileError::new(
                path,
                "a NIfTI .hdr/.img pair header: only single-file .nii is read",
            ))
        }
        _ => return Err(FileError::new(path, "not a NIfTI-1 file: no `n+1` magic")),
    }
    let ndim = i16_at(40);
    if !(1..=7).contains(&ndim) {
        return Err(FileError::new(
            path,
            format!("dim[0] = {ndim}: not between 1 and 7"),
        ));
    }
    if ndim < 3 {
        return Err(FileError::new(
            path,
            format!("dim[0] = {ndim}: only 3-D volumes are read"),
        ));
    }
    let mut dims = [1usize; 3];
    for k in 1..=ndim as usize {
        let d = i16_at(40 + 2 * k);
        if d < 1 {
            return Err(FileError::new(
                path,
                format!("dim[{k}] = {d}: not positive"),
            ));
        }
        if k <= 3 {
            dims[k - 1] = d as usize;
        } else if d != 1 {
            return Err(FileError::new(
                path,
                format!("dim[{k}] = {d}: only 3-D volumes are read (one time point)"),
            ));
        }
    }
    let code = i16_at(70);
    let vt = datatype(code).map_err(|name| {
        FileError::new(
            path,
            format!(
                "datatype {code} ({name}) is not read (uint8, int8, int16, uint16, int32, uint32, float32, float64)"
            ),
        )
    })?;
    let mut spacing = [1.0f64; 3];
    for (k, s) in spacing.iter_mut().enumerate() {
        let p = f32_at(76 + 4 * (k + 1)) as f64;
        // Checked as the other formats' spacings are (the sign is ignored).
        if !(p.is_finite() && p != 0.0) {
            return Err(FileError::new(
                path,
                format!(
                    "pixdim[{}] = {p}: a spacing must be a non-zero finite number",
                    k + 1
                ),
            ));
        }
        *s = p.abs();
    }
    let vox = f32_at(108);
    if !vox.is_finite() || vox < HEADER as f32 || vox.fract() != 0.0 || vox > 1e12 {
        return Err(FileError::new(
            path,
            format!("vox_offset {vox} is not a whole number of bytes ≥ 348"),
        ));
    }
    let vox = vox as u64;
    // The voxel-to-RAS map: the sform's rows when `sform_code > 0`, else
    // the qform's quaternion `(a, b, c, d)`, `a = √(1 − b² − c² − d²)`,
    // with axis k's direction times `qfac = pixdim[0]` (±1) when
    // `qform_code > 0`; neither: the file declares no orientation.
    let orientation = if i16_at(254) > 0 {
        let row = |o: usize| [0, 1, 2].map(|c| f32_at(o + 4 * c) as f64);
        let (rx, ry, rz) = (row(280), row(296), row(312));
        Some(Orientation {
            space: Space::Ras,
            axes: std::array::from_fn(|a| [rx[a], ry[a], rz[a]]),
            source: "the NIfTI sform",
        })
    } else if i16_at(252) > 0 {
        let [b, c, d] = [256, 260, 264].map(|o| f32_at(o) as f64);
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let r = [
            [
                a * a + b * b - c * c - d * d,
                2.0 * (b * c - a * d),
                2.0 * (b * d + a * c),
            ],
            [
                2.0 * (b * c + a * d),
                a * a + c * c - b * b - d * d,
                2.0 * (c * d - a * b),
            ],
            [
                2.0 * (b * d - a * c),
                2.0 * (c * d + a * b),
                a * a + d * d - c * c - b * b,
            ],
        ];
        let qfac = if f32_at(76) < 0.0 { -1.0 } else { 1.0 };
        let scale = [1.0, 1.0, qfac];
        Some(Orientation {
            space: Space::Ras,
            axes: std::array::from_fn(|a| [0, 1, 2].map(|row| r[row][a] * scale[a])),
            source: "the NIfTI qform",
        })
    } else {
        None
    };
    let p = Parsed {
        dims,
        spacing,
        vt,
        big,
        gz,
        vox,
        len,
        orientation,
    };
    Ok((p, src))
}

pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    let (p, mut src) = parse(path)?;
    let Parsed {
        dims,
        spacing,
        vt,
        big,
        gz,
        vox,
        len,
        ..
    } = p;
    let codec = if gz { Codec::Gzip } else { Codec::Raw };
    let need = need_bytes(dims, vt, path)?;
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    if gz {
        check_inflatable(path, len, need, &what)?;
    } else {
        check_len(path, len.saturating_sub(vox), need, &what)?;
    }
    skip(&mut src, vox - HEADER as u64, path, codec)?;
    let mut sink = Sink::new(dims, vt, big, path, opts)?;
    fill_from(&mut src, &mut sink, path, codec)?;
    Ok(volume(dims, spacing, sink.finish(path)?, path))
}

/// The box `[lo, hi)`, with the same checks as [`read`]: `.nii` data are
/// read row by row at their offsets; `.nii.gz` is inflated as a stream,
/// keeping only the box.
pub(crate) fn read_box(
    path: &Path,
    lo: [usize; 3],
    hi: [usize; 3],
    opts: &ReadOptions,
) -> Result<(Header, Samples)> {
    let (p, mut src) = parse(path)?;
    let region = Region::new(path, p.dims, lo, hi, p.vt)?;
    let header = Header::of_grid(p.dims, p.vt, p.spacing);
    let need = need_bytes(p.dims, p.vt, path)?;
    let what = format!("{}x{}x{} {}", p.dims[0], p.dims[1], p.dims[2], p.vt.name());
    if p.gz {
        check_inflatable(path, p.len, need, &what)?;
        skip(&mut src, p.vox - HEADER as u64, path, Codec::Gzip)?;
        let mut sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
        stream_from(&mut src, &mut sink, path, Codec::Gzip)?;
        return Ok((header, sink.finish(path)?));
    }
    drop(src);
    check_len(path, p.len.saturating_sub(p.vox), need, &what)?;
    let mut sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
    let part = Part {
        file: path.to_path_buf(),
        offset: p.vox,
        len: need as u64,
    };
    read_parts(&[part], &mut sink)?;
    Ok((header, sink.finish(path)?))
}
