//! VTK XML image data (`.vti`): the reader that ties the parts together.
//! It reads the XML (only up to the appended data when it can), takes what
//! it says ([`document`]), and decodes the chosen array's data in any of
//! the three formats (`ascii`, inline base64 `binary`, `appended` raw or
//! base64), each optionally compressed with `vtkZLibDataCompressor`
//! blocks ([`array`]).

mod array;
mod base64;
mod document;
mod xml;

use super::boxed::{read_parts, BoxSink, Part, Region};
use super::files::{open_file, read_all};
use super::sink::{volume, ByteSink, Sink};
use super::streams::read_full;
use super::{Header, ReadOptions};
use crate::{FileError, Result, Samples, Volume};
use array::{array_layout, ascii, head_of, read_plan, run, run_box, truncated, ArrayLayout};
use document::{check_start, parse, Encoding, Parsed};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use xml::{find, parse_tag};

/// The whole volume, every size and length checked against the dims.
pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    check_start(path)?;
    let buf = read_all(path)?;
    let p = parse(path, &buf)?;
    let Parsed {
        dims,
        spacing,
        vt,
        big,
        hs,
        compressed,
        content,
        line,
        ..
    } = p;
    let at = |line: usize, msg: String| FileError::at_line(path, line, msg);
    let n = crate::voxel_count(dims, path)?;
    let need = n * vt.size();
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    let samples = match p.format() {
        "ascii" => {
            let mut sink = Sink::new(dims, vt, false, path, opts)?;
            ascii(&buf[content..], &mut sink, vt, n, path)?;
            sink.finish(path)?
        }
        "binary" => {
            let payload = base64::decode(&buf[content..], path)?;
            let pl = read_plan(&payload, hs, big, compressed, need, &what, path)?;
            let mut sink = Sink::new(dims, vt, big, path, opts)?;
            run(pl, &mut sink, path)?;
            sink.finish(path)?
        }
        "appended" => {
            let (enc, at_byte) = p.appended_at(&buf, path)?;
            if at_byte > buf.len() as u64 {
                return Err(truncated(path));
            }
            let at_byte = at_byte as usize;
            let decoded;
            let payload = match enc {
                Encoding::Raw => &buf[at_byte..],
                Encoding::Base64 => {
                    decoded = base64::decode(&buf[at_byte..], path)?;
                    &decoded[..]
                }
            };
            let pl = read_plan(payload, hs, big, compressed, need, &what, path)?;
            let mut sink = Sink::new(dims, vt, big, path, opts)?;
            run(pl, &mut sink, path)?;
            sink.finish(path)?
        }
        o => {
            return Err(at(
                line,
                format!("DataArray format `{o}` is not ascii, binary or appended"),
            ))
        }
    };
    Ok(volume(dims, spacing, samples, path))
}

/// The start of the file up to and including the `_` after the first
/// `<AppendedData ...>` tag, read in pieces; the whole file (and `true`)
/// when there is none.
fn read_xml(path: &Path) -> Result<(Vec<u8>, bool)> {
    const PIECE: usize = 64 << 10;
    const TAG: &[u8] = b"<AppendedData";
    let (mut file, _) = open_file(path)?;
    let mut buf = Vec::new();
    let mut piece = vec![0u8; PIECE];
    let mut found = None;
    let mut searched: usize = 0;
    loop {
        let n = read_full(&mut file, &mut piece).map_err(|e| FileError::io(path, &e))?;
        if n == 0 {
            return Ok((buf, true));
        }
        buf.extend_from_slice(&piece[..n]);
        if found.is_none() {
            found = find(&buf, searched.saturating_sub(TAG.len()), TAG);
            searched = buf.len();
        }
        if let Some(lt) = found {
            let mut pos = lt;
            // Incomplete (or broken) until it parses; read on.
            if let Ok(Some(tag)) = parse_tag(&buf, lt, &mut pos, path) {
                let mut i = tag.end;
                while i < buf.len() && buf[i].is_ascii_whitespace() {
                    i += 1;
                }
                if i < buf.len() {
                    buf.truncate(i + 1);
                    return Ok((buf, false));
                }
            }
        }
    }
}

/// The XML (see [`read_xml`]) and what it says; when the start of the file
/// does not parse alone (an `<AppendedData` inside a comment, say), the
/// whole file.
fn parse_start(path: &Path) -> Result<(Vec<u8>, Parsed)> {
    check_start(path)?;
    let (buf, whole) = read_xml(path)?;
    match parse(path, &buf) {
        Ok(p) if whole || p.format() != "appended" || p.appended.is_some() => Ok((buf, p)),
        Err(e) if whole => Err(e),
        _ => {
            let buf = read_all(path)?;
            let p = parse(path, &buf)?;
            Ok((buf, p))
        }
    }
}

