//! Distributed frames under the real OpenMPI (`mpirun --oversubscribe`):
//! for 1–4 ranks and every compositor, `halfvecdiv` equals the one-rank
//! frame within 1e-5, `objdiv` does too without shadows and stays ≥ 45 dB
//! PSNR from it with shadows; on real data and on random scenes with the
//! light on both sides of the view and a sharp feature on a brick face.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tvr() -> &'static str {
    env!("CARGO_BIN_EXE_tvr")
}

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(rel)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-dist-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn read_npy(path: &Path) -> Vec<f32> {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    b[10 + hl..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Renders with `ranks` MPI ranks (0: no mpirun at all) to a `.npy`.
fn render(ranks: usize, scene: &Path, args: &[&str], tag: &str) -> Vec<f32> {
    let out = tmp(&format!("{tag}.npy"));
    let _ = std::fs::remove_file(&out);
    let mut cmd = if ranks == 0 {
        Command::new(tvr())
    } else {
        let mut c = Command::new("mpirun");
        c.args(["-np", &ranks.to_string(), "--oversubscribe"])
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
            .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
            .arg(tvr());
        c
    };
    let st = cmd
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(&out)
        .args(["--width", "48", "--height", "40", "--threads", "1"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{tag}: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    read_npy(&out)
}

/// (max abs difference, mean abs difference, PSNR in dB, pixel of the max).
fn compare(a: &[f32], b: &[f32]) -> (f64, f64, f64, usize) {
    assert_eq!(a.len(), b.len());
    let (mut max, mut sum, mut sq, mut at) = (0.0f64, 0.0, 0.0, 0);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let d = (*x as f64 - *y as f64).abs();
        if d > max {
            max = d;
            at = i / 4;
        }
        sum += d;
        sq += d * d;
    }
    let mse = sq / a.len() as f64;
    let psnr = if mse == 0.0 { f64::INFINITY } else { -10.0 * mse.log10() };
    (max, sum / a.len() as f64, psnr, at)
}

/// Every check for one scene: the one-rank frames, then each rank count
/// and compositor against them.
fn check_scene(name: &str, scene: &Path, view: &[&str], ranks: &[usize], compositors: &[&str]) {
    let flat: Vec<&str> = view.iter().copied().chain(["--ambient", "1", "--diffuse", "0"]).collect();
    let one = render(0, scene, view, &format!("{name}-1"));
    let one_flat = render(0, scene, &flat, &format!("{name}-1-flat"));
    assert!(one.chunks_exact(4).filter(|p| p[3] > 0.05).count() > 50, "{name}: nothing to compare");
    for &n in ranks {
        for &c in compositors {
            let tag = format!("{name}-{n}-{c}");
            let args = |d: &str, base: &[&str]| -> Vec<String> {
                base.iter()
                    .map(|s| s.to_string())
                    .chain(["--decomposition", d, "--compositor", c].map(String::from))
                    .collect()
            };
            let a = args("halfvecdiv", view);
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            let (max, mean, _, at) = compare(&one, &render(n, scene, &a, &format!("{tag}-half")));
            eprintln!("{tag} halfvecdiv: max {max:.2e} mean {mean:.2e} (max at pixel {at})");
            assert!(max <= 1e-5, "{tag} halfvecdiv: max {max:e} at pixel {at}");
            let a = args("objdiv", &flat);
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            let (max, mean, _, at) = compare(&one_flat, &render(n, scene, &a, &format!("{tag}-obj-flat")));
            eprintln!("{tag} objdiv, no shadows: max {max:.2e} mean {mean:.2e} (max at pixel {at})");
            assert!(max <= 1e-5, "{tag} objdiv without shadows: max {max:e} at pixel {at}");
            let a = args("objdiv", view);
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            let (max, mean, psnr, at) = compare(&one, &render(n, scene, &a, &format!("{tag}-obj")));
            eprintln!(
                "{tag} objdiv with shadows: max {max:.2e} mean {mean:.2e} PSNR {psnr:.1} dB (max at pixel {at})"
            );
            assert!(psnr >= 45.0, "{tag} objdiv with shadows: PSNR {psnr:.1} dB");
        }
    }
}

#[test]
fn seed_nucleon_on_1_to_4_ranks_with_every_compositor() {
    // Big-endian floats: the normalisation range is all-reduced over bricks.
    check_scene(
        "nucleon",
        &data("seed_format/nucleon/nucleon.cfg"),
        &["--azimuth", "30", "--elevation", "20"],
        &[1, 2, 3, 4],
        &["direct", "radixk", "reduce"],
    );
}

#[test]
fn seed_cthead_flipped_on_2_to_4_ranks() {
    check_scene(
        "cthead",
        &data("seed_format/cthead/cthead.cfg"),
        &["--azimuth", "200", "--elevation", "-60", "--slices", "120"],
        &[2, 3, 4],
        &["direct", "radixk"],
    );
}

/// A deterministic random volume with a sharp dense plate lying exactly on
/// the first brick cut along x (for 2 and 4 ranks) and random blobs, in
/// the Open SciVis raw naming, with a TOML scene of random curves.
fn random_scene(seed: u64) -> PathBuf {
    let mut s = seed;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let (nx, ny, nz) = (20usize, 14usize, 12usize);
    let mut v = vec![0u8; nx * ny * nz];
    let blobs: Vec<[f64; 4]> = (0..4).map(|_| [rnd(), rnd(), rnd(), 0.15 + 0.2 * rnd()]).collect();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let u = [(i as f64 + 0.5) / nx as f64, (j as f64 + 0.5) / ny as f64, (k as f64 + 0.5) / nz as f64];
                let mut d: f64 = 0.0;
                for b in &blobs {
                    let r = ((u[0] - b[0]).powi(2) + (u[1] - b[1]).powi(2) + (u[2] - b[2]).powi(2)).sqrt();
                    d = d.max(1.0 - r / b[3]);
                }
                // The plate: voxel columns 9 and 10 straddle the cut at 10.
                if (i == 9 || i == 10) && j > 2 && j < 11 {
                    d = 1.0;
                }
                v[i + nx * (j + ny * k)] = (255.0 * d.clamp(0.0, 1.0)).round() as u8;
            }
        }
    }
    let raw = tmp(&format!("rnd{seed}_{nx}x{ny}x{nz}_uint8.raw"));
    std::fs::write(&raw, &v).unwrap();
    let curve = |r: &mut dyn FnMut() -> f64, max: f64| {
        let mut xs: Vec<f64> = (0..3).map(|_| r()).collect();
        xs.sort_by(f64::total_cmp);
        let pts: Vec<String> = xs.iter().map(|x| format!("[{x:.4}, {:.4}]", max * r())).collect();
        format!("[{}]", pts.join(", "))
    };
    let (r, g, b) = (curve(&mut rnd, 1.0), curve(&mut rnd, 1.0), curve(&mut rnd, 1.0));
    let a = format!("[[0.1, 0.0], [{:.3}, {:.3}], [1.0, 0.5]]", 0.3 + 0.3 * rnd(), 0.1 + 0.3 * rnd());
    let toml = format!(
        "volume = \"{}\"\n[transfer]\nred = {r}\ngreen = {g}\nblue = {b}\nalpha = {a}\n[render]\nslices = 70\nshadow_res = 40\n",
        raw.file_name().unwrap().to_string_lossy()
    );
    let scene = tmp(&format!("rnd{seed}.toml"));
    std::fs::write(&scene, toml).unwrap();
    scene
}

#[test]
fn random_scenes_with_the_light_on_both_sides() {
    // In front: the light beside the eye (front to back); behind: a world
    // light opposite the eye (back to front).
    for (seed, view) in [
        (11u64, vec!["--azimuth", "25", "--elevation", "15", "--light-camera", "-0.4,0.6,1"]),
        (23, vec!["--azimuth", "-35", "--elevation", "-20", "--light-world", "0.3,0.4,-1"]),
    ] {
        let scene = random_scene(seed);
        check_scene(&format!("random{seed}"), &scene, &view, &[2, 3, 4], &["direct"]);
    }
}
