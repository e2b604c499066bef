//! VTK XML image data (`.vti`): a small hand parser of the tags and
//! attributes we need, and the three data formats (`ascii`, inline base64
//! `binary`, `appended` raw or base64), each optionally compressed with
//! `vtkZLibDataCompressor` blocks.

use super::boxed::{read_parts, BoxSink, Part, Region};
use super::files::{open_file, read_all, read_head};
use super::inflate::{check_inflatable, inflate_exact, InflateError};
use super::sink::{short, volume, ByteSink, Sink};
use super::streams::read_full;
use super::{Header, ReadOptions};
use crate::{FileError, Result, Samples, Volume, VoxelType};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// One start or end tag.
struct Tag<'a> {
    name: &'a str,
    attrs: Vec<(&'a str, String)>,
    closing: bool,
    self_closing: bool,
    /// Offset just after the `>`.
    end: usize,
    /// Offset of the `<`; its line is counted only for a message.
    at: usize,
}

impl Tag<'_> {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(n, _)| *n == k)
            .map(|(_, v)| v.as_str())
    }
}

/// 1-based line of byte `offset`.
fn line_at(buf: &[u8], offset: usize) -> usize {
    1 + buf[..offset.min(buf.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

fn find(buf: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
    buf.get(from..)?
        .windows(pat.len())
        .position(|w| w == pat)
        .map(|k| from + k)
}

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
fn parse_tag<'a>(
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

/// Decodes base64 text up to the first `<` (or the end), skipping
/// whitespace; padded groups may occur mid-text, as VTK encodes a
/// compressed array's header and its blocks as separate streams.
fn base64(text: &[u8], path: &Path) -> Result<Vec<u8>> {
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

fn voxel_type(name: &str) -> Option<VoxelType> {
    Some(match name {
        "Int8" | "Char" => VoxelType::I8,
        "UInt8" | "UnsignedChar" => VoxelType::U8,
        "Int16" => VoxelType::I16,
        "UInt16" => VoxelType::U16,
        "Int32" => VoxelType::I32,
        "UInt32" => VoxelType::U32,
        "Float32" => VoxelType::F32,
        "Float64" => VoxelType::F64,
        _ => return None,
    })
}

/// The first `hs` bytes of `b` as an unsigned header integer.
fn uint(b: &[u8], hs: usize, big: bool) -> u64 {
    let mut a = [0u8; 8];
    if big {
        a[8 - hs..].copy_from_slice(&b[..hs]);
        u64::from_be_bytes(a)
    } else {
        a[..hs].copy_from_slice(&b[..hs]);
        u64::from_le_bytes(a)
    }
}

/// Where the bytes of one binary array are in its payload (the decoded
/// inline data, or the appended data from the array's offset on), once its
/// header has been checked.
enum Layout {
    /// Uncompressed: the data begin at this offset of the payload.
    Plain(u64),
    /// Per zlib block, its compressed bytes `[start, end)` in the payload and
    /// its uncompressed size; then the largest uncompressed size.
    Blocks(Vec<(u64, u64, usize)>, usize),
}

/// What the bytes of one array are, once their header has been checked.
enum Plan<'a> {
    Plain(&'a [u8]),
    /// (compressed bytes, uncompressed size) per block.
    Blocks(Vec<(&'a [u8], usize)>, usize),
}

fn truncated(path: &Path) -> FileError {
    FileError::new(path, "data ends early (truncated file)")
}

/// Checks a binary array's header against the bytes the dims need, for a
/// payload of `len` bytes whose first `min(n, len)` bytes `head(n)` gives.
#[allow(clippy::too_many_arguments)]
fn layout(
    head: &mut dyn FnMut(usize) -> Result<Vec<u8>>,
    len: u64,
    hs: usize,
    big: bool,
    compressed: bool,
    need: usize,
    what: &str,
    path: &Path,
) -> Result<Layout> {
    let holds = |n: u64| {
        FileError::new(
            path,
            format!("the DataArray holds {n} bytes, but {what} needs {need}"),
        )
    };
    if !compressed {
        if len < hs as u64 {
            return Err(truncated(path));
        }
        let n = uint(&head(hs)?, hs, big);
        if n != need as u64 {
            return Err(holds(n));
        }
        let data = len - hs as u64;
        if data < need as u64 {
            return Err(short(path, need, data as usize, what));
        }
        return Ok(Layout::Plain(hs as u64));
    }
    if len < 3 * hs as u64 {
        return Err(truncated(path));
    }
    let h = head(3 * hs)?;
    let nb = uint(&h, hs, big);
    let bs = uint(&h[hs..], hs, big);
    let last = uint(&h[2 * hs..], hs, big);
    let total = match nb {
        0 => Some(0),
        _ => (nb - 1)
            .checked_mul(bs)
            .and_then(|t| t.checked_add(if last == 0 { bs } else { last })),
    };
    match total {
        Some(t) if t == need as u64 => {}
        Some(t) => return Err(holds(t)),
        None => return Err(FileError::new(path, "compression header sizes overflow")),
    }
    let header_len = nb
        .checked_add(3)
        .and_then(|k| k.checked_mul(hs as u64))
        .filter(|&h| h <= len)
        .ok_or_else(|| truncated(path))?;
    check_inflatable(path, len - header_len, need, what)?;
    // ≤ the payload's length, checked above.
    let h = head(header_len as usize)?;
    let nb = nb as usize;
    let mut blocks = Vec::with_capacity(nb);
    let mut at = header_len;
    let mut biggest = 0;
    for b in 0..nb {
        let csize = uint(&h[(3 + b) * hs..], hs, big);
        let end = at
            .checked_add(csize)
            .filter(|&e| e <= len)
            .ok_or_else(|| truncated(path))?;
        // Each block is ≤ the total, which equals `need`.
        let usize_b = if b + 1 == nb && last != 0 { last } else { bs } as usize;
        biggest = biggest.max(usize_b);
        blocks.push((at, end, usize_b));
        at = end;
    }
    Ok(Layout::Blocks(blocks, biggest))
}

/// The first `min(n, len)` bytes of an in-memory payload.
fn head_of(payload: &[u8]) -> impl FnMut(usize) -> Result<Vec<u8>> + '_ {
    |n| Ok(payload[..n.min(payload.len())].to_vec())
}

/// Checks a binary array's header against the bytes the dims need.
fn plan<'a>(
    payload: &'a [u8],
    hs: usize,
    big: bool,
    compressed: bool,
    need: usize,
    what: &str,
    path: &Path,
) -> Result<Plan<'a>> {
    let len = payload.len() as u64;
    // Offsets are ≤ the payload's length.
    Ok(
        match layout(
            &mut head_of(payload),
            len,
            hs,
            big,
            compressed,
            need,
            what,
            path,
        )? {
            Layout::Plain(at) => Plan::Plain(&payload[at as usize..at as usize + need]),
            Layout::Blocks(blocks, biggest) => Plan::Blocks(
                blocks
                    .into_iter()
                    .map(|(s, e, size)| (&payload[s as usize..e as usize], size))
                    .collect(),
                biggest,
            ),
        },
    )
}

/// A scratch buffer for the largest block.
fn scratch(biggest: usize, path: &Path) -> Result<Vec<u8>> {
    let mut scratch = Vec::new();
    scratch
        .try_reserve_exact(biggest)
        .map_err(|_| FileError::new(path, "cannot allocate a decompression block"))?;
    scratch.resize(biggest, 0u8);
    Ok(scratch)
}

/// The error for zlib block `b` (0-based) of `nb`, of `size` bytes.
fn block_error(path: &Path, b: usize, nb: usize, size: usize, e: InflateError) -> FileError {
    let which = format!("zlib block {} of {nb}", b + 1);
    FileError::new(
        path,
        match e {
            InflateError::Truncated => format!("truncated zlib stream ({which})"),
            InflateError::Short(n) => {
                format!("{which} inflates to {n} bytes, its header says {size}")
            }
            InflateError::Long => {
                format!("{which} inflates to more than the {size} bytes its header says")
            }
            InflateError::Corrupt(m) => format!("corrupt {which}: {m}"),
        },
    )
}

fn run(plan: Plan<'_>, sink: &mut Sink, path: &Path) -> Result<()> {
    match plan {
        Plan::Plain(data) => sink.push(data),
        Plan::Blocks(blocks, biggest) => {
            let mut scratch = scratch(biggest, path)?;
            let nb = blocks.len();
            for (b, (input, size)) in blocks.into_iter().enumerate() {
                let out = &mut scratch[..size];
                inflate_exact(input, out, true).map_err(|e| block_error(path, b, nb, size, e))?;
                sink.push(out);
            }
        }
    }
    Ok(())
}

/// Inflates only the zlib blocks that hold a part of the box into the sink
/// (the others are neither read nor inflated); `fetch(start, len, buf)`
/// puts a block's compressed bytes into `buf`.
fn run_box(
    blocks: &[(u64, u64, usize)],
    biggest: usize,
    fetch: &mut Fetch<'_>,
    sink: &mut BoxSink,
    path: &Path,
) -> Result<()> {
    let mut scratch = scratch(biggest.min(sink.need()), path)?;
    let mut input = Vec::new();
    let mut at = 0u64; // uncompressed offset of the block
    for (b, &(start, end, size)) in blocks.iter().enumerate() {
        let next = at + size as u64;
        if sink.wants_before(next) {
            fetch(start, (end - start) as usize, &mut input)?;
            let out = &mut scratch[..size];
            inflate_exact(&input, out, true)
                .map_err(|e| block_error(path, b, blocks.len(), size, e))?;
            sink.push(out);
        } else {
            sink.skip_to(next);
        }
        at = next;
    }
    Ok(())
}

/// Parses `ascii` data: whitespace-separated numbers, exactly as many as
/// the dims need.
fn ascii(
    text: &[u8],
    sink: &mut impl ByteSink,
    vt: VoxelType,
    n: usize,
    path: &Path,
) -> Result<()> {
    let end = text.iter().position(|&b| b == b'<').unwrap_or(text.len());
    let text = std::str::from_utf8(&text[..end])
        .map_err(|_| FileError::new(path, "ascii DataArray holds bytes that are not text"))?;
    let mut count = 0usize;
    for tok in text.split_ascii_whitespace() {
        if count == n {
            return Err(FileError::new(
                path,
                format!("the ascii DataArray holds more than the {n} values the extent needs"),
            ));
        }
        let bad = || FileError::new(path, format!("ascii value `{tok}` is not a {}", vt.name()));
        macro_rules! int {
            ($t:ty) => {
                sink.push(&tok.parse::<$t>().map_err(|_| bad())?.to_le_bytes())
            };
        }
        match vt {
            VoxelType::U8 => int!(u8),
            VoxelType::I8 => int!(i8),
            VoxelType::U16 => int!(u16),
            VoxelType::I16 => int!(i16),
            VoxelType::U32 => int!(u32),
            VoxelType::I32 => int!(i32),
            VoxelType::F32 => int!(f32),
            VoxelType::F64 => int!(f64),
        }
        count += 1;
    }
    if count < n {
        return Err(FileError::new(
            path,
            format!(
                "data ends early: the ascii DataArray holds {count} values, the extent needs {n}"
            ),
        ));
    }
    Ok(())
}

/// A tag's attributes, owned.
type Attrs = Vec<(String, String)>;

/// What the walk over the tags found.
#[derive(Default)]
struct Found {
    vtkfile: Option<(Attrs, usize)>,
    image: Option<(Attrs, usize)>,
    pieces: Vec<(Option<String>, usize)>,
    scalars: Option<String>,
    /// (attributes, offset after the tag, line) of each PointData array.
    arrays: Vec<(Attrs, usize, usize)>,
    appended: Option<(Option<String>, usize, usize)>,
}

fn owned(t: &Tag<'_>) -> Attrs {
    t.attrs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect()
}

fn get<'a>(attrs: &'a [(String, String)], k: &str) -> Option<&'a str> {
    attrs.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str())
}

