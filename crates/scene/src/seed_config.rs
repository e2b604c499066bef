//! The seed's 9-line config file (§ 4.2.2): volume path, R, G, B, A curve
//! paths, slice count, shadow-map resolution, `flipped`/`not flipped`,
//! `objdiv`/`halfvecdiv`. Relative paths are relative to the config file.

use crate::{Decomposition, Scene, TransferSource};
use std::path::{Path, PathBuf};
use tvr_error::{FileError, Result};

/// Parses the text of a seed config at `path` into a scene with docs/design.md's
/// defaults for everything the config does not say.
pub fn parse(text: &str, path: &Path) -> Result<Scene> {
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut lines: Vec<&str> = text.lines().map(str::trim).collect();
    while lines.last() == Some(&"") {
        lines.pop();
    }
    if lines.is_empty() {
        return Err(FileError::new(
            path,
            "config is empty; a seed config has 9 lines (volume, R, G, B, A curves, slices, shadow-map resolution, flipped, decomposition)",
        ));
    }
    if lines.len() != 9 {
        return Err(FileError::new(
            path,
            format!(
                "config has {} lines; a seed config has exactly 9 (volume, R, G, B, A curves, slices, shadow-map resolution, flipped, decomposition)",
                lines.len()
            ),
        ));
    }
    if let Some(n) = lines.iter().position(|l| l.is_empty()) {
        return Err(FileError::at_line(path, n + 1, "line is empty"));
    }
    let rel = |s: &str| -> PathBuf { dir.join(s) };
    let count = |n: usize, what: &str, max: usize| -> Result<usize> {
        match lines[n].parse::<usize>() {
            Ok(v) if v > max => Err(FileError::at_line(
                path,
                n + 1,
                format!("{what} must be at most {max}, found {v}"),
            )),
            Ok(v) if v > 0 => Ok(v),
            Ok(_) => Err(FileError::at_line(
                path,
                n + 1,
                format!("{what} must be at least 1, found 0"),
            )),
            Err(_) => Err(FileError::at_line(
                path,
                n + 1,
                format!(
                    "{what} must be a positive whole number, found `{}`",
                    lines[n]
                ),
            )),
        }
    };
    let slices = count(5, "slice count", crate::MAX_SLICES)?;
    let shadow_res = count(6, "shadow-map resolution", crate::MAX_SHADOW_RES)?;
    let flipped = match lines[7] {
        "flipped" => true,
        "not flipped" => false,
        w => {
            return Err(FileError::at_line(
                path,
                8,
                format!("expected `flipped` or `not flipped`, found `{w}`"),
            ))
        }
    };
    let decomposition =
        Decomposition::parse(lines[8]).map_err(|m| FileError::at_line(path, 9, m))?;
    let mut scene = Scene::for_volume(rel(lines[0]));
    scene.path = path.to_path_buf();
    scene.flipped = flipped;
    scene.transfer =
        TransferSource::Files([rel(lines[1]), rel(lines[2]), rel(lines[3]), rel(lines[4])]);
    scene.render.slices = Some(slices);
    scene.render.shadow_res = shadow_res;
    scene.render.decomposition = decomposition;
    scene.lines = Some([1, 2, 3, 4, 5]);
    Ok(scene)
}
