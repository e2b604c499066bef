//! The view-up axis (`--up`): `+y` is the design's original camera to the
//! bit, and for every axis a marker block lands where the frame
//! `(A, U, B)` of docs/design.md puts it: a block at the top of the up
//! axis at the top of the picture, a block at the far end of `A` on its
//! right (azimuth and elevation 0: the eye on `+B`).

use std::path::{Path, PathBuf};
use std::process::Command;
use tvr_testdata::kit::read_npy;

const N: usize = 24;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvr-views-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A scene of one dense block: voxels with `i_axis ≥ 18` (the far end of
/// `axis` when `positive`, else `i_axis < 6`), the middle third of the
/// other two axes; inline curves, so the picture depends on nothing else.
fn marker(axis: usize, positive: bool) -> PathBuf {
    let d = dir();
    let mut v = vec![0u8; N * N * N];
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let c = [i, j, k];
                let along = if positive { c[axis] >= 18 } else { c[axis] < 6 };
                let middle = (0..3)
                    .filter(|&a| a != axis)
                    .all(|a| (8..16).contains(&c[a]));
                if along && middle {
                    v[i + N * (j + N * k)] = 255;
                }
            }
        }
    }
    let tag = format!("m{axis}{}", if positive { "p" } else { "n" });
    let raw = format!("{tag}_{N}x{N}x{N}_uint8.raw");
    std::fs::write(d.join(&raw), v).unwrap();
    let scene = d.join(format!("{tag}.toml"));
    std::fs::write(
        &scene,
        format!(
            "volume = \"{raw}\"\n[transfer]\nred = [[0, 1]]\ngreen = [[0, 1]]\nblue = [[0, 1]]\nalpha = [[0, 0], [0.5, 0], [1, 0.9]]\n[camera]\nwidth = 64\nheight = 64\n"
        ),
    )
    .unwrap();
    scene
}

fn render(scene: &Path, extra: &[&str], tag: &str) -> (usize, usize, Vec<f32>) {
    let out = dir().join(format!("{tag}.npy"));
    let o = Command::new(env!("CARGO_BIN_EXE_tvr"))
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(&out)
        .args(["--backend", "cpu"])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    read_npy(&out)
}

/// The alpha-weighted centre of the picture, `(x, y)` in `[0, 1]`, `y = 0`
/// the top.
fn centre(h: usize, w: usize, px: &[f32]) -> (f64, f64) {
    let (mut sx, mut sy, mut s) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let a = px[4 * (x + w * y) + 3] as f64;
            sx += a * (x as f64 + 0.5);
            sy += a * (y as f64 + 0.5);
            s += a;
        }
    }
    assert!(s > 1.0, "nothing drawn");
    (sx / s / w as f64, sy / s / h as f64)
}

#[test]
fn plus_y_up_is_the_original_camera_to_the_bit() {
    for scene in ["synthetic:40x32x24".into(), marker(2, true)] {
        let flags = ["--azimuth", "37", "--elevation", "21"];
        let (_, _, a) = render(&scene, &flags, "default");
        let mut with = flags.to_vec();
        with.extend(["--up", "+y"]);
        let (_, _, b) = render(&scene, &with, "plus-y");
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

#[test]
fn a_marker_at_the_top_of_the_up_axis_is_at_the_top_and_one_along_a_on_the_right() {
    // (up, its axis index and sign, A's axis index and sign)
    let cases = [
        ("+x", 0, true, 1, false),
        ("-x", 0, false, 1, true),
        ("+y", 1, true, 0, true),
        ("-y", 1, false, 0, false),
        ("+z", 2, true, 0, true),
        ("-z", 2, false, 0, true),
    ];
    for (up, u_axis, u_pos, a_axis, a_pos) in cases {
        let (h, w, px) = render(&marker(u_axis, u_pos), &["--up", up], &format!("top{up}"));
        let (cx, cy) = centre(h, w, &px);
        assert!(
            cy < 0.4 && (cx - 0.5).abs() < 0.1,
            "--up {up}: the top marker at ({cx:.2}, {cy:.2})"
        );
        let (h, w, px) = render(&marker(a_axis, a_pos), &["--up", up], &format!("right{up}"));
        let (cx, cy) = centre(h, w, &px);
        assert!(
            cx > 0.6 && (cy - 0.5).abs() < 0.1,
            "--up {up}: the A marker at ({cx:.2}, {cy:.2})"
        );
    }
}

#[test]
fn a_toml_scene_takes_up_and_a_bad_one_names_the_line() {
    let d = dir();
    let s = d.join("up.toml");
    std::fs::write(
        &s,
        "volume = \"synthetic:16x16x16\"\n[camera]\nwidth = 16\nheight = 16\nup = \"sideways\"\n",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_tvr"))
        .arg("render")
        .arg(&s)
        .arg("-o")
        .arg(d.join("x.png"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0));
    assert!(
        err.contains(&format!("{}:5:", s.display())) && err.contains("+z"),
        "{err}"
    );
}