fn walk(buf: &[u8], path: &Path) -> Result<Found> {
    let mut f = Found::default();
    let mut pos = 0;
    let mut in_point = false;
    while let Some(lt) = buf[pos..].iter().position(|&b| b == b'<').map(|k| pos + k) {
        let Some(tag) = parse_tag(buf, lt, &mut pos, path)? else {
            continue;
        };
        match (tag.name, tag.closing) {
            ("VTKFile", false) => f.vtkfile = Some((owned(&tag), tag.at)),
            ("ImageData", false) => f.image = Some((owned(&tag), tag.at)),
            ("Piece", false) => f
                .pieces
                .push((tag.attr("Extent").map(str::to_string), tag.at)),
            ("PointData", false) => {
                in_point = !tag.self_closing;
                f.scalars = tag.attr("Scalars").map(str::to_string);
            }
            ("PointData", true) => in_point = false,
            ("DataArray", false) if in_point => f.arrays.push((owned(&tag), tag.end, tag.at)),
            ("AppendedData", false) => {
                // The raw bytes begin after a `_`; nothing after is markup.
                let mut i = tag.end;
                while i < buf.len() && buf[i].is_ascii_whitespace() {
                    i += 1;
                }
                if buf.get(i) != Some(&b'_') {
                    return Err(FileError::at_line(
                        path,
                        line_at(buf, tag.at),
                        "AppendedData does not start with `_`",
                    ));
                }
                f.appended = Some((tag.attr("encoding").map(str::to_string), i + 1, tag.at));
                break;
            }
            _ => {}
        }
    }
    Ok(f)
}

