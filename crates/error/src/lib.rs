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

/// Characters of a message shown at most: a message that echoes a line
/// or a token of a hostile file (a 50 MB line, 3 GB of NULs) is cut.
pub const MAX_MESSAGE_CHARS: usize = 400;

/// `s` cut to [`MAX_MESSAGE_CHARS`] characters, saying how much was left out.
fn clipped(s: &str) -> std::borrow::Cow<'_, str> {
    match s.char_indices().nth(MAX_MESSAGE_CHARS) {
        None => s.into(),
        Some((at, _)) => format!("{}… ({} more bytes)", &s[..at], s.len() - at).into(),
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = clipped(&self.message);
        match (self.path.as_os_str().is_empty(), self.line) {
            (true, _) => write!(f, "{m}"),
            (false, None) => write!(f, "{}: {m}", self.path.display()),
            (false, Some(l)) => write!(f, "{}:{}: {m}", self.path.display(), l),
        }
    }
}

/// Largest text file read (configs, descriptors, curves, TOML scenes,
/// headers): anything larger is not one of ours.
pub const MAX_TEXT_BYTES: u64 = 1 << 20;

/// Checks that `path` is a regular file before it is opened (a FIFO would
/// block the open, a device such as `/dev/zero` never ends) and returns
/// its length; a directory, a FIFO, a device or a socket is one clear
/// error.
pub fn regular_file(path: &Path) -> Result<u64> {
    let meta = std::fs::metadata(path).map_err(|e| FileError::io(path, &e))?;
    if meta.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    if !meta.is_file() {
        return Err(FileError::new(
            path,
            "is not a regular file (a FIFO, device or socket), so it is not read",
        ));
    }
    Ok(meta.len())
}

/// Reads a text file of ours whole: a regular file of at most
/// [`MAX_TEXT_BYTES`], else one clear error naming it.
pub fn read_text_file(path: &Path, what: &str) -> Result<Vec<u8>> {
    let len = regular_file(path)?;
    if len > MAX_TEXT_BYTES {
        return Err(FileError::new(
            path,
            format!(
                "is {len} bytes; a {what} is at most {MAX_TEXT_BYTES} bytes, so this is not one"
            ),
        ));
    }
    let mut bytes = std::fs::read(path).map_err(|e| FileError::io(path, &e))?;
    // A UTF-8 byte-order mark is not part of the first line.
    if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
        bytes.drain(..3);
    }
    Ok(bytes)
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
    fn long_messages_are_cut() {
        let e = FileError::at_line(
            "c.curve",
            1,
            format!("`{}` is not a number", "x".repeat(5000)),
        );
        let shown = e.to_string();
        assert!(
            shown.chars().count() < MAX_MESSAGE_CHARS + 60,
            "{}",
            shown.len()
        );
        assert!(shown.ends_with("more bytes)"), "{shown}");
        assert_eq!(FileError::usage("short").to_string(), "short");
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let p = std::env::temp_dir().join(format!("tvr-fifo-{}", std::process::id()));
        let c = std::ffi::CString::new(p.to_str().unwrap()).unwrap();
        // SAFETY: `c` is a valid NUL-terminated path for the call's duration.
        assert_eq!(unsafe { libc_mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = regular_file(&p).unwrap_err();
        assert!(e.message.contains("not a regular file"), "{e}");
        std::fs::remove_file(&p).unwrap();
        assert!(regular_file(Path::new("/dev/zero")).is_err());
    }

    extern "C" {
        #[link_name = "mkfifo"]
        fn libc_mkfifo(path: *const std::ffi::c_char, mode: u32) -> i32;
    }

    #[test]
    fn a_bom_is_dropped_and_big_text_refused() {
        let p = std::env::temp_dir().join(format!("tvr-bom-{}", std::process::id()));
        std::fs::write(&p, b"\xEF\xBB\xBFline\n").unwrap();
        assert_eq!(read_text_file(&p, "config").unwrap(), b"line\n");
        std::fs::write(&p, vec![b'x'; (MAX_TEXT_BYTES + 1) as usize]).unwrap();
        assert!(read_text_file(&p, "config")
            .unwrap_err()
            .message
            .contains("at most"));
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn io_error_on_directory_says_directory() {
        let dir = std::env::temp_dir();
        let err = std::fs::read(&dir).unwrap_err();
        let e = FileError::io(&dir, &err);
        assert!(e.message.contains("directory"), "{}", e.message);
    }
}
