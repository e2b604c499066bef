//! Raw data with the dims and type in the name, `name_WxHxD_type.raw` (the
//! Open SciVis convention): little-endian, spacing 1. An `_le` or `_be`
//! after the type, as in the shared data, sets the byte order.

use super::boxed::{read_parts, BoxSink, Part, Region};
use super::files::open_file;
use super::sink::{check_len, need_bytes, volume, Sink};
use super::streams::{fill_from, Codec, CHUNK};
use super::{Header, ReadOptions};
use crate::{FileError, Result, Samples, Volume, VoxelType};
use std::io::BufReader;
use std::path::Path;

/// The dims, type and byte order a `name_WxHxD_type[_le|_be].raw` name says.
pub(crate) fn parse_name(name: &str) -> Option<([usize; 3], VoxelType, bool)> {
    let stem = name
        .strip_suffix(".raw")
        .or_else(|| name.strip_suffix(".RAW"))?;
    let mut parts: Vec<&str> = stem.rsplit('_').collect();
    let mut big = false;
    match parts.first() {
        Some(&"be") => {
            big = true;
            parts.remove(0);
        }
        Some(&"le") => {
            parts.remove(0);
        }
        _ => {}
    }
    // Name, dims and type: at least three parts.
    if parts.len() < 3 {
        return None;
    }
    let vt = match parts[0] {
        "uint8" => VoxelType::U8,
        "int8" => VoxelType::I8,
        "uint16" => VoxelType::U16,
        "int16" => VoxelType::I16,
        "uint32" => VoxelType::U32,
        "int32" => VoxelType::I32,
        "float32" => VoxelType::F32,
        "float64" => VoxelType::F64,
        _ => return None,
    };
    let d: Vec<usize> = parts[1]
        .split('x')
        .map(|s| s.parse().ok())
        .collect::<Option<_>>()?;
    match d[..] {
        [w, h, dd] => Some(([w, h, dd], vt, big)),
        _ => None,
    }
}

/// The dims, type and byte order the file's name says, or an error.
fn parse(path: &Path) -> Result<([usize; 3], VoxelType, bool)> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    parse_name(&name).ok_or_else(|| {
        FileError::new(
            path,
            "a .raw file must be named name_WxHxD_type.raw (type uint8, int8, uint16, int16, \
             uint32, int32, float32 or float64), e.g. skull_256x256x256_uint8.raw",
        )
    })
}

/// What the name says (spacing 1); the file is not opened.
pub(crate) fn header(path: &Path) -> Result<Header> {
    let (dims, vt, _) = parse(path)?;
    Ok(Header::of_grid(dims, vt, [1.0; 3]))
}

/// The box `[lo, hi)`, row by row at its offsets.
pub(crate) fn read_box(
    path: &Path,
    lo: [usize; 3],
    hi: [usize; 3],
    opts: &ReadOptions,
) -> Result<(Header, Samples)> {
    let (dims, vt, big) = parse(path)?;
    let region = Region::new(path, dims, lo, hi, vt)?;
    let need = need_bytes(dims, vt, path)?;
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    let (_, len) = open_file(path)?;
    check_len(path, len, need, &what)?;
    let mut sink = BoxSink::new(region, vt, big, path, opts)?;
    let part = Part {
        file: path.to_path_buf(),
        offset: 0,
        len: need as u64,
    };
    read_parts(&[part], &mut sink)?;
    Ok((Header::of_grid(dims, vt, [1.0; 3]), sink.finish(path)?))
}

pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    let (dims, vt, big) = parse(path)?;
    let need = need_bytes(dims, vt, path)?;
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    let (file, len) = open_file(path)?;
    check_len(path, len, need, &what)?;
    let mut sink = Sink::new(dims, vt, big, path, opts)?;
    fill_from(
        &mut BufReader::with_capacity(CHUNK, file),
        &mut sink,
        path,
        Codec::Raw,
    )?;
    Ok(volume(dims, [1.0; 3], sink.finish(path)?, path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(
            parse_name("skull_256x256x256_uint8.raw"),
            Some(([256, 256, 256], VoxelType::U8, false))
        );
        assert_eq!(
            parse_name("a_b_64x64x93_uint16_be.raw"),
            Some(([64, 64, 93], VoxelType::U16, true))
        );
        assert_eq!(parse_name("skull_256x256_uint8.raw"), None);
        assert_eq!(parse_name("skull_256x256x2_uint64.raw"), None);
        assert_eq!(parse_name("256x256x2_uint8.raw"), None);
        assert_eq!(parse_name("x_256x256xq_uint8.raw"), None);
    }
}