/// Parses `n` whitespace-separated numbers of an attribute.
fn numbers<T: std::str::FromStr>(
    v: &str,
    n: usize,
    key: &str,
    line: usize,
    path: &Path,
) -> Result<Vec<T>> {
    let parts: Vec<&str> = v.split_whitespace().collect();
    let bad = || FileError::at_line(path, line, format!("{key}=\"{v}\": expected {n} numbers"));
    if parts.len() != n {
        return Err(bad());
    }
    parts
        .iter()
        .map(|p| p.parse::<T>().map_err(|_| bad()))
        .collect()
}

/// Checks that the file starts like XML before reading a large file that
/// is not.
fn check_start(path: &Path) -> Result<()> {
    let head = read_head(path, 4096)?;
    let lead = head
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(0);
    let bom = head[lead..].starts_with(&[0xef, 0xbb, 0xbf]);
    if head.get(lead + if bom { 3 } else { 0 }) != Some(&b'<') {
        return Err(FileError::at_line(
            path,
            1,
            "not a VTK XML file (no `<` tag)",
        ));
    }
    Ok(())
}

/// What the XML says about the volume and its chosen array.
struct Parsed {
    dims: [usize; 3],
    spacing: [f64; 3],
    vt: VoxelType,
    big: bool,
    hs: usize,
    compressed: bool,
    /// The chosen DataArray's attributes, the offset after its tag, and
    /// its line.
    attrs: Attrs,
    content: usize,
    line: usize,
    /// `<AppendedData>`: its encoding, the offset after its `_`, and the
    /// offset of its tag.
    appended: Option<(Option<String>, usize, usize)>,
}

