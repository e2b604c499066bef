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

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-dist-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn read_npy(path: &Path) -> Vec<f32> {
    tvr_testdata::kit::read_npy(path).2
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
        .env("LP_NUM_THREADS", "1")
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
    let psnr = if mse == 0.0 {
        f64::INFINITY
    } else {
        -10.0 * mse.log10()
    };
    (max, sum / a.len() as f64, psnr, at)
}

/// Every check for one scene: the one-rank frames, then each rank count
/// and compositor against them.
fn check_scene(name: &str, scene: &Path, view: &[&str], ranks: &[usize], compositors: &[&str]) {
    let flat: Vec<&str> = view
        .iter()
        .copied()
        .chain(["--ambient", "1", "--diffuse", "0"])
        .collect();
    let one = render(0, scene, view, &format!("{name}-1"));
    let one_flat = render(0, scene, &flat, &format!("{name}-1-flat"));
    assert!(
        one.chunks_exact(4).filter(|p| p[3] > 0.05).count() > 50,
        "{name}: nothing to compare"
    );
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
            let (max, mean, _, at) =
                compare(&one_flat, &render(n, scene, &a, &format!("{tag}-obj-flat")));
            eprintln!(
                "{tag} objdiv, no shadows: max {max:.2e} mean {mean:.2e} (max at pixel {at})"
            );
            assert!(
                max <= 1e-5,
                "{tag} objdiv without shadows: max {max:e} at pixel {at}"
            );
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
    let Some(cfg) = tvr_testdata::file("seed_format/nucleon/nucleon.cfg") else {
        return;
    };
    check_scene(
        "nucleon",
        &cfg,
        &["--azimuth", "30", "--elevation", "20"],
        &[1, 2, 3, 4],
        &["direct", "radixk", "reduce"],
    );
}

#[test]
fn seed_cthead_flipped_on_2_to_4_ranks() {
    let Some(cfg) = tvr_testdata::file("seed_format/cthead/cthead.cfg") else {
        return;
    };
    check_scene(
        "cthead",
        &cfg,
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
    let blobs: Vec<[f64; 4]> = (0..4)
        .map(|_| [rnd(), rnd(), rnd(), 0.15 + 0.2 * rnd()])
        .collect();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let u = [
                    (i as f64 + 0.5) / nx as f64,
                    (j as f64 + 0.5) / ny as f64,
                    (k as f64 + 0.5) / nz as f64,
                ];
                let mut d: f64 = 0.0;
                for b in &blobs {
                    let r = ((u[0] - b[0]).powi(2) + (u[1] - b[1]).powi(2) + (u[2] - b[2]).powi(2))
                        .sqrt();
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
        let pts: Vec<String> = xs
            .iter()
            .map(|x| format!("[{x:.4}, {:.4}]", max * r()))
            .collect();
        format!("[{}]", pts.join(", "))
    };
    let (r, g, b) = (
        curve(&mut rnd, 1.0),
        curve(&mut rnd, 1.0),
        curve(&mut rnd, 1.0),
    );
    let a = format!(
        "[[0.1, 0.0], [{:.3}, {:.3}], [1.0, 0.5]]",
        0.3 + 0.3 * rnd(),
        0.1 + 0.3 * rnd()
    );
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
        (
            11u64,
            vec![
                "--azimuth",
                "25",
                "--elevation",
                "15",
                "--light-camera",
                "-0.4,0.6,1",
            ],
        ),
        (
            23,
            vec![
                "--azimuth",
                "-35",
                "--elevation",
                "-20",
                "--light-world",
                "0.3,0.4,-1",
            ],
        ),
    ] {
        let scene = random_scene(seed);
        check_scene(
            &format!("random{seed}"),
            &scene,
            &view,
            &[1, 2, 3, 4],
            &["direct", "radixk", "reduce"],
        );
    }
}

fn mpirun(ranks: usize) -> Command {
    let mut c = Command::new("mpirun");
    c.args(["-np", &ranks.to_string(), "--oversubscribe"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .arg(tvr());
    c
}

/// Processes whose environment says they are MPI rank `rank` of a job
/// started by the mpirun with pid `parent`.
fn rank_pids(parent: u32, rank: usize) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        // Field 4 of stat is the parent pid (after the parenthesised name).
        let ppid = stat
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid != Some(parent) {
            continue;
        }
        let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        let want = format!("OMPI_COMM_WORLD_RANK={rank}");
        if env.split(|&b| b == 0).any(|v| v == want.as_bytes()) {
            out.push(pid);
        }
    }
    out
}

/// The GPU backend (lavapipe here) under mpirun: the same checks against
/// the one-rank GPU frame, on the random scene with the sharp plate on a
/// brick face, both eye orders.
#[test]
fn gpu_frames_on_2_to_4_ranks_equal_the_one_rank_gpu_frame() {
    if !tvr_testdata::kit::have_gpu(tvr()) {
        return;
    }
    for (seed, view) in [
        (11u64, ["--azimuth", "25", "--light-camera", "-0.4,0.6,1"]),
        (23, ["--azimuth", "-35", "--light-world", "0.3,0.4,-1"]),
    ] {
        let scene = random_scene(seed);
        let view: Vec<&str> = view.iter().copied().chain(["--backend", "gpu"]).collect();
        check_scene(
            &format!("gpu-random{seed}"),
            &scene,
            &view,
            &[2, 3, 4],
            &["direct"],
        );
    }
}

