//! `--voxel-layout` and TOML `voxel_layout` through the real binary: the
//! voxels in rows render the same bits as in bricks (8- and 16-bit data),
//! rows hold fewer bytes (the peak `tvr bench` reports), and a bad value is
//! one clear error naming the flag or the file and line.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tvr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tvr"))
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-memory-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 16-bit raw volume (dims in the name) of a smooth blob with a ripple.
fn raw16(dir: &Path) -> PathBuf {
    let (nx, ny, nz) = (40usize, 36usize, 30usize);
    let mut bytes = Vec::with_capacity(2 * nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let u = |n: usize, i: usize| (i as f64 + 0.5) / n as f64 - 0.5;
                let r2 = u(nx, i).powi(2) + u(ny, j).powi(2) + u(nz, k).powi(2);
                let v =
                    3000.0 * (1.0 - 3.0 * r2).max(0.0) + 200.0 * ((i + 2 * j + 3 * k) % 7) as f64;
                bytes.extend((v as u16).to_le_bytes());
            }
        }
    }
    let p = dir.join(format!("blob_{nx}x{ny}x{nz}_uint16.raw"));
    std::fs::write(&p, bytes).unwrap();
    p
}

/// `tvr render scene -o out.npy` with `more` flags, its bytes.
fn render(scene: &str, out: &Path, more: &[&str]) -> Vec<u8> {
    let o = tvr()
        .args(["render", scene, "-o"])
        .arg(out)
        .args(["--width", "48", "--height", "40", "--backend", "cpu"])
        .args(more)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out).unwrap()
}

#[test]
fn rows_render_the_same_bits_as_bricks() {
    let d = dir();
    let raw = raw16(&d);
    for scene in ["synthetic:44x40x36".to_string(), raw.display().to_string()] {
        let out = d.join("frame.npy");
        let default = render(&scene, &out, &[]);
        let bricks = render(&scene, &out, &["--voxel-layout", "bricks"]);
        let rows = render(&scene, &out, &["--voxel-layout", "rows"]);
        assert!(default.len() > 48 * 40 * 16, "{scene}: a whole frame");
        assert!(
            bricks == default,
            "{scene}: auto keeps small volumes in bricks"
        );
        assert!(rows == bricks, "{scene}: rows and bricks differ");
        // Something was drawn (a blank frame would match trivially).
        assert!(
            default[128..].iter().any(|&b| b != 0),
            "{scene}: an empty frame"
        );
    }
}

/// The peak of `tvr bench --frames 1` on a 256³ 8-bit volume: rows hold
/// 1 byte a voxel, bricks 1.42, so rows' peak is lower by about 7 MB.
#[test]
fn rows_hold_fewer_bytes() {
    let peak = |layout: &str| -> f64 {
        let o = tvr()
            .args(["bench", "synthetic:256x256x256", "--frames", "1", "--json"])
            .args(["--width", "64", "--height", "64", "--slices", "64"])
            .args(["--backend", "cpu", "--voxel-layout", layout])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        j["peak_memory_kib_per_rank"][0].as_f64().unwrap()
    };
    let (bricks, rows) = (peak("bricks"), peak("rows"));
    let saved = (bricks - rows) * 1024.0;
    let voxels = 256.0f64.powi(3);
    eprintln!(
        "peak: bricks {bricks} KiB, rows {rows} KiB; saved {:.3} bytes a voxel",
        saved / voxels
    );
    assert!(
        saved > 0.3 * voxels,
        "rows save {saved} bytes of a {voxels}-voxel volume"
    );
}

#[test]
fn a_bad_layout_is_one_clear_error() {
    let d = dir();
    let o = tvr()
        .args(["render", "synthetic:8x8x8", "-o"])
        .arg(d.join("never.png"))
        .args(["--voxel-layout", "tiles"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("--voxel-layout") && err.contains("`auto`, `bricks` or `rows`"),
        "{err}"
    );
    assert!(!d.join("never.png").exists());

    let raw = raw16(&d);
    let scene = d.join("scene.toml");
    let toml = |layout: &str| {
        format!(
            "volume = \"{}\"\n\n[render]\nslices = 20\nvoxel_layout = \"{layout}\"\n",
            raw.file_name().unwrap().to_string_lossy()
        )
    };
    std::fs::write(&scene, toml("tiles")).unwrap();
    let o = tvr()
        .args(["render"])
        .arg(&scene)
        .arg("-o")
        .arg(d.join("never.png"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("scene.toml:5:") && err.contains("`auto`, `bricks` or `rows`"),
        "names the file, the key's line and the choices: {err}"
    );
    assert!(!d.join("never.png").exists());
    // The key in a good file renders as the flag does.
    std::fs::write(&scene, toml("rows")).unwrap();
    let s = scene.display().to_string();
    let out = d.join("t.npy");
    let from_file = render(&s, &out, &[]);
    let from_flag = render(&s, &out, &["--voxel-layout", "bricks"]);
    assert!(
        from_file == from_flag,
        "rows from the file, bricks from the flag"
    );
}
