//! Decoding the base64 text of inline (`binary`) and appended base64 data.

use crate::{FileError, Result};
use std::path::Path;

/// Decodes base64 text up to the first `<` (or the end), skipping
/// whitespace; padded groups may occur mid-text, as VTK encodes a
/// compressed array's header and its blocks as separate streams.
pub(super) fn decode(text: &[u8], path: &Path) -> Result<Vec<u8>> {
    fn val(c: u8) -> Option<u8> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        })
    }
    let end = text.iter().position(|&b| b == b'<').unwrap_or(text.len());
    let mut out = Vec::with_capacity(end / 4 * 3 + 3);
    let (mut quad, mut q, mut pad) = ([0u8; 4], 0, 0);
    for &c in &text[..end] {
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'=' {
            if q < 2 {
                return Err(FileError::new(path, "invalid base64 data (misplaced `=`)"));
            }
            quad[q] = 0;
            pad += 1;
        } else {
            let v = val(c).ok_or_else(|| {
                FileError::new(path, format!("invalid base64 data (byte 0x{c:02x})"))
            })?;
            if pad > 0 {
                return Err(FileError::new(path, "invalid base64 data (misplaced `=`)"));
            }
            quad[q] = v;
        }
        q += 1;
        if q == 4 {
            let n = (u32::from(quad[0]) << 18)
                | (u32::from(quad[1]) << 12)
                | (u32::from(quad[2]) << 6)
                | u32::from(quad[3]);
            let b = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            out.extend_from_slice(&b[..3 - pad]);
            q = 0;
            pad = 0;
        }
    }
    // An unpadded tail still carries whole bytes.
    if q >= 2 {
        let mut n = 0u32;
        for (k, &v) in quad[..q].iter().enumerate() {
            n |= u32::from(v) << (18 - 6 * k);
        }
        let b = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&b[..q - 1]);
    }
    Ok(out)
}
