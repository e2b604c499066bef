//! Reading byte streams (raw files or gzip) exactly: full reads, skips,
//! and filling a sink with the data's length checked to the byte.

use super::sink::{long, short, Sink};
use crate::{FileError, Result};
use std::io::Read;
use std::path::Path;

/// Bytes read or converted per step; big enough to be fast, small enough to
/// keep the progress bar alive.
pub(crate) const CHUNK: usize = 1 << 20;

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
