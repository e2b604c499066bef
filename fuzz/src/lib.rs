//! What the fuzz targets share: the parsers read files, so each input is
//! written to a file of the right name in a folder of this process, then
//! read through the same public call the binary makes.

use std::path::PathBuf;

/// Writes `data` to `<temp>/tvr-fuzz-<pid>/<name>` and returns the path.
pub fn as_file(name: &str, data: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tvr-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    let p = dir.join(name);
    std::fs::write(&p, data).expect("the input written");
    p
}

/// Reads a volume file's header and then the whole volume, as `tvr info`
/// and `tvr render` do; errors are the expected outcome of most inputs.
pub fn read_volume_file(name: &str, data: &[u8]) {
    let p = as_file(name, data);
    if tvr_volume::read_header(&p).is_ok() {
        let _ = tvr_volume::read_volume(&p);
    }
}
