//! NRRD (teem's "nearly raw raster data"): attached `.nrrd` (header, blank
//! line, data) and detached `.nhdr` (`data file:` names the data), `raw`
//! and `gzip` encodings, any scalar type up to 32 bits, float and double.

use super::boxed::{read_parts, stream_from, BoxSink, Part, Region};
use super::files::{open_file, read_head, relative_to};
use super::header_text::{line_text, lines, parse_dim, parse_spacing};
use super::inflate::check_inflatable;
use super::sink::{check_len, long, need_bytes, short, volume, Sink};
use super::streams::{fill_from, skip, skip_lines, Codec, CHUNK};
use super::{Header, ReadOptions};
use crate::{FileError, Orientation, Result, Samples, Space, Volume, VoxelType};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// A header longer than this is not one (teem's are a few hundred bytes).
const MAX_HEADER: usize = 1 << 20;

/// The voxel type an NRRD `type:` names, or `None` for one we don't read.
pub(crate) fn voxel_type(name: &str) -> Option<VoxelType> {
    let n = name.split_whitespace().collect::<Vec<_>>().join(" ");
    Some(match n.as_str() {
        "signed char" | "int8" | "int8_t" => VoxelType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => VoxelType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            VoxelType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            VoxelType::U16
        }
        "int" | "signed int" | "int32" | "int32_t" => VoxelType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => VoxelType::U32,
        "float" => VoxelType::F32,
        "double" => VoxelType::F64,
        _ => return None,
    })
}

/// One `space directions:` entry: the vector's norm and the vector.
type Direction = (f64, [f64; 3]);

/// The vectors in a `space directions:` value with their norms; `none` (a
/// non-spatial axis) gives `None`.
fn directions(path: &Path, no: usize, s: &str) -> Result<Vec<Option<Direction>>> {
    let bad = |why: &str| FileError::at_line(path, no, format!("space directions: {why}"));
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
        } else if let Some(r) = rest.strip_prefix('(') {
            let end = r.find(')').ok_or_else(|| bad("a `(` has no `)`"))?;
            let mut v = Vec::new();
            for c in r[..end].split(',') {
                v.push(
                    c.trim()
                        .parse::<f64>()
                        .map_err(|_| bad(&format!("`{}` is not a number", c.trim())))?,
                );
            }
            // The norm scaled by the largest component, so (1e200, 1e200,
            // 0) is 1.41e200 and not an overflow to infinity.
            let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let norm = if m > 0.0 && m.is_finite() {
                m * v.iter().map(|x| (x / m) * (x / m)).sum::<f64>().sqrt()
            } else {
                m
            };
            let mut vec = [0.0; 3];
            for (d, x) in vec.iter_mut().zip(&v) {
                *d = *x;
            }
            out.push(Some((norm, vec)));
            rest = r[end + 1..].trim_start();
        } else {
            return Err(bad("expected vectors such as (1,0,0) or `none`"));
        }
    }
    Ok(out)
}

