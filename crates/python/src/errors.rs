//! translucentvr's errors as Python exceptions: the message is the one
//! `tvr` prints after `tvr: error: ` (file and line named); the type says
//! what kind of thing went wrong.

use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyValueError,
};
use pyo3::PyErr;
use tvr_error::FileError;

/// The exception for `e`: an `OSError` subclass when a file could not be
/// found, opened or read to its end, else `ValueError` (bad contents,
/// bad settings).
pub fn py_err(e: FileError) -> PyErr {
    let text = e.to_string();
    // FileError::io's words, also when a scene line traces them.
    let m = e.message.as_str();
    if m.ends_with("no such file") {
        PyFileNotFoundError::new_err(text)
    } else if m.ends_with("permission denied") {
        PyPermissionError::new_err(text)
    } else if m.ends_with("is a directory, not a file") {
        PyIsADirectoryError::new_err(text)
    } else if m.contains("file ends early")
        || m.contains("cannot write into folder")
        || m.contains("is not a regular file")
        || (m.starts_with("folder ") && m.ends_with("does not exist"))
    {
        PyOSError::new_err(text)
    } else {
        PyValueError::new_err(text)
    }
}

/// `Result<T, FileError>` into a Python result.
pub trait IntoPy<T> {
    /// The value, or the exception [`py_err`] gives.
    fn py(self) -> pyo3::PyResult<T>;
}

impl<T> IntoPy<T> for tvr_error::Result<T> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(py_err)
    }
}
