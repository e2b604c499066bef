//! The one error type every stage of translucentvr reports: a message that
//! names the offending file and, where there is one, the line.
//!
//! Bad input must give exactly one clear message and a non-zero exit, so all
//! readers and parsers return [`FileError`] and the binary prints it once.

use std::fmt;
use std::path::{Path, PathBuf};

/// An error about one input file (or the command line, when `path` is empty).
#[derive(Debug, Clone, PartialEq)]
pub struct FileError {
    /// The file the error is about; empty for command-line errors.
    pub path: PathBuf,
    /// 1-based line number, when the error is about one line of a text file.
    pub line: Option<usize>,
    /// What is wrong, in words a user can act on.
    pub message: String,
}

impl FileError {
    /// An error about the file as a whole.
    pub fn new(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        FileError {
            path: path.as_ref().to_path_buf(),
            line: None,
            message: message.into(),
        }
    }

    /// An error about one line (1-based) of a text file.
    pub fn at_line(path: impl AsRef<Path>, line: usize, message: impl Into<String>) -> Self {
        FileError {
            path: path.as_ref().to_path_buf(),
            line: Some(line),
            message: message.into(),
        }
    }

    /// An error about the command line or settings, not about a file.
    pub fn usage(message: impl Into<String>) -> Self {
        FileError {
            path: PathBuf::new(),
            line: None,
            message: message.into(),
        }
    }

    /// An I/O error while opening or reading `path`.
    pub fn io(path: impl AsRef<Path>, err: &std::io::Error) -> Self {
        let path = path.as_ref();
        let what = if path.is_dir() {
            "is a directory, not a file".to_string()
        } else {
            match err.kind() {
                std::io::ErrorKind::NotFound => "no such file".to_string(),
                std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
                std::io::ErrorKind::UnexpectedEof => "file ends early (truncated)".to_string(),
                _ => err.to_string(),
            }
        };
        FileError::new(path, what)
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.path.as_os_str().is_empty(), self.line) {
            (true, _) => write!(f, "{}", self.message),
            (false, None) => write!(f, "{}: {}", self.path.display(), self.message),
            (false, Some(l)) => write!(f, "{}:{}: {}", self.path.display(), l, self.message),
        }
    }
}

impl std::error::Error for FileError {}

/// Shorthand for results that fail with a [`FileError`].
pub type Result<T> = std::result::Result<T, FileError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_and_line() {
        let e = FileError::at_line("a/b.cfg", 3, "not a number");
        assert_eq!(e.to_string(), "a/b.cfg:3: not a number");
        let e = FileError::new("x.raw", "too short");
        assert_eq!(e.to_string(), "x.raw: too short");
        assert_eq!(FileError::usage("bad flag").to_string(), "bad flag");
    }

    #[test]
    fn io_error_on_directory_says_directory() {
        let dir = std::env::temp_dir();
        let err = std::fs::read(&dir).unwrap_err();
        let e = FileError::io(&dir, &err);
        assert!(e.message.contains("directory"), "{}", e.message);
    }
}
