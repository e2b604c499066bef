//! The GPU backend through the binary: the choice of backend (`gpu`
//! without an adapter is one error and no output; `auto` falls back to the
//! CPU and says so), and GPU frames of the seed's CT head and nucleon
//! configs against the CPU's within docs/design.md's bound (1e-3 max abs,
//! 1e-5 mean abs). The distributed GPU frames are in distributed.rs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tvr() -> &'static str {
    env!("CARGO_BIN_EXE_tvr")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-gpu-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(tvr());
    c.args(args).env("LP_NUM_THREADS", "2");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn read_npy(path: &Path) -> Vec<f32> {
    tvr_testdata::kit::read_npy(path).2
}

/// No Vulkan driver at all, as the loader sees it.
const NO_DRIVER: [(&str, &str); 2] = [
    ("VK_ICD_FILENAMES", "/nonexistent/icd.json"),
    ("VK_DRIVER_FILES", "/nonexistent/icd.json"),
];

#[test]
fn gpu_without_an_adapter_is_one_error_and_auto_falls_back_to_the_cpu() {
    let out = tmp("none.npy");
    let _ = std::fs::remove_file(&out);
    let o = out.to_str().unwrap();
    let args = [
        "render",
        "synthetic:24x20x16",
        "-o",
        o,
        "--width",
        "32",
        "--height",
        "24",
    ];
    let mut gpu = args.to_vec();
    gpu.extend(["--backend", "gpu"]);
    let r = run(&gpu, &NO_DRIVER);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("no GPU to render on") && err.contains("--backend cpu"),
        "{err}"
    );
    assert!(!out.exists(), "no output after the error");
    // auto: the CPU, with its line.
    let r = run(&args, &NO_DRIVER);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("tvr: backend cpu (auto: "), "{err}");
    assert!(read_npy(&out).chunks_exact(4).any(|p| p[3] > 0.05));
    // --gpu beyond the adapters names them.
    let mut bad = args.to_vec();
    bad.extend(["--backend", "gpu", "--gpu", "7"]);
    let r = run(&bad, &[]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_ne!(r.status.code(), Some(0), "{err}");
    assert!(err.contains("--gpu 7"), "{err}");
}

/// Whether the GPU backend runs here (else a skip line).
fn have_gpu() -> bool {
    tvr_testdata::kit::have_gpu(tvr())
}

#[test]
fn gpu_frames_of_the_seed_configs_equal_the_cpu_ones() {
    let Some(cfgs) = tvr_testdata::files(&[
        "seed_format/cthead/cthead.cfg",
        "seed_format/nucleon/nucleon.cfg",
    ]) else {
        return;
    };
    if !have_gpu() {
        return;
    }
    for (cfg, view) in cfgs.iter().zip([["--azimuth", "30"], ["--azimuth", "200"]]) {
        let name = cfg.file_stem().unwrap().to_string_lossy().to_string();
        let render = |backend: &str| {
            let out = tmp(&format!("{name}-{backend}.npy"));
            let o = out.to_str().unwrap().to_string();
            let mut a = vec![
                "render",
                cfg.to_str().unwrap(),
                "-o",
                &o,
                "--width",
                "160",
                "--height",
                "128",
            ];
            a.extend(view);
            a.extend(["--backend", backend]);
            let r = run(&a, &[]);
            assert!(
                r.status.success(),
                "{name} {backend}: {}",
                String::from_utf8_lossy(&r.stderr)
            );
            read_npy(&out)
        };
        let (g, c) = (render("gpu"), render("cpu"));
        let (mut max, mut sum) = (0.0f64, 0.0f64);
        for (a, b) in g.iter().zip(&c) {
            let d = (*a as f64 - *b as f64).abs();
            max = max.max(d);
            sum += d;
        }
        let mean = sum / c.len() as f64;
        eprintln!("{name}: GPU vs CPU max abs {max:.2e}, mean abs {mean:.2e}");
        assert!(
            c.chunks_exact(4).filter(|p| p[3] > 0.05).count() > 100,
            "{name}: nothing to compare"
        );
        assert!(
            max <= 1e-3 && mean <= 1e-5,
            "{name}: max {max:e} mean {mean:e}"
        );
    }
}

/// The device check's quick mode runs to the end here and prints its
/// table: the adapter line, the header and a row per case with a GPU/CPU
/// difference within the bound.
#[test]
fn the_gpu_check_script_runs_to_the_end_in_quick_mode() {
    if !have_gpu() {
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/gpu-check.sh");
    let o = Command::new("bash")
        .arg(&script)
        .args(["--quick", "--tvr", tvr()])
        .env("LP_NUM_THREADS", "2")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.lines().next().unwrap_or("").starts_with("adapter: "),
        "{out}"
    );
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("synthetic") || l.starts_with("CT head"))
        .collect();
    assert!(rows.len() >= 2, "{out}");
    for r in rows {
        let max_abs: f64 = r.split_whitespace().last().unwrap().parse().unwrap();
        assert!(max_abs <= 1e-3, "{r}");
    }
}
