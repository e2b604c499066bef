//! The seed's volume descriptor (`*.volume`, seed §4.2.3): `name=value`
//! lines, `#` comments, then the data files whose bytes concatenate.

use super::boxed::{read_parts, BoxSink, Part, Region};
use super::files::{open_file, relative_to};
use super::header_text::{line_text, lines};
use super::sink::{check_len, need_bytes, Sink};
use super::streams::{fill_exact, Codec};
use super::{Header, ReadOptions};
use crate::{FileError, Result, Samples, Volume, VoxelType};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

/// A descriptor is a few lines; anything larger is not one.
const MAX_DESCRIPTOR: usize = 1 << 20;

/// One `name=value` and the line it is on.
struct Field {
    value: String,
    line: usize,
}

/// What the descriptor says.
struct Parsed {
    dims: [usize; 3],
    extent: [f64; 3],
    vt: VoxelType,
    big: bool,
    /// The data files, each with the line that names it.
    files: Vec<(PathBuf, usize)>,
}

impl Parsed {
    fn header(&self) -> Header {
        let d = self.dims;
        Header {
            dims: d,
            voxel_type: self.vt,
            extent: self.extent,
            spacing: [
                self.extent[0] / d[0] as f64,
                self.extent[1] / d[1] as f64,
                self.extent[2] / d[2] as f64,
            ],
            // A seed descriptor declares no orientation.
            orientation: None,
        }
    }
}

/// The descriptor's dims, type and extent; no data file is opened.
pub(crate) fn header(path: &Path) -> Result<Header> {
    Ok(parse(path)?.header())
}

fn parse(path: &Path) -> Result<Parsed> {
    let text = super::files::read_head(path, MAX_DESCRIPTOR + 1)?;
    if text.len() > MAX_DESCRIPTOR {
        return Err(FileError::new(
            path,
            "is larger than 1 MiB: not a volume descriptor",
        ));
    }
    const KEYS: [&str; 8] = [
        "width",
        "height",
        "depth",
        "sizex",
        "sizey",
        "sizez",
        "voxeltype",
        "endian",
    ];
    let mut fields: [Option<Field>; 8] = Default::default();
    let mut files: Vec<(PathBuf, usize)> = Vec::new();
    let mut last_line = 0;
    for (no, raw, _) in lines(&text) {
        last_line = no;
        let line = line_text(path, no, raw)?.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            files.push((relative_to(path, line), no));
            continue;
        };
        let key = key.trim().to_ascii_lowercase();
        // A trailing `# comment` after a value is tolerated.
        let value = value.split('#').next().unwrap_or("").trim();
        let Some(slot) = KEYS.iter().position(|&k| k == key) else {
            return Err(FileError::at_line(
                path,
                no,
                format!("unknown key `{key}` (known: {})", KEYS.join(", ")),
            ));
        };
        if let Some(first) = &fields[slot] {
            return Err(FileError::at_line(
                path,
                no,
                format!("`{key}` given twice (first on line {})", first.line),
            ));
        }
        fields[slot] = Some(Field {
            value: value.to_string(),
            line: no,
        });
    }
    let get = |k: usize| fields[k].as_ref();
    let missing = |k: usize| {
        FileError::at_line(
            path,
            last_line.max(1),
            format!("the required key `{}` is missing", KEYS[k]),
        )
    };

    let mut dims = [0usize; 3];
    for (axis, d) in dims.iter_mut().enumerate() {
        let f = get(axis).ok_or_else(|| missing(axis))?;
        *d = super::header_text::parse_dim(path, f.line, KEYS[axis], &f.value)?;
    }
    let mut extent = [dims[0] as f64, dims[1] as f64, dims[2] as f64];
    for (axis, e) in extent.iter_mut().enumerate() {
        if let Some(f) = get(3 + axis) {
            *e = super::header_text::parse_spacing(path, f.line, KEYS[3 + axis], &f.value)?;
        }
    }
    let vt_field = get(6).ok_or_else(|| missing(6))?;
    let (vt, mut big) = match vt_field.value.as_str() {
        "unsigned-char" => (VoxelType::U8, false),
        "unsigned-short" => (VoxelType::U16, false),
        "float-msb" => (VoxelType::F32, true),
        other => {
            return Err(FileError::at_line(
                path,
                vt_field.line,
                format!(
                    "unknown voxeltype `{other}` (known: unsigned-char, unsigned-short, float-msb)"
                ),
            ))
        }
    };
    if let Some(f) = get(7) {
        let want_big = match f.value.to_ascii_lowercase().as_str() {
            "big" => true,
            "little" => false,
            other => {
                return Err(FileError::at_line(
                    path,
                    f.line,
                    format!("endian: `{other}` is neither `big` nor `little`"),
                ))
            }
        };
        if vt == VoxelType::F32 && !want_big {
            return Err(FileError::at_line(
                path,
                f.line,
                "endian=little contradicts voxeltype float-msb (big-endian by name)",
            ));
        }
        if vt == VoxelType::U16 {
            big = want_big;
        }
    }
    if files.is_empty() {
        return Err(FileError::at_line(
            path,
            last_line.max(1),
            "no data files listed (lines after the keys name them)",
        ));
    }

    Ok(Parsed {
        dims,
        extent,
        vt,
        big,
        files,
    })
}

