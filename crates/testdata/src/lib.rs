//! Where the tests find their data, in one place (and, in [`kit`], the
//! helpers several test suites share).
//!
//! - [`data_dir`]: the folder of the real data sets, `TVR_DATA` if set, else
//!   `../shared/data` beside the repository (a relative `TVR_DATA` is taken
//!   from the repository root).
//! - [`carried_dir`]: the small real data sets the repository itself
//!   carries (`data/` at its root; see `data/README.md`), laid out as in
//!   the data folder.
//! - [`file`] / [`files`]: a test asks for data-set files by their path
//!   relative to the data folder. It gets them from the data folder, or else
//!   from the carried copies. When they are in neither, under CI
//!   (`CI=true`) the test panics, naming the file and `TVR_DATA`; otherwise
//!   [`skip`] prints one line `skipped: <test>: needs <path> from TVR_DATA
//!   (<dir>), which is missing` to stderr, appends it to the file named by
//!   `TVR_SKIPPED` when that is set (cargo hides the stderr of passing
//!   tests; `scripts/test.sh` lists the file's lines at the end), and the
//!   call returns `None` so that the test can return early:
//!
//! ```no_run
//! let Some(cfg) = tvr_testdata::file("seed_format/cthead/cthead.cfg") else {
//!     return;
//! };
//! # let _ = cfg;
//! ```

pub mod kit;

use std::io::Write;
use std::path::{Path, PathBuf};

/// The variable naming the data folder.
pub const DATA_VAR: &str = "TVR_DATA";

/// The variable naming a file that every skip line is appended to.
pub const SKIPPED_VAR: &str = "TVR_SKIPPED";

/// The repository root (two folders above this crate).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The data folder: `TVR_DATA` when set and not empty (relative to the
/// repository root when relative), else `<repository root>/../shared/data`.
pub fn data_dir() -> PathBuf {
    match std::env::var_os(DATA_VAR) {
        Some(d) if !d.is_empty() => repo_root().join(d),
        _ => repo_root().join("../shared/data"),
    }
}

/// The folder of the data sets the repository carries: `<repository
/// root>/data`.
pub fn carried_dir() -> PathBuf {
    repo_root().join("data")
}

/// A carried data-set file, `rel` under [`carried_dir`]; panics when it is
/// not there (it is part of the repository).
#[track_caller]
pub fn carried(rel: &str) -> PathBuf {
    let p = carried_dir().join(rel);
    assert!(
        p.exists(),
        "{} is missing: the repository carries it (data/README.md)",
        p.display()
    );
    p
}

/// Whether this runs under CI (`CI=true`), where missing data is a failure.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// `rel` from the data folder, else from the carried copies; else `None`
/// after [`skip`] (or a panic under CI).
#[track_caller]
pub fn file(rel: &str) -> Option<PathBuf> {
    files(&[rel]).map(|mut v| v.remove(0))
}

/// Every path of `rels`, each from the data folder or else from the carried
/// copies; when any is in neither, `None` after one [`skip`] line naming
/// the first missing one (or a panic under CI).
#[track_caller]
pub fn files(rels: &[&str]) -> Option<Vec<PathBuf>> {
    let (data, carried) = (data_dir(), carried_dir());
    let found: Vec<Option<PathBuf>> = rels
        .iter()
        .map(|rel| {
            [data.join(rel), carried.join(rel)]
                .into_iter()
                .find(|p| p.exists())
        })
        .collect();
    let missing: Vec<&str> = rels
        .iter()
        .zip(&found)
        .filter(|(_, f)| f.is_none())
        .map(|(r, _)| *r)
        .collect();
    let Some(first) = missing.first() else {
        return Some(found.into_iter().flatten().collect());
    };
    let more = match missing.len() {
        1 => String::new(),
        n => format!(" (and {} more)", n - 1),
    };
    let why = format!(
        "needs {first}{more} from {DATA_VAR} ({}), which is missing",
        data.display()
    );
    if in_ci() {
        panic!(
            "{}: {why}; CI=true, where the data sets must be there (set {DATA_VAR} to the data folder)",
            test_name()
        );
    }
    skip(&why);
    None
}

/// Records that the running test is skipped: writes `skipped: <test>:
/// <why>` to stderr and appends it to the file named by `TVR_SKIPPED`, if
/// set. The caller then returns.
pub fn skip(why: &str) {
    let line = format!("skipped: {}: {why}\n", test_name());
    eprint!("{line}");
    if let Some(path) = std::env::var_os(SKIPPED_VAR).filter(|p| !p.is_empty()) {
        // One write of one line in append mode: lines from tests running at
        // once, in threads or processes, do not mix.
        let written = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| f.write_all(line.as_bytes()));
        if let Err(e) = written {
            panic!("{SKIPPED_VAR}={}: {e}", Path::new(&path).display());
        }
    }
}

/// The running test's name, `<test binary>::<test>`: the binary's file name
/// without cargo's hash, and the name libtest gives the test's thread.
pub fn test_name() -> String {
    let exe = std::env::current_exe()
        .ok()
        .and_then(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_default();
    // Cargo names test binaries `<target>-<16 hex digits>`.
    let bin = match exe.rsplit_once('-') {
        Some((b, h)) if h.len() == 16 && h.bytes().all(|c| c.is_ascii_hexdigit()) => b,
        _ => exe.as_str(),
    };
    match std::thread::current().name() {
        Some(t) if t != "main" => format!("{bin}::{t}"),
        _ => bin.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_test_name_holds_the_binary_and_the_test() {
        assert_eq!(
            test_name(),
            "tvr_testdata::tests::the_test_name_holds_the_binary_and_the_test"
        );
    }

    #[test]
    fn a_carried_file_is_found_without_the_data_folder() {
        // Found in the data folder or in the carried copies, never skipped.
        let p = file("fuel/fuel.nii.gz").expect("the carried fuel");
        assert!(p.is_file());
        assert!(carried("headsq_quarter/headsq_quarter.nhdr").is_file());
    }

    #[test]
    fn the_carried_files_equal_the_data_folder_ones() {
        for rel in [
            "fuel/fuel.nii.gz",
            "headsq_quarter/headsq_quarter.nhdr",
            "headsq_quarter/headsq_quarter_64x64x93_uint16_le.raw",
        ] {
            let shared = data_dir().join(rel);
            if !shared.exists() {
                let why = format!(
                    "needs {rel} from {DATA_VAR} ({}), which is missing",
                    data_dir().display()
                );
                assert!(
                    !in_ci(),
                    "{why}; CI=true, where the data sets must be there"
                );
                skip(&why);
                return;
            }
            let a = std::fs::read(carried(rel)).unwrap();
            let b = std::fs::read(&shared).unwrap();
            assert!(
                a == b,
                "{rel}: the carried copy differs from {}",
                shared.display()
            );
        }
    }
}
