//! Scanning the XML of a `.vti` file one tag at a time, with its
//! attributes unescaped, and the line a byte offset is on (for messages).
//! A small hand scanner for what VTK writes: declarations, comments and
//! processing instructions are skipped, and only the five predefined
//! entities are unescaped.

use crate::{FileError, Result};
use std::path::Path;

/// One start or end tag.
pub(super) struct Tag<'a> {
    /// The element's name, as written.
    pub(super) name: &'a str,
    attrs: Vec<(&'a str, String)>,
    /// An end tag, `</name>`.
    pub(super) closing: bool,
    /// An empty element, `<name/>`.
    pub(super) self_closing: bool,
    /// Offset just after the `>`.
    pub(super) end: usize,
    /// Offset of the `<`; its line is counted only for a message.
    pub(super) at: usize,
}

impl Tag<'_> {
    /// The (unescaped) value of attribute `k`, if the tag has it.
    pub(super) fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(n, _)| *n == k)
            .map(|(_, v)| v.as_str())
    }
}

/// 1-based line of byte `offset`.
pub(super) fn line_at(buf: &[u8], offset: usize) -> usize {
    1 + buf[..offset.min(buf.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// The first offset at or after `from` where `pat` occurs in `buf`.
pub(super) fn find(buf: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
    buf.get(from..)?
        .windows(pat.len())
        .position(|w| w == pat)
        .map(|k| from + k)
}

/// `s` with XML's predefined entities replaced by their characters.
fn unescape(s: &str) -> String {
    if !s.contains('&') {
        return s.to_string();
    }
    s.replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// Parses the tag starting at `buf[lt] == b'<'`; `None` for declarations,
/// comments and processing instructions, which only move `*pos` on.
pub(super) fn parse_tag<'a>(
    buf: &'a [u8],
    lt: usize,
    pos: &mut usize,
    path: &Path,
) -> Result<Option<Tag<'a>>> {
    let bad = |why: &str| FileError::at_line(path, line_at(buf, lt), why.to_string());
    let rest = &buf[lt..];
    for (open, close) in [(&b"<?"[..], &b"?>"[..]), (b"<!--", b"-->"), (b"<!", b">")] {
        if rest.starts_with(open) {
            let e = find(buf, lt + open.len(), close).ok_or_else(|| bad("unterminated markup"))?;
            *pos = e + close.len();
            return Ok(None);
        }
    }
    let text = |a: usize, b: usize| {
        std::str::from_utf8(&buf[a..b]).map_err(|_| bad("a tag holds bytes that are not text"))
    };
    let is_space = |b: u8| b.is_ascii_whitespace();
    let mut i = lt + 1;
    let closing = buf.get(i) == Some(&b'/');
    if closing {
        i += 1;
    }
    let name_start = i;
    while i < buf.len() && !is_space(buf[i]) && buf[i] != b'>' && buf[i] != b'/' {
        i += 1;
    }
    if i == name_start {
        return Err(bad("a `<` starts no tag"));
    }
    let name = text(name_start, i)?;
    let mut attrs = Vec::new();
    loop {
        while i < buf.len() && is_space(buf[i]) {
            i += 1;
        }
        match buf.get(i) {
            None => return Err(bad(&format!("tag <{name}> has no closing `>`"))),
            Some(b'>') => {
                *pos = i + 1;
                return Ok(Some(Tag {
                    name,
                    attrs,
                    closing,
                    self_closing: false,
                    end: i + 1,
                    at: lt,
                }));
            }
            Some(b'/') if buf.get(i + 1) == Some(&b'>') => {
                *pos = i + 2;
                return Ok(Some(Tag {
                    name,
                    attrs,
                    closing,
                    self_closing: true,
                    end: i + 2,
                    at: lt,
                }));
            }
            Some(_) => {}
        }
        let a = i;
        while i < buf.len() && buf[i] != b'=' && !is_space(buf[i]) && buf[i] != b'>' {
            i += 1;
        }
        let key = text(a, i)?;
        while i < buf.len() && is_space(buf[i]) {
            i += 1;
        }
        if buf.get(i) != Some(&b'=') {
            return Err(bad(&format!("attribute `{key}` of <{name}> has no value")));
        }
        i += 1;
        while i < buf.len() && is_space(buf[i]) {
            i += 1;
        }
        let quote = match buf.get(i) {
            Some(&q @ (b'"' | b'\'')) => q,
            _ => return Err(bad(&format!("attribute `{key}` of <{name}> is not quoted"))),
        };
        let v0 = i + 1;
        let v1 = buf[v0..]
            .iter()
            .position(|&b| b == quote)
            .map(|k| v0 + k)
            .ok_or_else(|| bad(&format!("attribute `{key}` of <{name}> is not closed")))?;
        attrs.push((key, unescape(text(v0, v1)?)));
        i = v1 + 1;
    }
}

/// A tag's attributes, owned.
pub(super) type Attrs = Vec<(String, String)>;

/// The attributes of `t`, owned, so that they outlive the tag.
pub(super) fn owned(t: &Tag<'_>) -> Attrs {
    t.attrs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect()
}

/// The value of attribute `k` among owned `attrs`.
pub(super) fn get<'a>(attrs: &'a [(String, String)], k: &str) -> Option<&'a str> {
    attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str())
}
