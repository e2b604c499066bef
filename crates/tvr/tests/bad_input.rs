//! Bad input, end to end: the real `tvr` binary on broken configs, volumes,
//! curves and flags. docs/design.md's quality bar, checked for every case: a
//! non-zero exit (not a signal, no panic), exactly one error message on
//! stderr naming the offending file (and `:LINE:` for a line of a text
//! file; the flag, for a command-line error), a prompt finish (the child is
//! killed and the test fails after 20 s), and no output file or stray
//! temporary file left in the case's folder.
//!
//! Every case builds its input in a fresh folder under the system temp
//! folder: a scene laid out as the seed's nucleon
//! (`seed_format/nucleon`: the same config, descriptor and curve files,
//! line for line) over 41³ big-endian floats this test writes, and the
//! fuel the repository carries (`data/fuel`) for gzip streams; no data
//! folder is needed.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How long one run of `tvr` may take before the test kills it and fails.
const TIMEOUT: Duration = Duration::from_secs(20);

/// The gzip-compressed NIfTI file the repository carries.
fn fuel() -> PathBuf {
    tvr_testdata::carried("fuel/fuel.nii.gz")
}

/// 41³ voxels of a smooth blob, 0 ..= 249 (the range of the seed's
/// nucleon), x fastest.
fn blob_u8() -> Vec<u8> {
    let n = 41usize;
    let mut v = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let c = |i: usize| (i as f64 - 20.0) / 20.0;
                let r2 = c(i).powi(2) + 2.0 * c(j).powi(2) + 3.0 * c(k).powi(2);
                v.push((249.0 * (1.0 - r2).max(0.0)).round() as u8);
            }
        }
    }
    v
}

/// The seed nucleon's files, as text, with this test's voxels: the
/// descriptor's line 4 is `width=41`, line 14 `voxeltype=float-msb` and
/// line 17 names `nucleon.raw.0` (41³ big-endian floats, `value · 0.5 −
/// 20` of [`blob_u8`], as the seed's copy stores its voxels).
fn write_nucleon(dir: &Path) {
    let files: [(&str, &str); 6] = [
        (
            "nucleon.cfg",
            "nucleon.volume\nNucleonRed.curve\nNucleonGreen.curve\nNucleonBlue.curve\n\
             NucleonAlpha.curve\n128\n256\nnot flipped\nobjdiv\n",
        ),
        (
            "nucleon.volume",
            "# 41^3 as big-endian float (value*0.5-20), written by the test\n\n\
             # Resolution\nwidth=41\nheight=41\ndepth=41\n\n\
             # Physical size\nsizex=1\nsizey=1\nsizez=1\n\n\
             # Voxel type\nvoxeltype=float-msb\n\n\
             # Data files\nnucleon.raw.0\n",
        ),
        (
            "NucleonRed.curve",
            "# Red transfer curve: one control point \"density value\" per line\n0.0000 0.3000\n1.0000 1.0000\n",
        ),
        (
            "NucleonGreen.curve",
            "# Green transfer curve: one control point \"density value\" per line\n0.0000 0.6000\n1.0000 0.7000\n",
        ),
        (
            "NucleonBlue.curve",
            "# Blue transfer curve: one control point \"density value\" per line\n0.0000 1.0000\n1.0000 0.2000\n",
        ),
        (
            "NucleonAlpha.curve",
            "# Alpha transfer curve: one control point \"density value\" per line\n\
             0.0000 0.0000\n0.2000 0.0000\n0.6000 0.3000\n1.0000 0.8000\n",
        ),
    ];
    for (name, text) in files {
        write(&dir.join(name), text);
    }
    let floats: Vec<u8> = blob_u8()
        .into_iter()
        .flat_map(|u| (f32::from(u) * 0.5 - 20.0).to_be_bytes())
        .collect();
    write(&dir.join("nucleon.raw.0"), floats);
}

/// A fresh, empty folder for one case.
fn case_dir(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "tvr-bad-input-{}-{}-{name}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).unwrap();
    }
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A case folder holding the nucleon scene ([`write_nucleon`]); returns
/// the folder and its `nucleon.cfg` (which names the others relatively).
fn nucleon(name: &str) -> (PathBuf, PathBuf) {
    let dir = case_dir(name);
    write_nucleon(&dir);
    let cfg = dir.join("nucleon.cfg");
    (dir, cfg)
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) {
    std::fs::write(path, bytes).unwrap();
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    write(path, f(text));
}