/// What the header says.
struct Parsed {
    dims: [usize; 3],
    spacing: [f64; 3],
    vt: VoxelType,
    big: bool,
    gzip: bool,
    byte_skip: i64,
    line_skip: u64,
    /// The file with the data, and where in it they (or their gzip stream)
    /// begin, before any skips.
    data_path: PathBuf,
    offset: u64,
    /// From `space` and `space directions`, when the space is anatomical.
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

/// The patient space a `space:` value names (right- or left-handed
/// names: a left-handed space is a right-handed one with `x` reversed),
/// and the sign to apply to `x`; `None` for a non-anatomical space.
fn anatomical_space(v: &str) -> Option<(Space, f64)> {
    Some(match v.trim().to_ascii_lowercase().as_str() {
        "right-anterior-superior" | "ras" => (Space::Ras, 1.0),
        "left-anterior-superior" | "las" => (Space::Ras, -1.0),
        "left-posterior-superior" | "lps" => (Space::Lps, 1.0),
        _ => return None,
    })
}

fn parse(path: &Path) -> Result<Parsed> {
    let head = read_head(path, MAX_HEADER)?;
    if !head.starts_with(b"NRRD000") {
        return Err(FileError::at_line(
            path,
            1,
            "not a NRRD file: the first line is not NRRD0001..NRRD0005",
        ));
    }
    // Fields by name: (value, line).
    let mut fields: HashMap<String, (String, usize)> = HashMap::new();
    let mut data_offset = None;
    let mut last_line = 1;
    for (no, raw, after) in lines(&head) {
        last_line = no;
        if no == 1 {
            continue;
        }
        if raw.is_empty() {
            data_offset = Some(after);
            break;
        }
        let line = line_text(path, no, raw)?;
        if line.starts_with('#') || line.contains(":=") {
            continue; // comments and key/value pairs carry nothing we need
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(FileError::at_line(
                path,
                no,
                "not a NRRD field (expected `name: value`)",
            ));
        };
        let mut key = key.trim().to_string();
        if key == "datafile" {
            key = "data file".into();
        }
        if let Some((_, first)) = fields.get(&key) {
            return Err(FileError::at_line(
                path,
                no,
                format!("field `{key}` given twice (first on line {first})"),
            ));
        }
        fields.insert(key, (value.trim().to_string(), no));
    }
    if data_offset.is_none() && head.len() == MAX_HEADER {
        return Err(FileError::new(
            path,
            "no blank line ends the header within its first 1 MiB",
        ));
    }
    let field = |k: &str| fields.get(k).map(|(v, l)| (v.as_str(), *l));
    let required = |k: &str| {
        field(k).ok_or_else(|| {
            FileError::at_line(
                path,
                last_line,
                format!("the required field `{k}:` is missing"),
            )
        })
    };

    let (tname, tline) = required("type")?;
    let vt = voxel_type(tname).ok_or_else(|| {
        FileError::at_line(
            path,
            tline,
            format!(
                "type `{tname}` is not read (int8, uint8, int16, uint16, int32, uint32, float, double)"
            ),
        )
    })?;
    let (dim_s, dim_line) = required("dimension")?;
    let dimension: usize = dim_s.parse().map_err(|_| {
        FileError::at_line(
            path,
            dim_line,
            format!("dimension: `{dim_s}` is not a number"),
        )
    })?;
    let (sizes_s, sizes_line) = required("sizes")?;
    let sizes = sizes_s
        .split_whitespace()
        .map(|s| parse_dim(path, sizes_line, "sizes", s))
        .collect::<Result<Vec<_>>>()?;
    if sizes.len() != dimension {
        return Err(FileError::at_line(
            path,
            sizes_line,
            format!("sizes: {} values for dimension {dimension}", sizes.len()),
        ));
    }
    // A leading axis of size 1 (one component per voxel) is dropped.
    let first = match dimension {
        3 => 0,
        4 if sizes[0] == 1 => 1,
        _ => {
            return Err(FileError::at_line(
                path,
                dim_line,
                format!("dimension {dimension}: only 3-D scalar volumes are read"),
            ))
        }
    };
    let dims = [sizes[first], sizes[first + 1], sizes[first + 2]];

    let mut spacing = [1.0f64; 3];
    let mut orientation = None;
    if let Some((v, l)) = field("space directions") {
        let dirs = directions(path, l, v)?;
        if dirs.len() != dimension {
            return Err(FileError::at_line(
                path,
                l,
                format!(
                    "space directions: {} entries for dimension {dimension}",
                    dirs.len()
                ),
            ));
        }
        for (axis, s) in spacing.iter_mut().enumerate() {
            match dirs[first + axis].map(|(n, _)| n) {
                Some(n) if n.is_finite() && n > 0.0 => *s = n,
                Some(n) if n > 0.0 => {
                    return Err(FileError::at_line(
                        path,
                        l,
                        format!("space directions: axis {axis}'s vector is not finite ({n})"),
                    ))
                }
                _ => {
                    return Err(FileError::at_line(
                        path,
                        l,
                        format!("space directions: axis {axis} has no non-zero vector"),
                    ))
                }
            }
        }
        if let Some((space, x_sign)) = field("space").and_then(|(v, _)| anatomical_space(v)) {
            let axes: [[f64; 3]; 3] = std::array::from_fn(|a| {
                let [x, y, z] = dirs[first + a].map(|(_, v)| v).unwrap_or_default();
                [x_sign * x, y, z]
            });
            orientation = Some(Orientation {
                space,
                axes,
                source: "the NRRD space directions",
            });
        }
    } else if let Some((v, l)) = field("spacings") {
        let parts: Vec<&str> = v.split_whitespace().collect();
        if parts.len() != dimension {
            return Err(FileError::at_line(
                path,
                l,
                format!("spacings: {} values for dimension {dimension}", parts.len()),
            ));
        }
        for (axis, s) in spacing.iter_mut().enumerate() {
            *s = parse_spacing(path, l, "spacings", parts[first + axis])?;
        }
    }

    let (enc, enc_line) = required("encoding")?;
    let gzip = match enc {
        "raw" => false,
        "gzip" | "gz" => true,
        other => {
            return Err(FileError::at_line(
                path,
                enc_line,
                format!("encoding `{other}` is not read (raw, gzip)"),
            ))
        }
    };
    let big = match field("endian") {
        Some(("little", _)) => false,
        Some(("big", _)) => true,
        Some((other, l)) => {
            return Err(FileError::at_line(
                path,
                l,
                format!("endian: `{other}` is neither `little` nor `big`"),
            ))
        }
        None if vt.size() > 1 => {
            return Err(FileError::at_line(
                path,
                last_line,
                format!(
                    "the field `endian:` is missing, and {} data needs it",
                    vt.name()
                ),
            ))
        }
        None => false,
    };
    let int_field = |k: &str| -> Result<i64> {
        match field(k) {
            None => Ok(0),
            Some((v, l)) => match v.parse::<i64>() {
                Ok(n) if n >= -1 => Ok(n),
                _ => Err(FileError::at_line(
                    path,
                    l,
                    format!("{k}: `{v}` is not a valid count"),
                )),
            },
        }
    };
    let byte_skip = int_field("byte skip")?;
    let line_skip = int_field("line skip")?.max(0) as u64;
    if byte_skip == -1 && gzip {
        return Err(FileError::at_line(
            path,
            field("byte skip").map_or(last_line, |f| f.1),
            "byte skip: -1 is only allowed with raw encoding",
        ));
    }

    // Where the data is: a detached file, or after the header's blank line.
    let (data_path, offset) = match field("data file") {
        Some((v, l)) => {
            let parts: Vec<&str> = v.split_whitespace().collect();
            if parts.first() == Some(&"LIST") || (v.contains('%') && parts.len() >= 4) {
                return Err(FileError::at_line(
                    path,
                    l,
                    "data file: only a single file name is read (no LIST or format form)",
                ));
            }
            (relative_to(path, v), 0u64)
        }
        None => match data_offset {
            Some(o) => (path.to_path_buf(), o as u64),
            None => {
                return Err(FileError::at_line(
                    path,
                    last_line,
                    "no data: neither a `data file:` field nor a blank line followed by data",
                ))
            }
        },
    };

    Ok(Parsed {
        dims,
        spacing,
        vt,
        big,
        gzip,
        byte_skip,
        line_skip,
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
        gzip,
        byte_skip,
        line_skip,
        data_path,
        offset,
        ..
    } = parse(path)?;
    let need = need_bytes(dims, vt, path)?;
    let what = format!("{}x{}x{} {}", dims[0], dims[1], dims[2], vt.name());
    let (mut file, len) = open_file(&data_path)?;
    let avail = len.saturating_sub(offset);
    let start = if gzip {
        check_inflatable(&data_path, avail, need, &what)?;
        offset
    } else if byte_skip == -1 {
        // The data are the last bytes of the file.
        if avail < need as u64 {
            return Err(short(&data_path, need, avail as usize, &what));
        }
        len - need as u64
    } else {
        if line_skip == 0 {
            check_len(
                &data_path,
                avail.saturating_sub(byte_skip as u64),
                need,
                &what,
            )?;
        }
        offset
    };
    file.seek(SeekFrom::Start(start))
        .map_err(|e| FileError::io(&data_path, &e))?;
    let mut sink = Sink::new(dims, vt, big, path, opts)?;
    let reader = BufReader::with_capacity(CHUNK, file);
    let (mut src, codec): (Box<dyn Read>, Codec) = if gzip {
        (
            Box::new(flate2::bufread::MultiGzDecoder::new(reader)),
            Codec::Gzip,
        )
    } else {
        (Box::new(reader), Codec::Raw)
    };
    skip_lines(&mut src, line_skip, &data_path, codec)?;
    if byte_skip > 0 {
        skip(&mut src, byte_skip as u64, &data_path, codec)?;
    }
    fill_from(&mut src, &mut sink, &data_path, codec)?;
    Ok(volume(dims, spacing, sink.finish(&data_path)?, path))
}

/// The box `[lo, hi)`, with the same checks as [`read`]: raw data are read
/// row by row at their offsets (after a `line skip`, found by reading the
/// lines); gzip data are inflated as a stream, keeping only the box.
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
    let avail = len.saturating_sub(p.offset);
    let part = |offset: u64| Part {
        file: data_path.clone(),
        offset,
        len: need as u64,
    };
    let mut sink;
    if p.gzip {
        check_inflatable(data_path, avail, need, &what)?;
        file.seek(SeekFrom::Start(p.offset))
            .map_err(|e| FileError::io(data_path, &e))?;
        sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
        let reader = BufReader::with_capacity(CHUNK, file);
        let mut src = flate2::bufread::MultiGzDecoder::new(reader);
        skip_lines(&mut src, p.line_skip, data_path, Codec::Gzip)?;
        if p.byte_skip > 0 {
            skip(&mut src, p.byte_skip as u64, data_path, Codec::Gzip)?;
        }
        stream_from(&mut src, &mut sink, data_path, Codec::Gzip)?;
    } else if p.byte_skip == -1 {
        // The data are the last bytes of the file.
        if avail < need as u64 {
            return Err(short(data_path, need, avail as usize, &what));
        }
        sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
        read_parts(&[part(len - need as u64)], &mut sink)?;
    } else if p.line_skip == 0 {
        let skip = p.byte_skip as u64;
        check_len(data_path, avail.saturating_sub(skip), need, &what)?;
        sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
        read_parts(&[part(p.offset + skip)], &mut sink)?;
    } else {
        // Where the data start is known only once the lines are read.
        file.seek(SeekFrom::Start(p.offset))
            .map_err(|e| FileError::io(data_path, &e))?;
        let mut src = BufReader::new(file);
        skip_lines(&mut src, p.line_skip, data_path, Codec::Raw)?;
        if p.byte_skip > 0 {
            skip(&mut src, p.byte_skip as u64, data_path, Codec::Raw)?;
        }
        let start = src
            .stream_position()
            .map_err(|e| FileError::io(data_path, &e))?;
        let left = len.saturating_sub(start);
        if left < need as u64 {
            return Err(short(data_path, need, left as usize, &what));
        }
        if left > need as u64 {
            return Err(long(data_path, need, &left.to_string(), &what));
        }
        sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
        read_parts(&[part(start)], &mut sink)?;
    }
    Ok((header, sink.finish(data_path)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_nrrd_type_name() {
        let names: &[(&[&str], VoxelType)] = &[
            (&["signed char", "int8", "int8_t"], VoxelType::I8),
            (
                &["uchar", "unsigned char", "uint8", "uint8_t"],
                VoxelType::U8,
            ),
            (
                &[
                    "short",
                    "short int",
                    "signed short",
                    "signed short int",
                    "int16",
                    "int16_t",
                ],
                VoxelType::I16,
            ),
            (
                &[
                    "ushort",
                    "unsigned short",
                    "unsigned short int",
                    "uint16",
                    "uint16_t",
                ],
                VoxelType::U16,
            ),
            (&["int", "signed int", "int32", "int32_t"], VoxelType::I32),
            (
                &["uint", "unsigned int", "uint32", "uint32_t"],
                VoxelType::U32,
            ),
            (&["float"], VoxelType::F32),
            (&["double"], VoxelType::F64),
        ];
        for (list, vt) in names {
            for n in *list {
                assert_eq!(voxel_type(n), Some(*vt), "{n}");
            }
        }
        assert_eq!(voxel_type("unsigned   short"), Some(VoxelType::U16));
        assert_eq!(voxel_type("longlong"), None);
        assert_eq!(voxel_type("block"), None);
    }

    #[test]
    fn space_directions_norms() {
        let d = directions(Path::new("h"), 1, "none (3,4,0) (0,0,-2)  (0.6,0.8,0)").unwrap();
        let norms: Vec<Option<f64>> = d.iter().map(|v| v.map(|(n, _)| n)).collect();
        assert_eq!(norms, vec![None, Some(5.0), Some(2.0), Some(1.0)]);
        assert_eq!(d[2].unwrap().1, [0.0, 0.0, -2.0]);
        assert!(directions(Path::new("h"), 1, "(1,0,0) [0,1,0]").is_err());
        assert!(directions(Path::new("h"), 1, "(1,0,0").is_err());
    }
}
