//! Writing frames: `.png` (8-bit RGB over the background) and `.npy`
//! (`<f4`, H × W × 4, premultiplied, before the background), for the
//! binary and the Python package alike. Files are
//! written beside their destination and renamed into place, so a failed
//! run never leaves a partial file.

use std::io::Write;
use std::path::{Path, PathBuf};
use tvr_composite::Image;
use tvr_error::{FileError, Result};

/// The output kinds, chosen by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// 8-bit RGB PNG.
    Png,
    /// NumPy `<f4` array.
    Npy,
}

/// The format `path` names, or an error naming it.
pub fn format_of(path: &Path) -> Result<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(Format::Png),
        Some("npy") => Ok(Format::Npy),
        _ => Err(FileError::new(path, "output must end in .png or .npy")),
    }
}

/// Checks up front that `path` can be written (its folder exists, it is not
/// a directory), so errors come before any rendering.
pub fn check_writable(path: &Path) -> Result<Format> {
    let f = format_of(path)?;
    if path.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    let dir = parent(path);
    if !dir.is_dir() {
        return Err(FileError::new(
            path,
            format!("folder {} does not exist", dir.display()),
        ));
    }
    // Before any rendering: can a file be made there at all (permissions,
    // a read-only file system)?
    let probe = dir.join(format!(".tvr-write-probe-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
        }
        Err(e) => {
            return Err(FileError::new(
                path,
                format!("cannot write into folder {}: {e}", dir.display()),
            ))
        }
    }
    Ok(f)
}

fn parent(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The bytes of a `.npy` file holding the image.
pub fn npy_bytes(img: &Image) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, 4), }}",
        img.height, img.width
    );
    // Magic (6) + version (2) + header length (2) + dict + '\n', padded to 64.
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = Vec::with_capacity(10 + header.len() + img.pixels.len() * 16);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for p in &img.pixels {
        for c in p {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    out
}

/// The bytes of a PNG of the image over `background`.
pub fn png_bytes(img: &Image, background: [f64; 3]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, img.width as u32, img.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().expect("PNG header into memory");
        w.write_image_data(&img.to_rgb8(background))
            .expect("PNG data into memory");
    }
    out
}

/// Writes `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = parent(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        FileError::io(path, &e)
    })
}

/// Writes the image in the format `path` names.
pub fn write_image(path: &Path, img: &Image, background: [f64; 3]) -> Result<()> {
    let bytes = match format_of(path)? {
        Format::Png => png_bytes(img, background),
        Format::Npy => npy_bytes(img),
    };
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned() {
        let img = Image::transparent(3, 2);
        let b = npy_bytes(&img);
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0);
        assert_eq!(b.len(), 10 + hl + 3 * 2 * 16);
        assert!(std::str::from_utf8(&b[10..10 + hl])
            .unwrap()
            .contains("(2, 3, 4)"));
    }

    #[test]
    fn bad_extension_is_refused() {
        assert!(format_of(Path::new("x.jpg")).is_err());
        assert_eq!(format_of(Path::new("x.PNG")).unwrap(), Format::Png);
    }
}