/// Replaces line `n` (1-based) of a text file.
fn set_line(path: &Path, n: usize, line: &str) {
    edit(path, |t| {
        let mut lines: Vec<&str> = t.lines().collect();
        lines[n - 1] = line;
        lines.join("\n") + "\n"
    });
}

/// Every entry under `dir` (not following links), with its size.
fn listing(dir: &Path) -> BTreeMap<PathBuf, u64> {
    fn walk(dir: &Path, out: &mut BTreeMap<PathBuf, u64>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let m = std::fs::symlink_metadata(&p).unwrap();
            out.insert(p.clone(), if m.is_file() { m.len() } else { 0 });
            if m.is_dir() {
                walk(&p, out);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, &mut out);
    out
}

/// The outcome of one run.
struct Run {
    code: Option<i32>,
    signal: Option<i32>,
    stdout: String,
    stderr: String,
    what: String,
}

/// Runs `tvr args` in `cwd`, killing it (and failing) after [`TIMEOUT`].
fn tvr(cwd: &Path, args: &[OsString]) -> Run {
    let what = format!(
        "tvr {}",
        args.iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join(" ")
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_tvr"))
        .args(args)
        .current_dir(cwd)
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = r.read_to_end(&mut b);
            String::from_utf8_lossy(&b).into_owned()
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {TIMEOUT:?} (a hang); killed it");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    #[cfg(unix)]
    let signal = std::os::unix::process::ExitStatusExt::signal(&status);
    #[cfg(not(unix))]
    let signal = None;
    Run {
        code: status.code(),
        signal,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
        what,
    }
}

fn args<S: Into<OsString> + Clone>(a: &[S]) -> Vec<OsString> {
    a.iter().cloned().map(Into::into).collect()
}

/// Runs `tvr args` in `dir` and checks docs/design.md's bar for bad input: a
/// non-zero exit that is no crash, one error line on stderr holding every
/// string of `names`, nothing on stdout, and `dir` (which holds the input
/// and the `-o` target) exactly as it was before. Removes `dir` when all
/// holds.
fn fails(dir: &Path, a: &[OsString], names: &[String]) {
    let before = listing(dir);
    let r = tvr(dir, a);
    let w = &r.what;
    let log = format!("{w}\n--- stderr:\n{}--- stdout:\n{}", r.stderr, r.stdout);
    assert_eq!(r.signal, None, "killed by a signal: {log}");
    let code = r.code.unwrap_or_else(|| panic!("no exit code: {log}"));
    assert_ne!(code, 0, "bad input accepted: {log}");
    assert_ne!(code, 101, "exit code 101 is a Rust panic: {log}");
    for bad in ["panicked", "RUST_BACKTRACE", "stack backtrace"] {
        assert!(!r.stderr.contains(bad), "a panic: {log}");
    }
    let lines: Vec<&str> = r
        .stderr
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with("For more information"))
        .collect();
    assert_eq!(lines.len(), 1, "want exactly one error line: {log}");
    let line = lines[0];
    assert!(line.contains("error"), "not an error message: {log}");
    for n in names {
        assert!(
            line.contains(n.as_str()),
            "message does not name `{n}`: {log}"
        );
    }
    assert!(r.stdout.trim().is_empty(), "output on stdout: {log}");
    let after = listing(dir);
    assert_eq!(
        before, after,
        "the folder changed (an output or temporary file was left): {log}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// `tvr render SCENE -o DIR/out.png --width 32 --height 32 EXTRA…` must fail.
fn render_fails(dir: &Path, scene: &Path, extra: &[&str], names: &[String]) {
    let out = dir.join("out.png");
    let mut a = args(&["render"]);
    a.push(scene.into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    a.extend(args(&["--width", "32", "--height", "32"]));
    a.extend(args(extra));
    fails(dir, &a, names);
    assert!(!out.exists(), "{} was created", out.display());
}

/// The path as the message prints it.
fn p(path: &Path) -> String {
    path.display().to_string()
}

/// `PATH:LINE:`, as a message about one line prints it.
fn at(path: &Path, line: usize) -> String {
    format!("{}:{line}:", path.display())
}

// ---------------------------------------------------------------------------
// Positive controls: the same harness passes good input.

#[test]
fn control_valid_nucleon_renders() {
    let (dir, cfg) = nucleon("control");
    let out = dir.join("out.png");
    let mut before = listing(&dir);
    // Run from elsewhere: the config's paths are relative to the config.
    let mut a = args(&["render"]);
    a.push(cfg.into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    a.extend(args(&["--width", "32", "--height", "32"]));
    let r = tvr(&std::env::temp_dir(), &a);
    assert_eq!(r.code, Some(0), "{}\n{}", r.what, r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Exactly the PNG is new: no temporary file is left beside it.
    before.insert(out, png.len() as u64);
    assert_eq!(listing(&dir), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The scene the cases edit has the seed nucleon's files line for line
/// (but the descriptor's comment on line 1), so the line numbers the cases
/// expect are the seed's.
#[test]
fn control_the_written_nucleon_has_the_seed_files_lines() {
    let Some(seed) = tvr_testdata::file("seed_format/nucleon") else {
        return;
    };
    let (dir, _) = nucleon("seed-lines");
    let text =
        |p: PathBuf| std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    for name in [
        "nucleon.cfg",
        "NucleonRed.curve",
        "NucleonGreen.curve",
        "NucleonBlue.curve",
        "NucleonAlpha.curve",
    ] {
        assert_eq!(text(dir.join(name)), text(seed.join(name)), "{name}");
    }
    let (ours, theirs) = (
        text(dir.join("nucleon.volume")),
        text(seed.join("nucleon.volume")),
    );
    assert_eq!(
        ours.lines().skip(1).collect::<Vec<_>>(),
        theirs.lines().skip(1).collect::<Vec<_>>()
    );
    let len = |p: PathBuf| std::fs::metadata(p).unwrap().len();
    assert_eq!(
        len(dir.join("nucleon.raw.0")),
        len(seed.join("nucleon.raw.0"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn control_help_exits_zero() {
    let here = std::env::temp_dir();
    for a in [
        &["--help"][..],
        &["render", "--help"],
        &["info", "--help"],
        &["bench", "--help"],
        &["demo", "--help"],
    ] {
        let r = tvr(&here, &args(a));
        assert_eq!(r.code, Some(0), "{}: {}", r.what, r.stderr);
        assert!(r.stdout.contains("Usage"), "{}: {}", r.what, r.stdout);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
}

// ---------------------------------------------------------------------------
// The seed config's shape.

#[test]
fn config_with_8_lines() {
    let (dir, cfg) = nucleon("cfg8");
    edit(&cfg, |t| {
        t.lines().take(8).collect::<Vec<_>>().join("\n") + "\n"
    });
    render_fails(&dir, &cfg, &[], &[p(&cfg)]);
}

#[test]
fn config_with_10_lines() {
    let (dir, cfg) = nucleon("cfg10");
    edit(&cfg, |t| t + "objdiv\n");
    render_fails(&dir, &cfg, &[], &[p(&cfg)]);
}

#[test]
fn config_empty() {
    let (dir, cfg) = nucleon("cfg-empty");
    write(&cfg, "");
    render_fails(&dir, &cfg, &[], &[p(&cfg)]);
}

#[test]
fn config_binary() {
    let (dir, cfg) = nucleon("cfg-binary");
    // Deterministic "random" bytes with NULs among them.
    let mut x: u32 = 0x9e37_79b9;
    let bytes: Vec<u8> = (0..512)
        .map(|i| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            if i % 7 == 0 {
                0
            } else {
                (x >> 24) as u8
            }
        })
        .collect();
    write(&cfg, bytes);
    render_fails(&dir, &cfg, &[], &[p(&cfg)]);
}

// ---------------------------------------------------------------------------
// Missing, unreadable and misplaced files.

#[test]
fn missing_volume() {
    let (dir, cfg) = nucleon("missing-volume");
    set_line(&cfg, 1, "nothere.volume");
    render_fails(&dir, &cfg, &[], &[p(&dir.join("nothere.volume"))]);
}

#[test]
fn missing_curve() {
    let (dir, cfg) = nucleon("missing-curve");
    set_line(&cfg, 3, "NoGreen.curve");
    render_fails(&dir, &cfg, &[], &[p(&dir.join("NoGreen.curve"))]);
}

#[test]
fn missing_data_file() {
    let (dir, cfg) = nucleon("missing-data");
    let vol = dir.join("nucleon.volume");
    std::fs::remove_file(dir.join("nucleon.raw.0")).unwrap();
    // The descriptor's line 17 names the data file.
    render_fails(&dir, &cfg, &[], &[at(&vol, 17), "nucleon.raw.0".into()]);
}

#[cfg(unix)]
#[test]
fn unreadable_file_proc_self_mem() {
    // Reading /proc/self/mem at offset 0 fails with EIO, even for root.
    let (dir, cfg) = nucleon("unreadable-mem");
    let x = dir.join("x.nrrd");
    std::os::unix::fs::symlink("/proc/self/mem", &x).unwrap();
    set_line(&cfg, 1, "x.nrrd");
    let before = listing(&dir);
    // As the scene itself, …
    let out = dir.join("out.png");
    let mut a = args(&["render"]);
    a.push(x.clone().into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    let r = tvr(&dir, &a);
    assert!(r.code.is_some_and(|c| c != 0 && c != 101), "{}", r.stderr);
    assert!(r.stderr.contains(&p(&x)), "{}", r.stderr);
    assert_eq!(listing(&dir), before, "{}", r.stderr);
    // … with `info`, …
    let mut a = args(&["info"]);
    a.push(x.clone().into());
    let r = tvr(&dir, &a);
    assert!(r.code.is_some_and(|c| c != 0 && c != 101), "{}", r.stderr);
    assert!(r.stderr.contains(&p(&x)), "{}", r.stderr);
    // … and named by the config (full checks).
    render_fails(&dir, &cfg, &[], &[p(&x)]);
}

#[cfg(unix)]
#[test]
fn unreadable_file_mode_000() {
    use std::os::unix::fs::PermissionsExt;
    let (dir, cfg) = nucleon("unreadable-000");
    let curve = dir.join("NucleonBlue.curve");
    std::fs::set_permissions(&curve, std::fs::Permissions::from_mode(0o000)).unwrap();
    if std::fs::read(&curve).is_ok() {
        // Root reads it anyway; the /proc/self/mem case covers root.
        eprintln!("running as root: mode 000 does not stop reads; skipped");
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    render_fails(&dir, &cfg, &[], &[p(&curve)]);
}

#[test]
fn volume_path_is_a_directory() {
    let (dir, cfg) = nucleon("volume-dir");
    let vol = dir.join("vol.volume");
    std::fs::create_dir(&vol).unwrap();
    set_line(&cfg, 1, "vol.volume");
    render_fails(&dir, &cfg, &[], &[p(&vol)]);
    // The same folder as the scene itself, and given to `info`.
    let (dir, _) = nucleon("volume-dir-direct");
    let vol = dir.join("vol.nrrd");
    std::fs::create_dir(&vol).unwrap();
    render_fails(&dir, &vol, &[], &[p(&vol)]);
    let dir = case_dir("info-dir");
    let vol = dir.join("vol.nrrd");
    std::fs::create_dir(&vol).unwrap();
    let mut a = args(&["info"]);
    a.push(vol.clone().into());
    fails(&dir, &a, &[p(&vol)]);
}

#[test]
fn scene_path_is_a_directory() {
    let (dir, _) = nucleon("scene-dir");
    let scene = dir.join("scene");
    std::fs::create_dir(&scene).unwrap();
    render_fails(&dir, &scene, &[], &[p(&scene)]);
    let (dir, _) = nucleon("scene-dir-toml");
    let scene = dir.join("scene.toml");
    std::fs::create_dir(&scene).unwrap();
    render_fails(&dir, &scene, &[], &[p(&scene)]);
}

#[test]
fn output_is_a_directory() {
    let (dir, cfg) = nucleon("output-dir");
    let out = dir.join("picture.png");
    std::fs::create_dir(&out).unwrap();
    let mut a = args(&["render"]);
    a.push(cfg.into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    a.extend(args(&["--width", "32", "--height", "32"]));
    fails(&dir, &a, &[p(&out)]);
}

// ---------------------------------------------------------------------------
// The volume descriptor.

#[test]
fn descriptor_unknown_voxel_type() {
    let (dir, cfg) = nucleon("voxeltype");
    let vol = dir.join("nucleon.volume");
    edit(&vol, |t| {
        t.replace("voxeltype=float-msb", "voxeltype=float-lsb")
    });
    render_fails(&dir, &cfg, &[], &[at(&vol, 14)]);
}

#[test]
fn descriptor_width_not_a_number() {
    let (dir, cfg) = nucleon("width-abc");
    let vol = dir.join("nucleon.volume");
    edit(&vol, |t| t.replace("width=41", "width=abc"));
    render_fails(&dir, &cfg, &[], &[at(&vol, 4)]);
}

#[test]
fn descriptor_without_depth() {
    let (dir, cfg) = nucleon("no-depth");
    let vol = dir.join("nucleon.volume");
    edit(&vol, |t| t.replace("depth=41\n", ""));
    render_fails(&dir, &cfg, &[], &[p(&vol), "depth".into()]);
}

#[test]
fn data_shorter_than_dims() {
    let (dir, cfg) = nucleon("short-data");
    let raw = dir.join("nucleon.raw.0");
    let bytes = std::fs::read(&raw).unwrap();
    write(&raw, &bytes[..bytes.len() / 2]);
    render_fails(&dir, &cfg, &[], &[p(&raw)]);
}

#[test]
fn data_shorter_than_dims_nrrd() {
    let dir = case_dir("short-nrrd");
    let nrrd = dir.join("nucleon.nrrd");
    let raw = dir.join("nucleon.raw");
    // The header of the data folder's `nucleon/nucleon.nrrd`.
    write(
        &nrrd,
        "NRRD0001\ncontent: nucleon\ndimension: 3\ntype: uchar\nsizes: 41 41 41\n\
         spacings: 1 1 1\ndatafile: ./nucleon.raw\nencoding: raw\n",
    );
    let bytes = blob_u8();
    write(&raw, &bytes[..bytes.len() - 1000]);
    // The header says `datafile: ./nucleon.raw`; the message may keep the `./`.
    render_fails(&dir, &nrrd, &[], &[p(&dir), "nucleon.raw: ".into()]);
}

#[test]
fn dims_too_large_to_allocate() {
    let (dir, cfg) = nucleon("huge-dims");
    let vol = dir.join("nucleon.volume");
    edit(&vol, |t| {
        t.replace("width=41", "width=100000000")
            .replace("height=41", "height=100000000")
            .replace("depth=41", "depth=100000000")
    });
    render_fails(&dir, &cfg, &[], &[p(&vol)]);
    let (dir, cfg) = nucleon("huge-width");
    let vol = dir.join("nucleon.volume");
    edit(&vol, |t| t.replace("width=41", "width=100000000"));
    render_fails(&dir, &cfg, &[], &[p(&vol)]);
}

// ---------------------------------------------------------------------------
// Curve files.

#[test]
fn curve_not_a_number() {
    let (dir, cfg) = nucleon("curve-nan");
    let c = dir.join("NucleonAlpha.curve");
    write(&c, "# alpha\n0.0 0.0\n0.5 abc\n1.0 0.8\n");
    render_fails(&dir, &cfg, &[], &[at(&c, 3)]);
}

#[test]
fn curve_x_not_increasing() {
    let (dir, cfg) = nucleon("curve-order");
    let c = dir.join("NucleonRed.curve");
    write(&c, "# red\n0.0 0.3\n0.6 0.5\n0.4 0.7\n1.0 1.0\n");
    render_fails(&dir, &cfg, &[], &[at(&c, 4)]);
}

#[test]
fn curve_empty() {
    let (dir, cfg) = nucleon("curve-empty");
    let c = dir.join("NucleonGreen.curve");
    write(&c, "# green: only comments\n\n# nothing else\n");
    render_fails(&dir, &cfg, &[], &[p(&c)]);
}

// ---------------------------------------------------------------------------
// Slice count and shadow-map resolution, in the config and as flags.

#[test]
fn config_slices_zero() {
    let (dir, cfg) = nucleon("cfg-slices-0");
    set_line(&cfg, 6, "0");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 6)]);
}

#[test]
fn config_slices_not_a_number() {
    let (dir, cfg) = nucleon("cfg-slices-abc");
    set_line(&cfg, 6, "many");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 6)]);
}

#[test]
fn config_shadow_res_zero() {
    let (dir, cfg) = nucleon("cfg-shadow-0");
    set_line(&cfg, 7, "0");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 7)]);
}

#[test]
fn config_shadow_res_not_a_number() {
    let (dir, cfg) = nucleon("cfg-shadow-abc");
    set_line(&cfg, 7, "256x256");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 7)]);
}

#[test]
fn flag_slices_zero() {
    let (dir, cfg) = nucleon("flag-slices-0");
    render_fails(&dir, &cfg, &["--slices", "0"], &["--slices".into()]);
}

#[test]
fn flag_slices_not_a_number() {
    let (dir, cfg) = nucleon("flag-slices-abc");
    render_fails(&dir, &cfg, &["--slices", "abc"], &["--slices".into()]);
}

#[test]
fn flag_shadow_res_zero() {
    let (dir, cfg) = nucleon("flag-shadow-0");
    render_fails(&dir, &cfg, &["--shadow-res", "0"], &["--shadow-res".into()]);
}

#[test]
fn flag_shadow_res_not_a_number() {
    let (dir, cfg) = nucleon("flag-shadow-abc");
    render_fails(
        &dir,
        &cfg,
        &["--shadow-res", "abc"],
        &["--shadow-res".into()],
    );
}

// ---------------------------------------------------------------------------
// The config's words.

#[test]
fn config_unknown_flipped_word() {
    let (dir, cfg) = nucleon("cfg-flipped");
    set_line(&cfg, 8, "upside down");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 8)]);
}

