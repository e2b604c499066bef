//! MetaImage (ITK's MetaIO): `.mhd` with an `ElementDataFile` beside it,
//! or `.mha` with `ElementDataFile = LOCAL` and the data after the header;
//! raw or zlib-compressed (`CompressedData = True`).

use super::boxed::{inflate_stream, read_parts, stream_from, BoxSink, Part, Region};
use super::files::{open_file, read_head, relative_to};
use super::header_text::{line_text, lines, parse_dim, parse_spacing, three};
use super::inflate::{check_inflatable, inflate_into};
use super::sink::{check_len, need_bytes, short, volume, Sink};
use super::streams::{fill_from, Codec, CHUNK};
use super::{Header, ReadOptions};
use crate::{FileError, Orientation, Result, Samples, Space, Volume, VoxelType};
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// A header longer than this is not one.
const MAX_HEADER: usize = 1 << 20;

fn voxel_type(name: &str) -> Option<VoxelType> {
    Some(match name {
        "MET_UCHAR" => VoxelType::U8,
        "MET_CHAR" => VoxelType::I8,
        "MET_USHORT" => VoxelType::U16,
        "MET_SHORT" => VoxelType::I16,
        "MET_UINT" => VoxelType::U32,
        "MET_INT" => VoxelType::I32,
        "MET_FLOAT" => VoxelType::F32,
        "MET_DOUBLE" => VoxelType::F64,
        _ => return None,
    })
}

fn boolean(path: &Path, no: usize, key: &str, v: &str) -> Result<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" => Ok(true),
        "false" | "0" | "no" => Ok(false),
        _ => Err(FileError::at_line(
            path,
            no,
            format!("{key}: `{v}` is neither True nor False"),
        )),
    }
}

/// What the header says.
struct Parsed {
    dims: [usize; 3],
    spacing: [f64; 3],
    vt: VoxelType,
    big: bool,
    compressed: bool,
    header_size: i64,
    compressed_size: Option<i64>,
    /// `ElementDataFile = LOCAL`.
    local: bool,
    /// The file with the data and where they begin.
    data_path: PathBuf,
    offset: u64,
    /// From `TransformMatrix` (ITK's LPS space).
    orientation: Option<Orientation>,
}

/// The header's dims, type, spacing and orientation; the data file is not
/// opened.
pub(crate) fn header(path: &Path) -> Result<Header> {
    let p = parse(path)?;
    let mut h = Header::of_grid(p.dims, p.vt, p.spacing);
    h.orientation = p.orientation;
    Ok(h)
}

/// `TransformMatrix` (also spelt `Rotation` or `Orientation`): nine
/// numbers, the direction of voxel axis 0 first (ITK writes the direction
/// matrix's columns), in ITK's patient space, LPS. (`AnatomicalOrientation`
/// alone is not read: its letters' meaning differs between writers.)
fn transform(path: &Path, key: &str, value: &str, line: usize) -> Result<Orientation> {
    let bad = |why: String| FileError::at_line(path, line, format!("{key}: {why}"));
    let v: Vec<f64> = value
        .split_whitespace()
        .map(|x| {
            x.parse::<f64>()
                .map_err(|_| bad(format!("`{x}` is not a number")))
        })
        .collect::<Result<_>>()?;
    if v.len() != 9 {
        return Err(bad(format!("{} numbers, not 9", v.len())));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(bad("a number is not finite".into()));
    }
    Ok(Orientation {
        space: Space::Lps,
        axes: std::array::from_fn(|a| [v[3 * a], v[3 * a + 1], v[3 * a + 2]]),
        source: "the MetaImage TransformMatrix",
    })
}