/// Opens every data file and checks that together they hold exactly the
/// bytes the dims need, before any memory is reserved for the voxels;
/// returns the files with their lengths.
fn open_data(path: &Path, p: &Parsed) -> Result<Vec<(File, u64)>> {
    let (dims, vt, files) = (p.dims, p.vt, &p.files);
    let need = need_bytes(dims, vt, path)?;
    let what = format!(
        "{}x{}x{} {} (from {})",
        dims[0],
        dims[1],
        dims[2],
        vt.name(),
        path.display()
    );
    // Check the lengths before reserving memory: nothing is allocated for
    // files that cannot fit, and the message gives exact figures.
    let mut opened = Vec::with_capacity(files.len());
    let mut total: u64 = 0;
    for (file, line) in files {
        let (f, len) = open_file(file).map_err(|e| {
            FileError::at_line(
                path,
                *line,
                format!("data file {}: {}", file.display(), e.message),
            )
        })?;
        total = total.saturating_add(len);
        opened.push((f, len));
    }
    let last = &files[files.len() - 1].0;
    check_len(last, total, need, &what).map_err(|mut e| {
        if files.len() > 1 {
            e.message
                .push_str(&format!(" in its {} data files together", files.len()));
        }
        e
    })?;
    Ok(opened)
}

pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    let p = parse(path)?;
    let opened = open_data(path, &p)?;
    let mut sink = Sink::new(p.dims, p.vt, p.big, path, opts)?;
    for ((f, len), (file, _)) in opened.into_iter().zip(&p.files) {
        fill_exact(&mut f.take(len), &mut sink, len as usize, file, Codec::Raw)?;
    }
    let last = &p.files[p.files.len() - 1].0;
    let samples = sink.finish(last)?;
    let h = p.header();
    Ok(Volume {
        dims: h.dims,
        spacing: h.spacing,
        extent: h.extent,
        samples,
        path: path.to_path_buf(),
    })
}

/// The box `[lo, hi)`: the data files' lengths are checked as by [`read`],
/// then each row of the box is read at its offset, mapped to the file that
/// holds it.
pub(crate) fn read_box(
    path: &Path,
    lo: [usize; 3],
    hi: [usize; 3],
    opts: &ReadOptions,
) -> Result<(Header, Samples)> {
    let p = parse(path)?;
    let region = Region::new(path, p.dims, lo, hi, p.vt)?;
    let opened = open_data(path, &p)?;
    let parts: Vec<Part> = opened
        .into_iter()
        .zip(&p.files)
        .map(|((_, len), (file, _))| Part {
            file: file.clone(),
            offset: 0,
            len,
        })
        .collect();
    let mut sink = BoxSink::new(region, p.vt, p.big, path, opts)?;
    read_parts(&parts, &mut sink)?;
    let last = &p.files[p.files.len() - 1].0;
    Ok((p.header(), sink.finish(last)?))
}