#[test]
fn config_unknown_decomposition() {
    let (dir, cfg) = nucleon("cfg-decomp");
    set_line(&cfg, 9, "slabdiv");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 9)]);
}

#[test]
fn flag_unknown_decomposition() {
    let (dir, cfg) = nucleon("flag-decomp");
    render_fails(
        &dir,
        &cfg,
        &["--decomposition", "foo"],
        &["--decomposition".into()],
    );
}

// ---------------------------------------------------------------------------
// Truncated gzip streams.

/// The first half of `src`'s bytes.
fn half(src: &Path) -> Vec<u8> {
    let b = std::fs::read(src).unwrap();
    b[..b.len() / 2].to_vec()
}

#[test]
fn gzip_truncated_nifti() {
    let dir = case_dir("gz-nifti");
    let nii = dir.join("fuel.nii.gz");
    write(&nii, half(&fuel()));
    render_fails(&dir, &nii, &[], &[p(&nii)]);
    // Also as the config's volume.
    let (dir, cfg) = nucleon("gz-nifti-cfg");
    let nii = dir.join("fuel.nii.gz");
    write(&nii, half(&fuel()));
    set_line(&cfg, 1, "fuel.nii.gz");
    render_fails(&dir, &cfg, &[], &[p(&nii)]);
    // And to `info`.
    let dir = case_dir("gz-nifti-info");
    let nii = dir.join("fuel.nii.gz");
    write(&nii, half(&fuel()));
    let mut a = args(&["info"]);
    a.push(nii.clone().into());
    fails(&dir, &a, &[p(&nii)]);
}

