//! Dispatch to the format readers by file name.
//!
//! Every reader keeps the stored values exactly as they are in the file
//! (converted to native byte order) and reports bad input as one
//! [`FileError`] naming the offending file, and the line for text headers.

use crate::{FileError, Result, Volume, VoxelType};
use std::path::Path;

// The format readers.
mod descriptor;
mod mhd;
mod nifti;
mod nrrd;
mod raw;
mod vti;

// What the readers share, one job each.
mod boxed;
mod files;
mod header_text;
mod inflate;
mod progress;
mod sink;
mod streams;

/// How a volume is read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// Show a progress bar on stderr when a read takes longer than a second
    /// and stderr is a terminal (never in CI logs). Default: true.
    pub progress: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { progress: true }
    }
}

/// The volume formats we read, as told by the file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The seed's volume descriptor, `*.volume`.
    Descriptor,
    /// NRRD, attached `*.nrrd` or detached `*.nhdr`.
    Nrrd,
    /// MetaImage, `*.mhd` (+ data file) or `*.mha`.
    MetaImage,
    /// VTK XML image data, `*.vti`.
    Vti,
    /// NIfTI-1 single file, `*.nii` or `*.nii.gz`.
    Nifti,
    /// Raw data with the dims and type in the name, `name_WxHxD_type.raw`.
    Raw,
}

/// The formats, as an error message lists them.
pub const FORMATS: &str =
    "a seed descriptor (.volume), NRRD (.nrrd, .nhdr), MetaImage (.mhd, .mha), \
     VTK image data (.vti), NIfTI-1 (.nii, .nii.gz) or raw data named name_WxHxD_type.raw \
     (type uint8, int8, uint16, int16, uint32, int32, float32 or float64)";

impl Format {
    /// The format a file name says, or `None` when it names none we read.
    pub fn from_path(path: &Path) -> Option<Format> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        let ends = |s: &str| name.len() > s.len() && name.ends_with(s);
        if ends(".volume") {
            Some(Format::Descriptor)
        } else if ends(".nrrd") || ends(".nhdr") {
            Some(Format::Nrrd)
        } else if ends(".mhd") || ends(".mha") {
            Some(Format::MetaImage)
        } else if ends(".vti") {
            Some(Format::Vti)
        } else if ends(".nii") || ends(".nii.gz") {
            Some(Format::Nifti)
        } else if ends(".raw") {
            Some(Format::Raw)
        } else {
            None
        }
    }
}

/// Reads any volume format we take, chosen by the file name.
pub fn read_volume(path: &Path) -> Result<Volume> {
    read_volume_with(path, &ReadOptions::default())
}

/// Reads any volume format we take, chosen by the file name, with options.
pub fn read_volume_with(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    if let Some(dims) = crate::synthetic::parse_name(path) {
        return crate::synthetic::synthetic(dims?, path);
    }
    let v = match Format::from_path(path) {
        Some(Format::Descriptor) => descriptor::read(path, opts),
        Some(Format::Nrrd) => nrrd::read(path, opts),
        Some(Format::MetaImage) => mhd::read(path, opts),
        Some(Format::Vti) => vti::read(path, opts),
        Some(Format::Nifti) => nifti::read(path, opts),
        Some(Format::Raw) => raw::read(path, opts),
        None => Err(unknown(path)),
    }?;
    finite_size(path, v.extent)?;
    Ok(v)
}

/// What a volume's header says, read without its data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// The stored type.
    pub voxel_type: VoxelType,
    /// Physical size before normalisation, as [`Volume::extent`].
    pub extent: [f64; 3],
    /// `|spacing|` between voxel centres, as [`Volume::spacing`].
    pub spacing: [f64; 3],
    /// Where the voxel axes point, when the file says.
    pub orientation: Option<crate::Orientation>,
}

impl Header {
    /// A grid's header with `extent = dims × spacing`.
    pub(crate) fn of_grid(dims: [usize; 3], voxel_type: VoxelType, spacing: [f64; 3]) -> Header {
        Header {
            dims,
            voxel_type,
            extent: crate::extent_of(dims, spacing),
            spacing,
            orientation: None,
        }
    }
}

/// A box of a volume's voxels, as [`read_volume_box`] reads it.
#[derive(Debug, Clone, PartialEq)]
pub struct SubVolume {
    /// The box's voxels: `dims = hi − lo`, `i` fastest, with the **whole**
    /// volume's `spacing` and `extent` (so `extent` is not `dims × spacing`,
    /// and [`Volume::normalised_size`] is that of the whole volume).
    pub volume: Volume,
    /// The whole volume's dims.
    pub full_dims: [usize; 3],
    /// The box's first voxel in the whole volume (`lo`).
    pub origin: [usize; 3],
}