/// The XML's dims, type and spacing; appended data are not read.
pub(crate) fn header(path: &Path) -> Result<Header> {
    Ok(parse_start(path)?.1.header())
}

/// The box `[lo, hi)`, with the same checks as [`read`]. Appended raw
/// data are read from the file: uncompressed, row by row at their offsets;
/// zlib-compressed, only the blocks that hold a part of the box are read
/// and inflated (so a corrupt block outside the box goes unnoticed; every
/// size in the headers is still checked). Not streaming: inline (`binary`,
/// base64) and appended base64 data are decoded whole in memory first, and
/// `ascii` data are parsed from the whole XML in memory — VTK writes these
/// only for small files.
pub(crate) fn read_box(
    path: &Path,
    lo: [usize; 3],
    hi: [usize; 3],
    opts: &ReadOptions,
) -> Result<(Header, Samples)> {
    let (buf, p) = parse_start(path)?;
    let (dims, vt, big, hs, compressed) = (p.dims, p.vt, p.big, p.hs, p.compressed);
    let region = Region::new(path, dims, lo, hi, vt)?;
    let n = crate::voxel_count(dims, path)?;
    let need = n * vt.size();
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    // Runs a binary payload in memory into the sink.
    let from_memory = |payload: &[u8], sink: &mut BoxSink| -> Result<()> {
        let len = payload.len() as u64;
        match array_layout(
            &mut head_of(payload),
            len,
            hs,
            big,
            compressed,
            need,
            &what,
            path,
        )? {
            ArrayLayout::Plain(at) => sink.push(&payload[at as usize..at as usize + need]),
            ArrayLayout::Blocks(blocks, biggest) => {
                let mut fetch = |s: u64, n: usize, into: &mut Vec<u8>| {
                    into.clear();
                    into.extend_from_slice(&payload[s as usize..s as usize + n]);
                    Ok(())
                };
                run_box(&blocks, biggest, &mut fetch, sink, path)?;
            }
        }
        Ok(())
    };
    let mut sink;
    match p.format() {
        "ascii" => {
            sink = BoxSink::new(region, vt, false, path, opts)?;
            ascii(&buf[p.content..], &mut sink, vt, n, path)?;
        }
        "binary" => {
            let payload = base64::decode(&buf[p.content..], path)?;
            sink = BoxSink::new(region, vt, big, path, opts)?;
            from_memory(&payload, &mut sink)?;
        }
        "appended" => {
            let (enc, at_byte) = p.appended_at(&buf, path)?;
            let (mut file, file_len) = open_file(path)?;
            if at_byte > file_len {
                return Err(truncated(path));
            }
            let io = |e: std::io::Error| FileError::io(path, &e);
            if enc == Encoding::Base64 {
                file.seek(SeekFrom::Start(at_byte)).map_err(io)?;
                let mut text = Vec::new();
                file.read_to_end(&mut text).map_err(io)?;
                let payload = base64::decode(&text, path)?;
                drop(text);
                sink = BoxSink::new(region, vt, big, path, opts)?;
                from_memory(&payload, &mut sink)?;
            } else {
                let len = file_len - at_byte;
                let mut fetch = |s: u64, n: usize, into: &mut Vec<u8>| -> Result<()> {
                    file.seek(SeekFrom::Start(at_byte + s)).map_err(io)?;
                    into.clear();
                    let got = (&mut file).take(n as u64).read_to_end(into).map_err(io)?;
                    if got < n {
                        return Err(truncated(path));
                    }
                    Ok(())
                };
                let mut head = |n: usize| {
                    let mut h = Vec::new();
                    fetch(0, n.min(len as usize), &mut h)?;
                    Ok(h)
                };
                let lay = array_layout(&mut head, len, hs, big, compressed, need, &what, path)?;
                sink = BoxSink::new(region, vt, big, path, opts)?;
                match lay {
                    ArrayLayout::Plain(at) => {
                        let part = Part {
                            file: path.to_path_buf(),
                            offset: at_byte + at,
                            len: need as u64,
                        };
                        read_parts(&[part], &mut sink)?;
                    }
                    ArrayLayout::Blocks(blocks, biggest) => {
                        run_box(&blocks, biggest, &mut fetch, &mut sink, path)?;
                    }
                }
            }
        }
        o => {
            return Err(FileError::at_line(
                path,
                p.line,
                format!("DataArray format `{o}` is not ascii, binary or appended"),
            ))
        }
    }
    Ok((p.header(), sink.finish(path)?))
}