fn parse(path: &Path) -> Result<Parsed> {
    let head = read_head(path, MAX_HEADER)?;
    // Keys by lower-case name: (key as written, value, line).
    let mut fields: HashMap<String, (String, String, usize)> = HashMap::new();
    let mut data_offset = None;
    let mut last_line = 1;
    for (no, raw, after) in lines(&head) {
        last_line = no;
        let line = line_text(path, no, raw)?.trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(FileError::at_line(
                path,
                no,
                "not a MetaImage header line (expected `Key = Value`)",
            ));
        };
        let (key, value) = (key.trim(), value.trim());
        let lower = key.to_ascii_lowercase();
        if let Some((_, _, first)) = fields.get(&lower) {
            return Err(FileError::at_line(
                path,
                no,
                format!("`{key}` given twice (first on line {first})"),
            ));
        }
        let last = lower == "elementdatafile";
        fields.insert(lower, (key.to_string(), value.to_string(), no));
        if last {
            // ElementDataFile ends the header; LOCAL data start right after.
            data_offset = Some(after);
            break;
        }
    }
    let Some(data_offset) = data_offset else {
        return Err(FileError::at_line(
            path,
            last_line,
            "no `ElementDataFile` line ends the header",
        ));
    };
    let field = |k: &str| fields.get(k).map(|(n, v, l)| (n.as_str(), v.as_str(), *l));
    let required = |k: &str, name: &str| {
        field(k).ok_or_else(|| {
            FileError::at_line(
                path,
                last_line,
                format!("the required key `{name}` is missing"),
            )
        })
    };

    if let Some((_, v, l)) = field("objecttype") {
        if v != "Image" {
            return Err(FileError::at_line(
                path,
                l,
                format!("ObjectType `{v}` is not an Image"),
            ));
        }
    }
    let (_, nd, nd_line) = required("ndims", "NDims")?;
    if nd != "3" {
        return Err(FileError::at_line(
            path,
            nd_line,
            format!("NDims `{nd}`: only 3-D volumes are read"),
        ));
    }
    let (k, v, l) = required("dimsize", "DimSize")?;
    let d = three(path, l, k, v)?;
    let dims = [
        parse_dim(path, l, k, d[0])?,
        parse_dim(path, l, k, d[1])?,
        parse_dim(path, l, k, d[2])?,
    ];
    let mut spacing = [1.0; 3];
    if let Some((k, v, l)) = field("elementspacing").or_else(|| field("elementsize")) {
        let s = three(path, l, k, v)?;
        for axis in 0..3 {
            spacing[axis] = parse_spacing(path, l, k, s[axis])?;
        }
    }
    let orientation = match field("transformmatrix")
        .or_else(|| field("rotation"))
        .or_else(|| field("orientation"))
    {
        Some((k, v, l)) => Some(transform(path, k, v, l)?),
        None => None,
    };
    let (_, tname, tline) = required("elementtype", "ElementType")?;
    let vt = voxel_type(tname).ok_or_else(|| {
        FileError::at_line(
            path,
            tline,
            format!(
                "ElementType `{tname}` is not read (MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, \
                 MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE)"
            ),
        )
    })?;
    if let Some((k, v, l)) = field("elementnumberofchannels") {
        if v != "1" {
            return Err(FileError::at_line(
                path,
                l,
                format!("{k} `{v}`: only one channel is read"),
            ));
        }
    }
    if let Some((k, v, l)) = field("binarydata") {
        if !boolean(path, l, k, v)? {
            return Err(FileError::at_line(
                path,
                l,
                "ASCII data (BinaryData = False) is not read",
            ));
        }
    }
    let mut big = false;
    if let Some((k, v, l)) =
        field("binarydatabyteordermsb").or_else(|| field("elementbyteordermsb"))
    {
        big = boolean(path, l, k, v)?;
    }
    let compressed = match field("compresseddata") {
        Some((k, v, l)) => boolean(path, l, k, v)?,
        None => false,
    };
    let count = |k: &str| -> Result<Option<i64>> {
        match field(k) {
            None => Ok(None),
            Some((name, v, l)) => match v.parse::<i64>() {
                Ok(n) if n >= -1 => Ok(Some(n)),
                _ => Err(FileError::at_line(
                    path,
                    l,
                    format!("{name}: `{v}` is not a valid count"),
                )),
            },
        }
    };
    let header_size = count("headersize")?.unwrap_or(0);
    let compressed_size = count("compresseddatasize")?;

    let (_, file_s, file_line) = required("elementdatafile", "ElementDataFile")?;
    let (data_path, offset) = if file_s == "LOCAL" {
        (path.to_path_buf(), data_offset as u64)
    } else if file_s.starts_with("LIST") || file_s.contains('%') {
        return Err(FileError::at_line(
            path,
            file_line,
            "ElementDataFile: only LOCAL or a single file name is read",
        ));
    } else {
        (relative_to(path, file_s), header_size.max(0) as u64)
    };

    Ok(Parsed {
        dims,
        spacing,
        vt,
        big,
        compressed,
        header_size,
        compressed_size,
        local: file_s == "LOCAL",
        data_path,
        offset,
        orientation,
    })
}

pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    let Parsed {
        dims,
        spacing,
        vt,
        big,
        compressed,
        header_size,
        compressed_size,
        local,
        data_path,
        offset,
        ..
    } = parse(path)?;
    let need = need_bytes(dims, vt, path)?;
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    let (mut file, len) = open_file(&data_path)?;
    if compressed {
        let avail = len.saturating_sub(offset);
        let take = compressed_size
            .filter(|&n| n > 0)
            .map_or(avail, |n| (n as u64).min(avail));
        check_inflatable(&data_path, take, need, &what)?;
        file.seek(SeekFrom::Start(offset))
            .map_err(|e| FileError::io(&data_path, &e))?;
        let mut input = Vec::new();
        // `take` is bounded by the file's length.
        input
            .try_reserve_exact(take as usize)
            .map_err(|_| FileError::new(&data_path, "cannot allocate the compressed data"))?;
        file.take(take)
            .read_to_end(&mut input)
            .map_err(|e| FileError::io(&data_path, &e))?;
        let mut sink = Sink::new(dims, vt, big, path, opts)?;
        if input.starts_with(&[0x1f, 0x8b]) {
            let mut gz = flate2::bufread::MultiGzDecoder::new(&input[..]);
            fill_from(&mut gz, &mut sink, &data_path, Codec::Gzip)?;
        } else {
            inflate_into(&input, &mut sink, &data_path, "zlib")?;
        }
        return Ok(volume(dims, spacing, sink.finish(&data_path)?, path));
    }
    let start = if header_size == -1 && !local {
        // The data are the last bytes of the file.
        if len < need as u64 {
            return Err(short(&data_path, need, len as usize, &what));
        }
        len - need as u64
    } else {
        check_len(&data_path, len.saturating_sub(offset), need, &what)?;
        offset
    };
    file.seek(SeekFrom::Start(start))
        .map_err(|e| FileError::io(&data_path, &e))?;
    let mut sink = Sink::new(dims, vt, big, path, opts)?;
    let mut src = BufReader::with_capacity(CHUNK, file);
    fill_from(&mut src, &mut sink, &data_path, Codec::Raw)?;
    Ok(volume(dims, spacing, sink.finish(&data_path)?, path))
}

/// The box `[lo, hi)`, with the same checks as [`read`]: uncompressed data
/// are read row by row at their offsets; compressed data (zlib, or gzip
/// told by its magic) are inflated as a stream from the file, keeping only
/// the box.
pub(crate) fn read_box(
    path: &Path,
    lo: [usize; 3],
    hi: [usize; 3],
    opts: &ReadOptions,
) -> Result<(Header, Samples)> {
    let p = parse(path)?;
    let region = Region::new(path, p.dims, lo, hi, p.vt)?;
    let header = Header::of_grid(p.dims, p.vt, p.spacing);
    let data_path = &p.data_path;
    let need = need_bytes(p.dims, p.vt, path)?;
    let what = format!("{}x{}x{} {}", p.dims[0], p.dims[1], p.dims[2], p.vt.name());
    let (mut file, len) = open_file(data_path)?;
    if p.compressed {
        let avail = len.saturating_sub(p.offset);
        let take = p
            .compressed_size
            .filter(|&n| n > 0)
            .map_or(avail, |n| (n as u64).min(avail));
        check_inflatable(data_path, take, need, &what)?;
        file.seek(SeekFrom::Start(p.offset))
            .map_err(|e| FileError::io(data_path, &e))?;
        let mut sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
        let mut src = BufReader::with_capacity(CHUNK, file.take(take));
        let magic = src.fill_buf().map_err(|e| FileError::io(data_path, &e))?;
        if magic.starts_with(&[0x1f, 0x8b]) {
            let mut gz = flate2::bufread::MultiGzDecoder::new(src);
            stream_from(&mut gz, &mut sink, data_path, Codec::Gzip)?;
        } else {
            inflate_stream(&mut src, &mut sink, data_path, "zlib")?;
        }
        return Ok((header, sink.finish(data_path)?));
    }
    let start = if p.header_size == -1 && !p.local {
        // The data are the last bytes of the file.
        if len < need as u64 {
            return Err(short(data_path, need, len as usize, &what));
        }
        len - need as u64
    } else {
        check_len(data_path, len.saturating_sub(p.offset), need, &what)?;
        p.offset
    };
    let mut sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
    let part = Part {
        file: data_path.clone(),
        offset: start,
        len: need as u64,
    };
    read_parts(&[part], &mut sink)?;
    Ok((header, sink.finish(data_path)?))
}