/// The dims, type, extent and spacing of the volume at `path`, from its
/// header alone (so ranks can agree on bricks before reading): no data file
/// is opened. `.nii.gz` inflates only its 348-byte header; `.vti` reads the
/// XML up to its appended data (all of the file when the data are inline).
pub fn read_header(path: &Path) -> Result<Header> {
    if let Some(dims) = crate::synthetic::parse_name(path) {
        return Ok(Header::of_grid(dims?, VoxelType::U8, [1.0; 3]));
    }
    let h = match Format::from_path(path) {
        Some(Format::Descriptor) => descriptor::header(path),
        Some(Format::Nrrd) => nrrd::header(path),
        Some(Format::MetaImage) => mhd::header(path),
        Some(Format::Vti) => vti::header(path),
        Some(Format::Nifti) => nifti::header(path),
        Some(Format::Raw) => raw::header(path),
        None => Err(unknown(path)),
    }?;
    finite_size(path, h.extent)?;
    Ok(h)
}

/// A physical size must be a positive finite number on every axis (a
/// spacing of 1e308 times a few hundred voxels is not).
fn finite_size(path: &Path, extent: [f64; 3]) -> Result<()> {
    if extent.iter().all(|e| e.is_finite() && *e > 0.0) {
        return Ok(());
    }
    Err(FileError::new(
        path,
        format!(
            "the spacing gives a physical size of {} x {} x {}: each must be a positive finite number",
            extent[0], extent[1], extent[2]
        ),
    ))
}

/// Voxels `[lo, hi)` per axis (`hi` exclusive) of the volume at `path`, as
/// a [`SubVolume`] whose volume has `dims = hi − lo` and the whole volume's
/// spacing and extent. Each voxel equals that of [`read_volume_with`] (no
/// `flipped` is applied: for a flipped volume, ask for the mirrored z-range
/// and call [`Volume::flip_z`] on the result).
///
/// Memory is the box plus fixed buffers, not the whole volume:
/// uncompressed data (seed descriptor slabs, raw NRRD, MetaImage, NIfTI,
/// named raw files, VTI appended raw) are read row by row at their offsets;
/// gzip and zlib streams (NRRD, `.nii.gz`, MetaImage) are inflated in
/// order, keeping only the box; VTI zlib blocks are inflated only where they
/// hold part of the box. Not streaming: VTI inline (base64 `binary`),
/// appended base64 and `ascii` data are decoded whole first (VTK writes
/// those only for small files).
///
/// The checks are those of the full read (the data's length, or a stream's
/// length read to its end; a corrupt VTI zlib block outside the box is
/// not inflated and so not seen); a box that is empty or reaches outside
/// the dims is an error naming the file.
pub fn read_volume_box(
    path: &Path,
    lo: [usize; 3],
    hi: [usize; 3],
    opts: &ReadOptions,
) -> Result<SubVolume> {
    let (header, samples) = if let Some(dims) = crate::synthetic::parse_name(path) {
        let dims = dims?;
        let region = boxed::Region::new(path, dims, lo, hi, VoxelType::U8)?;
        let samples = crate::synthetic::synthetic_box(dims, lo, region.dims(), path)?;
        (Header::of_grid(dims, VoxelType::U8, [1.0; 3]), samples)
    } else {
        match Format::from_path(path) {
            Some(Format::Descriptor) => descriptor::read_box(path, lo, hi, opts)?,
            Some(Format::Nrrd) => nrrd::read_box(path, lo, hi, opts)?,
            Some(Format::MetaImage) => mhd::read_box(path, lo, hi, opts)?,
            Some(Format::Vti) => vti::read_box(path, lo, hi, opts)?,
            Some(Format::Nifti) => nifti::read_box(path, lo, hi, opts)?,
            Some(Format::Raw) => raw::read_box(path, lo, hi, opts)?,
            None => return Err(unknown(path)),
        }
    };
    finite_size(path, header.extent)?;
    let dims = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    debug_assert_eq!(samples.len(), dims.iter().product::<usize>());
    Ok(SubVolume {
        volume: Volume {
            dims,
            spacing: header.spacing,
            extent: header.extent,
            samples,
            path: path.to_path_buf(),
        },
        full_dims: header.dims,
        origin: lo,
    })
}

fn unknown(path: &Path) -> FileError {
    FileError::new(path, format!("unknown volume format: expected {FORMATS}"))
}