#[test]
fn gzip_truncated_nrrd_attached() {
    // A gzip-encoded NRRD whose stream (half of a real gzip member) ends early.
    let dir = case_dir("gz-nrrd");
    let nrrd = dir.join("fuel.nrrd");
    let mut bytes =
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 64 33 32\nencoding: gzip\n\n".to_vec();
    bytes.extend(half(&fuel()));
    write(&nrrd, bytes);
    render_fails(&dir, &nrrd, &[], &[p(&nrrd)]);
}

#[test]
fn gzip_truncated_nhdr_detached() {
    // The fuel's gzip stream as a detached header's data file: whole, its
    // voxels follow the 352-byte NIfTI header inside the stream; half of
    // it ends early.
    let dir = case_dir("gz-nhdr");
    let nhdr = dir.join("fuel.nhdr");
    let gz = dir.join("fuel_64x33x32_uint8.raw.gz");
    let header = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 64 33 32\nencoding: gzip\n\
                  byte skip: 352\ndata file: fuel_64x33x32_uint8.raw.gz\n";
    write(&nhdr, header);
    write(&gz, half(&fuel()));
    render_fails(&dir, &nhdr, &[], &[p(&gz)]);
    // The control: the whole stream renders.
    let dir = case_dir("gz-nhdr-whole");
    let nhdr = dir.join("fuel.nhdr");
    write(&nhdr, header);
    std::fs::copy(fuel(), dir.join("fuel_64x33x32_uint8.raw.gz")).unwrap();
    let mut a = args(&["render"]);
    a.push(nhdr.into());
    a.extend(args(&["-o"]));
    a.push(dir.join("out.png").into());
    a.extend(args(&["--width", "32", "--height", "32"]));
    let r = tvr(&dir, &a);
    assert_eq!(r.code, Some(0), "{}\n{}", r.what, r.stderr);
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------
// Commands and flags.

#[test]
fn info_missing_file() {
    let dir = case_dir("info-missing");
    let vol = dir.join("nothere.nrrd");
    let mut a = args(&["info"]);
    a.push(vol.clone().into());
    fails(&dir, &a, &[p(&vol)]);
}

#[test]
fn output_unsupported_extension() {
    let (dir, cfg) = nucleon("out-jpg");
    let out = dir.join("out.jpg");
    let mut a = args(&["render"]);
    a.push(cfg.into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    a.extend(args(&["--width", "32", "--height", "32"]));
    fails(&dir, &a, &[p(&out)]);
}

#[test]
fn fov_too_wide() {
    let (dir, cfg) = nucleon("fov");
    render_fails(&dir, &cfg, &["--fov", "120"], &["--fov".into()]);
}

#[test]
fn light_camera_zero() {
    let (dir, cfg) = nucleon("light-zero");
    render_fails(
        &dir,
        &cfg,
        &["--light-camera", "0,0,0"],
        &["--light-camera".into()],
    );
}

#[test]
fn bench_on_bad_input() {
    // `bench` writes nothing, but the same bar holds for its errors.
    let (dir, cfg) = nucleon("bench-slices");
    set_line(&cfg, 6, "0");
    let mut a = args(&["bench"]);
    a.push(cfg.clone().into());
    a.extend(args(&["--frames", "1", "--width", "32", "--height", "32"]));
    fails(&dir, &a, &[at(&cfg, 6)]);
    let (dir, cfg) = nucleon("bench-missing");
    set_line(&cfg, 1, "nothere.volume");
    let mut a = args(&["bench"]);
    a.push(cfg.clone().into());
    a.extend(args(&["--frames", "1", "--width", "32", "--height", "32"]));
    fails(&dir, &a, &[p(&dir.join("nothere.volume"))]);
}

// ---------------------------------------------------------------------------
// Bounded resources and hostile files: each case aborted, hung or ran for
// minutes before the bounds (the harness kills a run after TIMEOUT).

#[test]
fn image_side_over_the_bound_is_refused_before_any_allocation() {
    let (dir, cfg) = nucleon("huge-image");
    let out = dir.join("out.png");
    let mut a = args(&["render"]);
    a.push(cfg.into());
    a.extend(args(&["-o"]));
    a.push(out.into());
    a.extend(args(&["--width", "100000", "--height", "100000"]));
    fails(&dir, &a, &["--width 100000".into(), "16384".into()]);
}

#[test]
fn slice_count_over_the_bound_is_refused_on_the_flag_and_the_config_line() {
    let (dir, cfg) = nucleon("huge-slices-flag");
    render_fails(
        &dir,
        &cfg,
        &["--slices", "10000000"],
        &["--slices 10000000".into(), "65536".into()],
    );
    let (dir, cfg) = nucleon("huge-slices-line");
    set_line(&cfg, 6, "10000000");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 6), "65536".into()]);
    let (dir, cfg) = nucleon("huge-shadow-line");
    set_line(&cfg, 7, "100000");
    render_fails(&dir, &cfg, &[], &[at(&cfg, 7), "8192".into()]);
}

