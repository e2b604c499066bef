//! One DataArray's payload: checking its header ints against the bytes
//! the dims need, the table of its zlib blocks, and decoding it (plain,
//! zlib blocks or `ascii` text) into a sink.

use crate::read::boxed::BoxSink;
use crate::read::inflate::{check_inflatable, inflate_exact, InflateError};
use crate::read::sink::{short, ByteSink, Sink};
use crate::{FileError, Result, VoxelType};
use std::path::Path;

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
pub(super) enum ArrayLayout {
    /// Uncompressed: the data begin at this offset of the payload.
    Plain(u64),
    /// Per zlib block, its compressed bytes `[start, end)` in the payload and
    /// its uncompressed size; then the largest uncompressed size.
    Blocks(Vec<(u64, u64, usize)>, usize),
}

/// What the bytes of one array are, once their header has been checked.
pub(super) enum ReadPlan<'a> {
    /// Uncompressed: exactly the bytes the dims need.
    Plain(&'a [u8]),
    /// (compressed bytes, uncompressed size) per block.
    Blocks(Vec<(&'a [u8], usize)>, usize),
}

/// The error for a payload that ends before an offset or size it gives.
pub(super) fn truncated(path: &Path) -> FileError {
    FileError::new(path, "data ends early (truncated file)")
}

/// Checks a binary array's header against the bytes the dims need, for a
/// payload of `len` bytes whose first `min(n, len)` bytes `head(n)` gives.
#[allow(clippy::too_many_arguments)]
pub(super) fn array_layout(
    head: &mut dyn FnMut(usize) -> Result<Vec<u8>>,
    len: u64,
    hs: usize,
    big: bool,
    compressed: bool,
    need: usize,
    what: &str,
    path: &Path,
) -> Result<ArrayLayout> {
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
        return Ok(ArrayLayout::Plain(hs as u64));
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
    Ok(ArrayLayout::Blocks(blocks, biggest))
}

/// The first `min(n, len)` bytes of an in-memory payload.
pub(super) fn head_of(payload: &[u8]) -> impl FnMut(usize) -> Result<Vec<u8>> + '_ {
    |n| Ok(payload[..n.min(payload.len())].to_vec())
}

/// Checks a binary array's header against the bytes the dims need.
pub(super) fn read_plan<'a>(
    payload: &'a [u8],
    hs: usize,
    big: bool,
    compressed: bool,
    need: usize,
    what: &str,
    path: &Path,
) -> Result<ReadPlan<'a>> {
    let len = payload.len() as u64;
    // Offsets are ≤ the payload's length.
    Ok(
        match array_layout(
            &mut head_of(payload),
            len,
            hs,
            big,
            compressed,
            need,
            what,
            path,
        )? {
            ArrayLayout::Plain(at) => ReadPlan::Plain(&payload[at as usize..at as usize + need]),
            ArrayLayout::Blocks(blocks, biggest) => ReadPlan::Blocks(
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

/// Puts an in-memory array's bytes into the sink: plain bytes as they
/// are, zlib blocks inflated one by one through one scratch buffer.
pub(super) fn run(to_read: ReadPlan<'_>, sink: &mut Sink, path: &Path) -> Result<()> {
    match to_read {
        ReadPlan::Plain(data) => sink.push(data),
        ReadPlan::Blocks(blocks, biggest) => {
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
pub(super) fn run_box(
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
pub(super) fn ascii(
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

/// Puts `len` compressed bytes from a payload offset into a buffer.
pub(super) type Fetch<'a> = dyn FnMut(u64, usize, &mut Vec<u8>) -> Result<()> + 'a;