#[test]
fn a_killed_rank_ends_the_job_within_10_s_without_output() {
    let out = tmp("killed.png");
    let _ = std::fs::remove_file(&out);
    let mut child = mpirun(3)
        .args(["render", "synthetic:200x200x200", "-o"])
        .arg(&out)
        // A frame of a minute or more, whatever the renderer's speed.
        .args([
            "--slices",
            "20000",
            "--width",
            "1024",
            "--height",
            "1024",
            "--threads",
            "1",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until rank 1 runs, then let it work a moment.
    let t0 = std::time::Instant::now();
    let victim = loop {
        if let Some(&p) = rank_pids(child.id(), 1).first() {
            break p;
        }
        assert!(t0.elapsed().as_secs() < 20, "rank 1 never started");
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    std::thread::sleep(std::time::Duration::from_secs(2));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the frame ended before the kill"
    );
    let killed = std::time::Instant::now();
    Command::new("kill")
        .args(["-9", &victim.to_string()])
        .status()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            killed.elapsed().as_secs() < 15,
            "the job still runs 15 s after the kill"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let ended = killed.elapsed().as_secs_f64();
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    eprintln!(
        "job ended {ended:.2} s after the kill; mpirun said: {}",
        err.trim()
    );
    assert!(ended <= 10.0, "ended {ended:.1} s after the kill");
    assert!(!status.success());
    assert!(err.contains("rank 1"), "the message names the rank: {err}");
    assert!(!out.exists(), "no output after a failed frame");
}

#[test]
fn a_rank_with_a_short_brick_file_ends_the_job_naming_rank_and_file() {
    // A seed descriptor over two data files; the second, holding the upper
    // z half, is short.
    let dir = tmp("short-brick");
    std::fs::create_dir_all(&dir).unwrap();
    let (nx, ny, nz) = (8usize, 8usize, 16usize);
    let half = nx * ny * nz / 2;
    std::fs::write(dir.join("a.raw"), vec![100u8; half]).unwrap();
    std::fs::write(dir.join("b.raw"), vec![200u8; half - 10]).unwrap();
    std::fs::write(
        dir.join("v.volume"),
        format!("width={nx}\nheight={ny}\ndepth={nz}\nsizex=0.5\nsizey=0.5\nsizez=1\nvoxeltype=unsigned-char\na.raw\nb.raw\n"),
    )
    .unwrap();
    let out = dir.join("out.png");
    let t = std::time::Instant::now();
    let o = mpirun(2)
        .arg("render")
        .arg(dir.join("v.volume"))
        .arg("-o")
        .arg(&out)
        .args([
            "--decomposition",
            "objdiv",
            "--width",
            "32",
            "--height",
            "32",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    eprintln!("{:.2} s: {}", t.elapsed().as_secs_f64(), err.trim());
    assert!(!o.status.success());
    assert!(t.elapsed().as_secs() <= 10);
    // The reader checks the data files' total length, so either rank may
    // be first to report and end the job; its message names it.
    assert!(
        err.contains("tvr: rank 0 of 2: error:") || err.contains("tvr: rank 1 of 2: error:"),
        "names the rank: {err}"
    );
    assert!(
        err.contains("b.raw") || err.contains("v.volume"),
        "names the file: {err}"
    );
    assert!(!out.exists());
}

#[test]
fn objdiv_peak_memory_per_rank_falls_with_four_ranks() {
    let Some(cfg) = tvr_testdata::file("visible_human_female_ct_head/vhf.cfg") else {
        return;
    };
    let peak = |n: usize, scene: &std::path::Path| -> Vec<f64> {
        let o = mpirun(n)
            .arg("bench")
            .arg(scene)
            .args([
                "--frames",
                "1",
                "--json",
                "--decomposition",
                "objdiv",
                "--width",
                "64",
                "--height",
                "64",
                // The CPU renderer's memory: probing for a GPU would load
                // a Vulkan driver into every rank (lavapipe: about 50 MB).
                "--backend",
                "cpu",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8_lossy(&o.stdout);
        let key = "\"peak_memory_kib_per_rank\": [";
        let start = text.find(key).expect("peak memory in the JSON") + key.len();
        let list = &text[start..start + text[start..].find(']').unwrap()];
        list.split(',')
            .map(|v| v.trim().parse::<f64>().unwrap())
            .collect()
    };
    // A rank's own memory without the volume (the binary, MPI, the
    // buffers of a 64² frame): the same run on an 8³ volume. The volume's
    // part (held once since issue 25: about 170 MB of VHF in one rank) is
    // what must fall with the share.
    let base = peak(1, std::path::Path::new("synthetic:8x8x8"))[0];
    let one = peak(1, &cfg)[0];
    let four = peak(4, &cfg);
    let worst = four.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "VmHWM: 1 rank {one} KiB; 4 ranks {four:?} KiB; without the volume {base} KiB; ratio of the volume's parts {:.3}",
        (worst - base) / (one - base)
    );
    assert_eq!(four.len(), 4);
    assert!(
        one - base > 100_000.0,
        "one rank holds the Visible Human head: {one} KiB vs {base} KiB without it"
    );
    assert!(
        worst - base <= 0.4 * (one - base),
        "4-rank peak {worst} KiB vs 1-rank {one} KiB, {base} KiB without the volume"
    );
}
