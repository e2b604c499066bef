//! The scene's own curve files, which `P` writes and `L` reads. The page
//! never names a path: the four files are fixed when the server starts.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use tvr_transfer::{Curve, TransferFunction, CHANNELS};

/// The four curve files of a scene and the curves the viewer started with.
#[derive(Debug)]
pub struct CurveStore {
    paths: [PathBuf; 4],
    initial: TransferFunction,
    /// Whether the files hold the curves `L` should load (the scene named
    /// them, or `P` wrote them in this session), and whether this session
    /// has kept the files' first versions in `.bak` yet.
    state: Mutex<(bool, bool)>,
}

impl CurveStore {
    /// The scene's curve files `files` (R, G, B, A), or, for a scene without
    /// curve files, `<scene stem>Red.curve`, …Green, …Blue, …Alpha beside
    /// `scene`; `initial` are the curves in force at the start.
    pub fn for_scene(
        scene: &Path,
        files: Option<[PathBuf; 4]>,
        initial: TransferFunction,
    ) -> CurveStore {
        let named = files.is_some();
        let paths = files.unwrap_or_else(|| beside(scene));
        CurveStore {
            paths,
            initial,
            state: Mutex::new((named, false)),
        }
    }

    /// The four files, R, G, B, A.
    pub fn paths(&self) -> &[PathBuf; 4] {
        &self.paths
    }

    /// Writes the curves into the four files. Each is written to a
    /// temporary name beside the file it stands for (a symbolic link's
    /// target, so the link keeps pointing at the new curve), synced and
    /// renamed into place. The first save of a session keeps each file's
    /// earlier version in `<file>.bak` (written the same way), so saving
    /// twice keeps what was there before the session. On any failure the
    /// temporary files are removed and the files are as they were, or
    /// (past the first rename) some hold the new curves. Returns the files
    /// written.
    pub fn save(&self, tf: &TransferFunction) -> std::io::Result<Vec<PathBuf>> {
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        // Where each curve really lives: through a symbolic link to its
        // target (a file not there yet stays as named).
        let targets: Vec<PathBuf> = self
            .paths
            .iter()
            .map(|p| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone()))
            .collect();
        let mut temps: Vec<PathBuf> = Vec::new();
        let cleanup = |temps: &[PathBuf]| {
            for t in temps {
                let _ = std::fs::remove_file(t);
            }
        };
        // Everything is written before anything is renamed, so a full disk
        // leaves the old curves (and the old .bak) in place.
        // The .bak renames come first: one that fails leaves every curve
        // as it was.
        let mut baks: Vec<(PathBuf, PathBuf)> = Vec::new();
        let mut renames: Vec<(PathBuf, PathBuf)> = Vec::new();
        for (c, target) in targets.iter().enumerate() {
            let tmp = temp_name(target);
            temps.push(tmp.clone());
            let write = || -> std::io::Result<()> {
                let mut f = std::fs::File::create(&tmp)?;
                f.write_all(tf.curves[c].to_text(CHANNELS[c]).as_bytes())?;
                f.sync_all()
            };
            if let Err(e) = write() {
                cleanup(&temps);
                return Err(with_path(e, &tmp));
            }
            if !st.1 && target.is_file() {
                let bak = bak_name(target);
                let bak_tmp = temp_name(&bak);
                temps.push(bak_tmp.clone());
                let copy = || -> std::io::Result<()> {
                    std::fs::copy(target, &bak_tmp)?;
                    std::fs::File::open(&bak_tmp)?.sync_all()
                };
                if let Err(e) = copy() {
                    cleanup(&temps);
                    return Err(with_path(e, &bak));
                }
                baks.push((bak_tmp, bak));
            }
            renames.push((tmp, target.clone()));
        }
        baks.append(&mut renames);
        let renames = baks;
        for (n, (from, to)) in renames.iter().enumerate() {
            if let Err(e) = std::fs::rename(from, to) {
                cleanup(
                    &renames[n..]
                        .iter()
                        .map(|(f, _)| f.clone())
                        .collect::<Vec<_>>(),
                );
                return Err(with_path(e, to));
            }
        }
        *st = (true, true);
        Ok(self.paths.to_vec())
    }

    /// The last saved curves: the files, once the scene named them or `P`
    /// wrote them; before that, the curves the viewer started with.
    pub fn load(&self) -> Result<(TransferFunction, String), String> {
        let saved = self.state.lock().unwrap_or_else(|e| e.into_inner()).0;
        if !saved {
            return Ok((
                self.initial.clone(),
                "the curves the viewer started with".into(),
            ));
        }
        let mut curves = Vec::with_capacity(4);
        for p in &self.paths {
            curves.push(Curve::read(p).map_err(|e| e.to_string())?);
        }
        let [r, g, b, a]: [Curve; 4] = curves.try_into().expect("four curves");
        Ok((
            TransferFunction {
                curves: [r, g, b, a],
            },
            format!("the curve files {}", names(&self.paths).join(", ")),
        ))
    }
}

/// File names (no folders) of `paths`.
pub fn names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .collect()
}

fn with_path(e: std::io::Error, p: &Path) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", p.display()))
}

/// `<stem>Red.curve` … beside `scene` (the stem keeps only letters,
/// digits, `-`, `_` and `.`).
fn beside(scene: &Path) -> [PathBuf; 4] {
    let dir = match scene.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let stem: String = scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || "-_.".contains(*c))
        .collect();
    let stem = if stem.is_empty() {
        "scene".into()
    } else {
        stem
    };
    CHANNELS.map(|c| dir.join(format!("{stem}{c}.curve")))
}

fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

fn bak_name(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".bak");
    PathBuf::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tvr-server-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn tf(y: f64) -> TransferFunction {
        TransferFunction {
            curves: [
                Curve::constant(y),
                Curve::new(vec![(0.0, 0.0), (0.25, y)]).unwrap(),
                Curve::constant(0.5),
                Curve::new(vec![(0.1, 0.0), (0.9, y)]).unwrap(),
            ],
        }
    }

    #[test]
    fn a_scene_without_files_gets_stem_files_and_load_starts_with_the_initial() {
        let d = dir("stem");
        let store = CurveStore::for_scene(&d.join("head.toml"), None, tf(0.1));
        assert_eq!(store.paths()[0], d.join("headRed.curve"));
        assert_eq!(store.paths()[3], d.join("headAlpha.curve"));
        // A stray file from another session is not "the last saved".
        std::fs::write(d.join("headRed.curve"), "0 1\n").unwrap();
        assert_eq!(store.load().unwrap().0, tf(0.1));
        let written = store.save(&tf(0.7)).unwrap();
        assert_eq!(written.len(), 4);
        assert_eq!(store.load().unwrap().0, tf(0.7));
        // The stray file was kept as the backup.
        assert_eq!(
            std::fs::read_to_string(d.join("headRed.curve.bak")).unwrap(),
            "0 1\n"
        );
        assert!(!d.join("headGreen.curve.bak").exists());
    }

    #[test]
    fn save_keeps_the_previous_version_and_leaves_no_temporary_files() {
        let d = dir("bak");
        let paths = CHANNELS.map(|c| d.join(format!("X{c}.curve")));
        for (c, p) in paths.iter().enumerate() {
            std::fs::write(p, tf(0.2).curves[c].to_text(CHANNELS[c])).unwrap();
        }
        let store = CurveStore::for_scene(&d.join("x.cfg"), Some(paths.clone()), tf(0.2));
        assert_eq!(store.load().unwrap().0, tf(0.2));
        store.save(&tf(0.3)).unwrap();
        store.save(&tf(0.4)).unwrap();
        let alpha = Curve::read(&paths[3]).unwrap();
        assert_eq!(alpha, tf(0.4).curves[3]);
        // Two saves in a session keep the version from before it.
        let bak = Curve::read(&bak_name(&paths[3])).unwrap();
        assert_eq!(bak, tf(0.2).curves[3]);
        let stray: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(stray.is_empty());
    }

    #[test]
    fn a_symlinked_curve_file_updates_its_target() {
        let d = dir("link");
        let real = d.join("real");
        std::fs::create_dir_all(&real).unwrap();
        let paths = CHANNELS.map(|c| d.join(format!("L{c}.curve")));
        for (c, p) in paths.iter().enumerate() {
            let t = real.join(format!("L{c}.curve"));
            std::fs::write(&t, tf(0.2).curves[c].to_text(CHANNELS[c])).unwrap();
            std::os::unix::fs::symlink(&t, p).unwrap();
        }
        let store = CurveStore::for_scene(&d.join("x.cfg"), Some(paths.clone()), tf(0.2));
        store.save(&tf(0.6)).unwrap();
        for (c, p) in paths.iter().enumerate() {
            assert!(std::fs::symlink_metadata(p)
                .unwrap()
                .file_type()
                .is_symlink());
            assert_eq!(Curve::read(p).unwrap(), tf(0.6).curves[c]);
        }
        assert_eq!(
            Curve::read(&real.join("L3.curve.bak")).unwrap(),
            tf(0.2).curves[3]
        );
    }

    #[test]
    fn a_failed_save_leaves_no_temporary_files_and_the_curves_as_they_were() {
        let d = dir("fail");
        let paths = CHANNELS.map(|c| d.join(format!("F{c}.curve")));
        for (c, p) in paths.iter().enumerate() {
            std::fs::write(p, tf(0.2).curves[c].to_text(CHANNELS[c])).unwrap();
        }
        // The alpha curve's .bak cannot be written: a folder is in the way.
        std::fs::create_dir_all(bak_name(&paths[3])).unwrap();
        let store = CurveStore::for_scene(&d.join("x.cfg"), Some(paths.clone()), tf(0.2));
        assert!(store.save(&tf(0.7)).is_err());
        for (c, p) in paths.iter().enumerate() {
            assert_eq!(Curve::read(p).unwrap(), tf(0.2).curves[c]);
        }
        let stray: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(stray.is_empty(), "{stray:?}");
    }

    #[test]
    fn a_save_into_a_missing_folder_fails_and_changes_nothing() {
        let d = dir("missing");
        let store = CurveStore::for_scene(&d.join("no/such/x.cfg"), None, tf(0.2));
        let e = store.save(&tf(0.5)).unwrap_err();
        assert!(e.to_string().contains("no/such"), "{e}");
        assert_eq!(store.load().unwrap().0, tf(0.2));
    }

    #[test]
    fn load_reports_a_broken_file() {
        let d = dir("broken");
        let paths = CHANNELS.map(|c| d.join(format!("Y{c}.curve")));
        for p in &paths {
            std::fs::write(p, "0 0\n").unwrap();
        }
        std::fs::write(&paths[1], "0 0\nzz\n").unwrap();
        let store = CurveStore::for_scene(&d.join("y.cfg"), Some(paths), tf(0.2));
        let e = store.load().unwrap_err();
        assert!(e.contains("YGreen.curve") && e.contains('2'), "{e}");
    }
}