#[test]
fn toml_values_out_of_bounds_name_the_file_key_and_line() {
    for (name, body, key, line) in [
        (
            "toml-width",
            "[camera]\nwidth = 100000\n",
            "width 100000",
            3,
        ),
        ("toml-inf", "[light]\nambient = inf\n", "ambient inf", 3),
        (
            "toml-slices",
            "[render]\nslices = 10000000\n",
            "slices 10000000",
            3,
        ),
    ] {
        let (dir, _) = nucleon(name);
        let scene = dir.join("scene.toml");
        write(&scene, format!("volume = \"nucleon.volume\"\n{body}"));
        render_fails(&dir, &scene, &[], &[at(&scene, line), key.into()]);
    }
}

/// A FIFO as the scene, as the config's volume and as a curve: refused at
/// once (opening one blocks until a writer comes).
#[test]
fn fifos_are_refused_without_hanging() {
    let mkfifo = |p: &Path| {
        let st = Command::new("mkfifo").arg(p).status().unwrap();
        assert!(st.success());
    };
    let dir = case_dir("fifo-scene");
    let f = dir.join("scene.cfg");
    mkfifo(&f);
    render_fails(&dir, &f, &[], &[p(&f), "not a regular file".into()]);
    let (dir, cfg) = nucleon("fifo-volume");
    let f = dir.join("pipe.nrrd");
    mkfifo(&f);
    set_line(&cfg, 1, "pipe.nrrd");
    render_fails(&dir, &cfg, &[], &[p(&f), "not a regular file".into()]);
    let (dir, cfg) = nucleon("fifo-curve");
    let f = dir.join("NucleonRed.curve");
    std::fs::remove_file(&f).unwrap();
    mkfifo(&f);
    render_fails(&dir, &cfg, &[], &[p(&f), "not a regular file".into()]);
    let (dir, cfg) = nucleon("dev-zero-curve");
    set_line(&cfg, 2, "/dev/zero");
    render_fails(
        &dir,
        &cfg,
        &[],
        &["/dev/zero".into(), "not a regular file".into()],
    );
}

