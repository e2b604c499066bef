//! Dispatch to the format readers by file name.
//!
//! Every reader keeps the stored values exactly as they are in the file
//! (converted to native byte order) and reports bad input as one
//! [`FileError`] naming the offending file, and the line for text headers.

use crate::{FileError, Result, Volume};
use std::path::Path;

mod common;
mod descriptor;
mod mhd;
mod nifti;
mod nrrd;
mod raw;
mod vti;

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
    match Format::from_path(path) {
        Some(Format::Descriptor) => descriptor::read(path, opts),
        Some(Format::Nrrd) => nrrd::read(path, opts),
        Some(Format::MetaImage) => mhd::read(path, opts),
        Some(Format::Vti) => vti::read(path, opts),
        Some(Format::Nifti) => nifti::read(path, opts),
        Some(Format::Raw) => raw::read(path, opts),
        None => Err(FileError::new(
            path,
            format!("unknown volume format: expected {FORMATS}"),
        )),
    }
}