impl Parsed {
    fn header(&self) -> Header {
        Header::of_grid(self.dims, self.vt, self.spacing)
    }

    fn format(&self) -> &str {
        get(&self.attrs, "format").unwrap_or("ascii")
    }

    /// For an appended array: the AppendedData encoding and where in the
    /// file the array's bytes begin (not yet checked against its length).
    fn appended_at(&self, buf: &[u8], path: &Path) -> Result<(Encoding, u64)> {
        let at = |line: usize, msg: String| FileError::at_line(path, line, msg);
        let (enc, base, app_off) = self.appended.as_ref().ok_or_else(|| {
            at(
                self.line,
                "format=\"appended\" but the file has no <AppendedData>".into(),
            )
        })?;
        let off = get(&self.attrs, "offset")
            .and_then(|o| o.trim().parse::<u64>().ok())
            .ok_or_else(|| {
                at(
                    self.line,
                    "an appended DataArray needs a numeric offset".into(),
                )
            })?;
        let at_byte = (*base as u64)
            .checked_add(off)
            .ok_or_else(|| truncated(path))?;
        let enc = match enc.as_deref() {
            Some("raw") => Encoding::Raw,
            Some("base64") => Encoding::Base64,
            o => {
                return Err(at(
                    line_at(buf, *app_off),
                    format!(
                        "AppendedData encoding `{}` is not raw or base64",
                        o.unwrap_or("")
                    ),
                ))
            }
        };
        Ok((enc, at_byte))
    }
}