/// A text file far larger than any of ours is refused before it is read,
/// and no message echoes more than a few hundred characters of a line.
#[test]
fn huge_text_files_are_refused_and_long_lines_are_not_echoed_whole() {
    let dir = case_dir("huge-config");
    let cfg = dir.join("big.cfg");
    write(&cfg, vec![b'a'; 3 << 20]);
    render_fails(&dir, &cfg, &[], &[p(&cfg), "at most 1048576 bytes".into()]);
    let (dir, cfg) = nucleon("long-line");
    let curve = dir.join("NucleonRed.curve");
    write(&curve, format!("0 0\n{} 1\n", "x".repeat(200_000)));
    let before = listing(&dir);
    let mut a = args(&["render"]);
    a.push(cfg.clone().into());
    a.extend(args(&["-o"]));
    a.push(dir.join("out.png").into());
    let r = tvr(&dir, &a);
    assert_ne!(r.code, Some(0));
    assert!(r.stderr.len() < 1000, "{} bytes on stderr", r.stderr.len());
    assert_eq!(listing(&dir), before);
}

/// A UTF-8 byte-order mark before the first line is not part of the
/// volume's path.
#[test]
fn a_config_with_a_byte_order_mark_renders() {
    let (dir, cfg) = nucleon("bom");
    edit(&cfg, |t| format!("\u{feff}{t}"));
    let out = dir.join("out.png");
    let mut a = args(&["render"]);
    a.push(cfg.into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    a.extend(args(&["--width", "16", "--height", "16"]));
    let r = tvr(&dir, &a);
    assert_eq!(r.code, Some(0), "{}\n{}", r.what, r.stderr);
    assert!(out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Thousands of threads are capped at a few a core, with a warning (2000
/// took 60 s for a 0.1 s frame).
#[test]
fn threads_far_over_the_cores_are_capped_with_a_warning() {
    let (dir, cfg) = nucleon("threads");
    let out = dir.join("out.png");
    let mut a = args(&["render"]);
    a.push(cfg.into());
    a.extend(args(&["-o"]));
    a.push(out.clone().into());
    a.extend(args(&[
        "--width",
        "32",
        "--height",
        "32",
        "--threads",
        "2000",
        "--backend",
        "cpu",
    ]));
    let t = Instant::now();
    let r = tvr(&dir, &a);
    assert_eq!(r.code, Some(0), "{}\n{}", r.what, r.stderr);
    assert!(r.stderr.contains("warning: --threads 2000"), "{}", r.stderr);
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An output folder nothing can be written into fails before the frame is
/// rendered (it used to fail only after), here a slow one.
#[test]
fn an_unwritable_output_folder_fails_before_rendering() {
    let dir = case_dir("unwritable-out");
    let mut a = args(&["render", "synthetic:64x64x64", "-o", "/proc/tvr-out.png"]);
    a.extend(args(&[
        "--slices", "3000", "--width", "512", "--height", "512",
    ]));
    let t = Instant::now();
    fails(
        &dir,
        &a,
        &["/proc/tvr-out.png".into(), "cannot write".into()],
    );
    assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
}
