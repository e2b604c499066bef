//! What every reader shares: opening files, the sample sink that converts
//! bytes to native values, streaming with exact length checks, inflating,
//! the progress bar, and header-line helpers.

use super::ReadOptions;
use crate::{voxel_count, FileError, Result, Samples, Volume, VoxelType};
use flate2::{Decompress, FlushDecompress, Status};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fs::File;
use std::io::{IsTerminal, Read};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Bytes read or converted per step; big enough to be fast, small enough to
/// keep the progress bar alive.
pub(crate) const CHUNK: usize = 1 << 20;

/// A largest-possible inflate ratio (deflate tops out near 1032:1), used to
/// refuse a stream that cannot hold the data before allocating for it.
const MAX_INFLATE_RATIO: u64 = 1100;

/// Opens `path` for reading and returns it with its length; a directory or a
/// missing file is one clear error.
pub(crate) fn open_file(path: &Path) -> Result<(File, u64)> {
    let file = File::open(path).map_err(|e| FileError::io(path, &e))?;
    let meta = file.metadata().map_err(|e| FileError::io(path, &e))?;
    if meta.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    Ok((file, meta.len()))
}

/// Reads the first `limit` bytes of `path` (all of it when shorter).
pub(crate) fn read_head(path: &Path, limit: usize) -> Result<Vec<u8>> {
    let (file, len) = open_file(path)?;
    let mut buf = Vec::new();
    // Exactly what will be read: growing as it goes would double the
    // buffer past `limit`.
    buf.try_reserve_exact(len.min(limit as u64) as usize)
        .map_err(|_| FileError::new(path, format!("cannot allocate {limit} bytes to read it")))?;
    file.take(limit as u64)
        .read_to_end(&mut buf)
        .map_err(|e| FileError::io(path, &e))?;
    Ok(buf)
}

/// Reads all of `path`; the length comes from the file system, so the
/// allocation is bounded by what is really there.
pub(crate) fn read_all(path: &Path) -> Result<Vec<u8>> {
    let (mut file, len) = open_file(path)?;
    let mut buf = Vec::new();
    buf.try_reserve_exact(len as usize)
        .map_err(|_| FileError::new(path, format!("cannot allocate {len} bytes to read it")))?;
    file.read_to_end(&mut buf)
        .map_err(|e| FileError::io(path, &e))?;
    Ok(buf)
}

/// `path` resolved against the folder of `base` (a header or descriptor).
pub(crate) fn relative_to(base: &Path, path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.parent().unwrap_or(Path::new("")).join(p)
    }
}

/// A progress bar that stays hidden unless the read is still going after a
/// second and stderr is a terminal.
pub(crate) struct Progress {
    bar: ProgressBar,
    start: Instant,
    armed: bool,
}

