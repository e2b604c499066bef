//! Dispatch to the format readers by file name.

use crate::{FileError, Result, Volume};
use std::path::Path;

/// Reads any volume format we take, chosen by the file name.
pub fn read_volume(path: &Path) -> Result<Volume> {
    Err(FileError::new(path, "no reader yet"))
}
