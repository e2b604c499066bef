//! Inflating zlib streams into exact sizes, and refusing compressed data
//! too short to hold what the dims need before memory is reserved for it.

use super::sink::{long, short, Sink};
use super::streams::CHUNK;
use crate::{FileError, Result};
use flate2::{Decompress, FlushDecompress, Status};
use std::path::Path;

/// A largest-possible inflate ratio (deflate tops out near 1032:1), used to
/// refuse a stream that cannot hold the data before allocating for it.
const MAX_INFLATE_RATIO: u64 = 1100;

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