impl Progress {
    fn new(total: u64, path: &Path, opts: &ReadOptions) -> Progress {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        if let Ok(style) =
            ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} {eta}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        let name = path.file_name().unwrap_or(path.as_os_str());
        bar.set_message(format!("reading {}", name.to_string_lossy()));
        Progress {
            bar,
            start: Instant::now(),
            armed: opts.progress,
        }
    }

    fn inc(&mut self, n: u64) {
        self.bar.inc(n);
        if self.armed && self.start.elapsed() > Duration::from_secs(1) {
            self.armed = false;
            if std::io::stderr().is_terminal() {
                self.bar.set_draw_target(ProgressDrawTarget::stderr());
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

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

/// How a byte stream is encoded, for error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Codec {
    /// Bytes as they are on disk.
    Raw,
    /// A gzip stream.
    Gzip,
}

/// Reads until `buf` is full or the stream ends; returns the count.
pub(crate) fn read_full(src: &mut dyn Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match src.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// A read error of a stream as the error of `path`.
pub(crate) fn stream_error(path: &Path, codec: Codec, e: &std::io::Error) -> FileError {
    match codec {
        Codec::Raw => FileError::io(path, e),
        Codec::Gzip if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            FileError::new(path, "truncated gzip stream")
        }
        Codec::Gzip => FileError::new(path, format!("corrupt gzip stream: {e}")),
    }
}

/// Reads exactly `n` bytes from `src` and drops them (headers, byte skips).
pub(crate) fn skip(src: &mut dyn Read, n: u64, path: &Path, codec: Codec) -> Result<()> {
    let got = std::io::copy(&mut src.take(n), &mut std::io::sink())
        .map_err(|e| stream_error(path, codec, &e))?;
    if got < n {
        return Err(FileError::new(
            path,
            format!("ends after {got} bytes, before the {n} bytes to skip"),
        ));
    }
    Ok(())
}

/// Skips `lines` newline-terminated lines of `src` (NRRD `line skip`).
pub(crate) fn skip_lines(src: &mut dyn Read, lines: u64, path: &Path, codec: Codec) -> Result<()> {
    let mut left = lines;
    let mut byte = [0u8; 1];
    while left > 0 {
        let n = read_full(src, &mut byte).map_err(|e| stream_error(path, codec, &e))?;
        if n == 0 {
            return Err(FileError::new(
                path,
                format!("ends before the {lines} lines to skip"),
            ));
        }
        if byte[0] == b'\n' {
            left -= 1;
        }
    }
    Ok(())
}

/// Reads `n` more bytes (at most what the sink still needs) from `src` into
/// the sink; fewer is an error naming `path`.
pub(crate) fn fill_exact(
    src: &mut dyn Read,
    sink: &mut Sink,
    n: usize,
    path: &Path,
    codec: Codec,
) -> Result<()> {
    let mut left = n.min(sink.remaining());
    let mut buf = vec![0u8; CHUNK.min(left.max(1))];
    while left > 0 {
        let want = buf.len().min(left);
        let got = read_full(src, &mut buf[..want]).map_err(|e| stream_error(path, codec, &e))?;
        sink.push(&buf[..got]);
        left -= got;
        if got < want {
            return Err(short(
                path,
                sink.need(),
                sink.need() - sink.remaining(),
                &sink.what(),
            ));
        }
    }
    Ok(())
}

/// Fills the sink from `src`, then insists that `src` holds nothing more.
pub(crate) fn fill_from(
    src: &mut dyn Read,
    sink: &mut Sink,
    path: &Path,
    codec: Codec,
) -> Result<()> {
    fill_exact(src, sink, sink.remaining(), path, codec)?;
    check_drained(src, sink.need(), &sink.what(), path, codec)
}

/// Insists that `src`, after the `need` bytes of the data, holds nothing
/// more.
pub(crate) fn check_drained(
    src: &mut dyn Read,
    need: usize,
    what: &str,
    path: &Path,
    codec: Codec,
) -> Result<()> {
    // Count what is left, up to a bound: a small compressed file can expand
    // to a lot, and the message needs no exact figure beyond that.
    const DRAIN_LIMIT: u64 = 64 << 20;
    let extra = std::io::copy(&mut src.take(DRAIN_LIMIT), &mut std::io::sink())
        .map_err(|e| stream_error(path, codec, &e))?;
    if extra > 0 {
        let found = if extra == DRAIN_LIMIT {
            format!("more than {}", need as u64 + extra)
        } else {
            (need as u64 + extra).to_string()
        };
        return Err(long(path, need, &found, what));
    }
    Ok(())
}

/// Refuses a compressed stream of `compressed` bytes that cannot inflate to
/// `need` bytes, so no memory is reserved for a file that obviously lies.
pub(crate) fn check_inflatable(
    path: &Path,
    compressed: u64,
    need: usize,
    what: &str,
) -> Result<()> {
    if (need as u64)
        > compressed
            .saturating_mul(MAX_INFLATE_RATIO)
            .saturating_add(1024)
    {
        return Err(FileError::new(
            path,
            format!(
                "data ends early: {what} needs {need} bytes, and {compressed} compressed bytes cannot hold them"
            ),
        ));
    }
    Ok(())
}

/// Why one zlib stream could not be inflated.
#[derive(Debug)]
pub(crate) enum InflateError {
    /// The input ended before the end of the stream.
    Truncated,
    /// The stream ended with fewer bytes than expected (holds the count).
    Short(usize),
    /// The stream holds more bytes than expected.
    Long,
    /// Not a valid zlib stream.
    Corrupt(String),
}

/// Inflates one zlib stream (with its header when `zlib_header`) into
/// exactly `out`: the stream must end there, neither before nor after.
pub(crate) fn inflate_exact(
    input: &[u8],
    out: &mut [u8],
    zlib_header: bool,
) -> std::result::Result<(), InflateError> {
    let mut d = Decompress::new(zlib_header);
    // One spare byte past `out` tells a stream that goes on from one that
    // only has its end marker left.
    let mut spare = [0u8; 1];
    loop {
        let (i, o) = (d.total_in() as usize, d.total_out() as usize);
        let status = if o < out.len() {
            d.decompress(&input[i..], &mut out[o..], FlushDecompress::Finish)
        } else {
            d.decompress(&input[i..], &mut spare, FlushDecompress::Finish)
        }
        .map_err(|e| InflateError::Corrupt(e.to_string()))?;
        let no = d.total_out() as usize;
        if no > out.len() {
            return Err(InflateError::Long);
        }
        if status == Status::StreamEnd {
            return if no == out.len() {
                Ok(())
            } else {
                Err(InflateError::Short(no))
            };
        }
        if no == o && d.total_in() as usize == i {
            return Err(InflateError::Truncated);
        }
    }
}

/// Inflates a whole zlib stream into the sink, chunk by chunk so that the
/// progress bar moves; bytes after the stream's end are ignored. Errors
/// name `path`; `kind` names the stream ("zlib").
pub(crate) fn inflate_into(input: &[u8], sink: &mut Sink, path: &Path, kind: &str) -> Result<()> {
    let mut d = Decompress::new(true);
    let mut buf = vec![0u8; CHUNK.min(sink.remaining().max(1))];
    loop {
        let (i, o) = (d.total_in() as usize, d.total_out());
        // At least one byte of room, so a stream that goes on is seen.
        let want = buf.len().min(sink.remaining().max(1));
        // `None`, not `Finish`: with `Finish`, miniz_oxide expects the whole
        // output to fit in the first call's buffer and fails otherwise.
        let status = d
            .decompress(&input[i..], &mut buf[..want], FlushDecompress::None)
            .map_err(|e| FileError::new(path, format!("corrupt {kind} stream: {e}")))?;
        let n = (d.total_out() - o) as usize;
        if n > sink.remaining() {
            return Err(long(path, sink.need(), "more", &sink.what()));
        }
        sink.push(&buf[..n]);
        if status == Status::StreamEnd {
            if sink.remaining() > 0 {
                return Err(short(
                    path,
                    sink.need(),
                    sink.need() - sink.remaining(),
                    &sink.what(),
                ));
            }
            return Ok(());
        }
        if n == 0 && d.total_in() as usize == i {
            return Err(FileError::new(path, format!("truncated {kind} stream")));
        }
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

/// Splits a text header into lines: `(line number, text, offset after the
/// line's newline)`; `\r\n` endings are accepted.
pub(crate) fn lines(buf: &[u8]) -> impl Iterator<Item = (usize, &[u8], usize)> {
    let mut pos = 0;
    let mut no = 0;
    std::iter::from_fn(move || {
        if pos >= buf.len() {
            return None;
        }
        let start = pos;
        let end = buf[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(buf.len(), |k| start + k);
        pos = end + 1;
        no += 1;
        let mut line = &buf[start..end];
        if line.last() == Some(&b'\r') {
            line = &line[..line.len() - 1];
        }
        Some((no, line, pos.min(buf.len())))
    })
}

/// A header line as text, or an error at that line for binary garbage.
pub(crate) fn line_text<'a>(path: &Path, no: usize, line: &'a [u8]) -> Result<&'a str> {
    std::str::from_utf8(line)
        .ok()
        .filter(|s| !s.chars().any(|c| c.is_control() && c != '\t'))
        .ok_or_else(|| FileError::at_line(path, no, "not a text header line (binary data?)"))
}

/// Parses a positive dim at a header line.
pub(crate) fn parse_dim(path: &Path, no: usize, key: &str, s: &str) -> Result<usize> {
    match s.parse::<usize>() {
        Ok(v) if v > 0 => Ok(v),
        _ => Err(FileError::at_line(
            path,
            no,
            format!("{key}: `{s}` is not a positive integer"),
        )),
    }
}

/// Parses a spacing at a header line: finite and non-zero; the sign is
/// dropped (DESIGN: `|spacing|` is used).
pub(crate) fn parse_spacing(path: &Path, no: usize, key: &str, s: &str) -> Result<f64> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v != 0.0 => Ok(v.abs()),
        _ => Err(FileError::at_line(
            path,
            no,
            format!("{key}: `{s}` is not a non-zero number"),
        )),
    }
}

/// Splits a value into exactly three whitespace-separated parts.
pub(crate) fn three<'a>(path: &Path, no: usize, key: &str, s: &'a str) -> Result<[&'a str; 3]> {
    let parts: Vec<&str> = s.split_whitespace().collect();
    match parts[..] {
        [a, b, c] => Ok([a, b, c]),
        _ => Err(FileError::at_line(
            path,
            no,
            format!("{key}: expected 3 values, found {}", parts.len()),
        )),
    }
}