/// Puts `len` compressed bytes from a payload offset into a buffer.
type Fetch<'a> = dyn FnMut(u64, usize, &mut Vec<u8>) -> Result<()> + 'a;

/// How `<AppendedData>` holds its bytes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Raw,
    Base64,
}

/// Parses the XML of `buf` (the whole file, or all of it up to the `_`
/// that starts the appended data).
fn parse(path: &Path, buf: &[u8]) -> Result<Parsed> {
    let start = buf
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(0);
    let bom = buf[start..].starts_with(&[0xef, 0xbb, 0xbf]);
    if buf.get(start + if bom { 3 } else { 0 }) != Some(&b'<') {
        return Err(FileError::at_line(
            path,
            1,
            "not a VTK XML file (no `<` tag)",
        ));
    }
    let f = walk(buf, path)?;
    let (vtk, vtk_off) = f
        .vtkfile
        .ok_or_else(|| FileError::new(path, "not a VTK XML file (no <VTKFile> tag)"))?;
    let vtk_line = line_at(buf, vtk_off);
    let at = |line: usize, msg: String| FileError::at_line(path, line, msg);
    match get(&vtk, "type") {
        Some("ImageData") => {}
        other => {
            return Err(at(
                vtk_line,
                format!("VTKFile type `{}` is not ImageData", other.unwrap_or("")),
            ))
        }
    }
    let big = match get(&vtk, "byte_order") {
        None | Some("LittleEndian") => false,
        Some("BigEndian") => true,
        Some(o) => {
            return Err(at(
                vtk_line,
                format!("byte_order `{o}` is not LittleEndian or BigEndian"),
            ))
        }
    };
    let hs = match get(&vtk, "header_type") {
        None | Some("UInt32") => 4,
        Some("UInt64") => 8,
        Some(o) => {
            return Err(at(
                vtk_line,
                format!("header_type `{o}` is not UInt32 or UInt64"),
            ))
        }
    };
    let compressed = match get(&vtk, "compressor") {
        None | Some("") => false,
        Some("vtkZLibDataCompressor") => true,
        Some(o) => {
            return Err(at(
                vtk_line,
                format!("compressor `{o}` is not read (only vtkZLibDataCompressor)"),
            ))
        }
    };
    let (image, image_off) = f
        .image
        .ok_or_else(|| FileError::new(path, "no <ImageData> element"))?;
    let image_line = line_at(buf, image_off);
    let whole = get(&image, "WholeExtent")
        .ok_or_else(|| at(image_line, "ImageData has no WholeExtent".into()))?;
    let ext: Vec<i64> = numbers(whole, 6, "WholeExtent", image_line, path)?;
    let mut dims = [0usize; 3];
    for (axis, d) in dims.iter_mut().enumerate() {
        let n = ext[2 * axis + 1]
            .checked_sub(ext[2 * axis])
            .and_then(|n| n.checked_add(1))
            .filter(|&n| n > 0)
            .ok_or_else(|| at(image_line, format!("WholeExtent=\"{whole}\" is empty")))?;
        *d = usize::try_from(n).map_err(|_| at(image_line, "WholeExtent is too large".into()))?;
    }
    let mut spacing = [1.0; 3];
    if let Some(s) = get(&image, "Spacing") {
        let v: Vec<f64> = numbers(s, 3, "Spacing", image_line, path)?;
        for axis in 0..3 {
            if !v[axis].is_finite() || v[axis] == 0.0 {
                return Err(at(
                    image_line,
                    format!("Spacing=\"{s}\" has a zero or non-finite value"),
                ));
            }
            spacing[axis] = v[axis].abs();
        }
    }
    match &f.pieces[..] {
        [] => return Err(FileError::new(path, "no <Piece> element")),
        [(piece, off)] => {
            let line = &line_at(buf, *off);
            if let Some(e) = piece {
                let pe: Vec<i64> = numbers(e, 6, "Extent", *line, path)?;
                if pe != ext {
                    return Err(at(
                        *line,
                        format!("Piece Extent=\"{e}\" differs from WholeExtent=\"{whole}\""),
                    ));
                }
            }
        }
        [_, (_, off), ..] => {
            return Err(at(
                line_at(buf, *off),
                format!(
                    "{} pieces: only single-piece files are read",
                    f.pieces.len()
                ),
            ))
        }
    }

    // The scalars the PointData names, else its first array.
    let chosen = f
        .arrays
        .iter()
        .find(|(a, _, _)| f.scalars.is_some() && get(a, "Name") == f.scalars.as_deref())
        .or(f.arrays.first())
        .ok_or_else(|| FileError::new(path, "PointData holds no DataArray"))?;
    let (attrs, content, line) = (&chosen.0, chosen.1, line_at(buf, chosen.2));
    let tname = get(attrs, "type").unwrap_or("");
    let vt = voxel_type(tname).ok_or_else(|| {
        at(
            line,
            format!(
                "DataArray type `{tname}` is not read (Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64)"
            ),
        )
    })?;
    if let Some(c) = get(attrs, "NumberOfComponents") {
        if c.trim() != "1" {
            return Err(at(
                line,
                format!("NumberOfComponents=\"{c}\": only scalars are read"),
            ));
        }
    }
    Ok(Parsed {
        dims,
        spacing,
        vt,
        big,
        hs,
        compressed,
        attrs: attrs.clone(),
        content,
        line,
        appended: f.appended,
    })
}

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
            let payload = base64(&buf[content..], path)?;
            let pl = plan(&payload, hs, big, compressed, need, &what, path)?;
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
                    decoded = base64(&buf[at_byte..], path)?;
                    &decoded[..]
                }
            };
            let pl = plan(payload, hs, big, compressed, need, &what, path)?;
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
        match layout(
            &mut head_of(payload),
            len,
            hs,
            big,
            compressed,
            need,
            &what,
            path,
        )? {
            Layout::Plain(at) => sink.push(&payload[at as usize..at as usize + need]),
            Layout::Blocks(blocks, biggest) => {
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
            let payload = base64(&buf[p.content..], path)?;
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
                let payload = base64(&text, path)?;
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
                let lay = layout(&mut head, len, hs, big, compressed, need, &what, path)?;
                sink = BoxSink::new(region, vt, big, path, opts)?;
                match lay {
                    Layout::Plain(at) => {
                        let part = Part {
                            file: path.to_path_buf(),
                            offset: at_byte + at,
                            len: need as u64,
                        };
                        read_parts(&[part], &mut sink)?;
                    }
                    Layout::Blocks(blocks, biggest) => {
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
