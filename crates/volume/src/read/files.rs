//! Opening volume files and reading them whole or in part, with the
//! allocation bounded by what is really there (or by the caller's limit).

use crate::{FileError, Result};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Opens `path` for reading and returns it with its length; a directory or a
/// missing file is one clear error.
pub(crate) fn open_file(path: &Path) -> Result<(File, u64)> {
    // Before opening: a FIFO would block the open.
    tvr_error::regular_file(path)?;
    let file = File::open(path).map_err(|e| FileError::io(path, &e))?;
    let meta = file.metadata().map_err(|e| FileError::io(path, &e))?;
    if meta.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    Ok((file, meta.len()))
}

/// Reads the first `limit` bytes of `path` (all of it when shorter).
pub(crate) fn read_head(path: &Path, limit: usize) -> Result<Vec<u8>> {
    let (file, len) = open_file(path)?;
    let mut buf = Vec::new();
    // Exactly what will be read: growing as it goes would double the
    // buffer past `limit`.
    buf.try_reserve_exact(len.min(limit as u64) as usize)
        .map_err(|_| FileError::new(path, format!("cannot allocate {limit} bytes to read it")))?;
    file.take(limit as u64)
        .read_to_end(&mut buf)
        .map_err(|e| FileError::io(path, &e))?;
    Ok(buf)
}

/// Reads all of `path`; the length comes from the file system, so the
/// allocation is bounded by what is really there.
pub(crate) fn read_all(path: &Path) -> Result<Vec<u8>> {
    let (mut file, len) = open_file(path)?;
    let mut buf = Vec::new();
    buf.try_reserve_exact(len as usize)
        .map_err(|_| FileError::new(path, format!("cannot allocate {len} bytes to read it")))?;
    file.read_to_end(&mut buf)
        .map_err(|e| FileError::io(path, &e))?;
    Ok(buf)
}

/// `path` resolved against the folder of `base` (a header or descriptor).
pub(crate) fn relative_to(base: &Path, path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.parent().unwrap_or(Path::new("")).join(p)
    }
}
