//! What the XML of a `.vti` file says: the VTKFile, ImageData, Piece,
//! PointData and DataArray tags found and checked, giving the dims,
//! spacing, voxel type, header integers (size, byte order, compression)
//! and where the chosen array's data are.

use super::array::truncated;
use super::xml::{get, line_at, owned, parse_tag, Attrs};
use crate::read::files::read_head;
use crate::read::Header;
use crate::{FileError, Orientation, Result, Space, VoxelType};
use std::path::Path;

/// The voxel type a DataArray `type` names (VTK's current names and the
/// legacy `Char`/`UnsignedChar`), or `None` for one we don't read.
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

/// Walks the tags of `buf` once, keeping what [`parse`] checks; stops at
/// `<AppendedData>`, as the bytes after it are data, not markup.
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
pub(super) fn check_start(path: &Path) -> Result<()> {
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
pub(super) struct Parsed {
    /// Voxels along x, y, z, from `WholeExtent`.
    pub(super) dims: [usize; 3],
    /// `|Spacing|`, 1 where absent.
    pub(super) spacing: [f64; 3],
    /// From `Direction` and the signs of `Spacing`, when either turns an
    /// axis (a world frame: VTK has no anatomy).
    orientation: Option<Orientation>,
    /// The chosen array's voxel type.
    pub(super) vt: VoxelType,
    /// `byte_order="BigEndian"`.
    pub(super) big: bool,
    /// Bytes of each header integer (`header_type`: 4 or 8).
    pub(super) hs: usize,
    /// `compressor="vtkZLibDataCompressor"`.
    pub(super) compressed: bool,
    /// The chosen DataArray's attributes.
    attrs: Attrs,
    /// The offset just after the chosen DataArray's tag (inline data).
    pub(super) content: usize,
    /// The chosen DataArray's line, for messages.
    pub(super) line: usize,
    /// `<AppendedData>`: its encoding, the offset after its `_`, and the
    /// offset of its tag.
    pub(super) appended: Option<(Option<String>, usize, usize)>,
}

impl Parsed {
    /// The volume's header, `extent = dims × spacing`.
    pub(super) fn header(&self) -> Header {
        let mut h = Header::of_grid(self.dims, self.vt, self.spacing);
        h.orientation = self.orientation;
        h
    }

    /// The chosen array's `format`, `ascii` when absent (VTK's default).
    pub(super) fn format(&self) -> &str {
        get(&self.attrs, "format").unwrap_or("ascii")
    }

    /// For an appended array: the AppendedData encoding and where in the
    /// file the array's bytes begin (not yet checked against its length).
    pub(super) fn appended_at(&self, buf: &[u8], path: &Path) -> Result<(Encoding, u64)> {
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

/// How `<AppendedData>` holds its bytes.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Encoding {
    /// The bytes as they are (`encoding="raw"`).
    Raw,
    /// Base64 text (`encoding="base64"`).
    Base64,
}

/// Parses the XML of `buf` (the whole file, or all of it up to the `_`
/// that starts the appended data).
pub(super) fn parse(path: &Path, buf: &[u8]) -> Result<Parsed> {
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
    let mut sign = [1.0f64; 3];
    if let Some(s) = get(&image, "Spacing") {
        let v: Vec<f64> = numbers(s, 3, "Spacing", image_line, path)?;
        for axis in 0..3 {
            sign[axis] = v[axis].signum();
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
    // `Direction`: the 3 × 3 matrix row by row, its columns the voxel
    // axes' directions (VTK's vtkImageData convention).
    let direction = match get(&image, "Direction") {
        Some(d) => {
            let v: Vec<f64> = numbers(d, 9, "Direction", image_line, path)?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(at(
                    image_line,
                    format!("Direction=\"{d}\" has a non-finite value"),
                ));
            }
            Some(v)
        }
        None => None,
    };
    let orientation = match direction {
        None if sign.iter().all(|&s| s > 0.0) => None,
        d => {
            let m = d.unwrap_or_else(|| vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
            Some(Orientation {
                space: Space::World,
                axes: std::array::from_fn(|a| [0, 1, 2].map(|row| m[3 * row + a] * sign[a])),
                source: "the VTI Direction and Spacing",
            })
        }
    };
    Ok(Parsed {
        dims,
        spacing,
        orientation,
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
