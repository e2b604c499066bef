//! Parsing text headers (NRRD, MetaImage, the seed's descriptor): lines,
//! and the dims, spacings and triples their values hold.

use crate::{FileError, Result};
use std::path::Path;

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
/// dropped (docs/design.md: `|spacing|` is used).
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
