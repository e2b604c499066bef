//! Orientation read from files written by nibabel, pynrrd and SimpleITK
//! (fixtures/orientation, made by its make.py): `tvr info` gives the axis
//! codes those libraries compute and the default up and front they imply;
//! a file whose axes are stored mirrored renders as the anatomy, not as
//! its mirror; and the default view puts superior up and the patient's
//! left on the picture's right, as seen from the front.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tvr() -> &'static str {
    env!("CARGO_BIN_EXE_tvr")
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/orientation")
}

fn info(file: &Path) -> serde_json::Value {
    let o = Command::new(tvr())
        .args(["info", "--json"])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}: {}",
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn info_gives_the_codes_the_writing_library_computes_and_the_default_view() {
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("expected.json")).unwrap())
            .unwrap();
    let files = expected.as_object().unwrap();
    assert!(files.len() >= 7);
    for (name, e) in files {
        let j = info(&fixtures().join(name));
        let by = &e["written_by"];
        assert_eq!(j["orientation"], e["codes"], "{name} ({by})");
        assert_eq!(j["default_up"], e["default_up"], "{name} ({by})");
        assert_eq!(j["default_front"], e["default_front"], "{name} ({by})");
        assert_eq!(j["mirrored"], e["mirrored"], "{name} ({by})");
        let oblique = j["oblique_deg"].as_f64().unwrap();
        let want = e["oblique_deg"].as_f64().unwrap_or(0.0);
        assert!((oblique - want).abs() < 0.01, "{name}: oblique {oblique}°");
    }
    // A seed descriptor declares nothing: +y up, as before.
    let j = info(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/headsq_quarter/headsq_quarter.nhdr"),
    );
    assert_eq!(j["orientation"], serde_json::Value::Null);
    assert_eq!(
        (j["default_up"].as_str(), j["default_front"].as_str()),
        (Some("+y"), Some("+z"))
    );
}

/// Renders `file` with the default camera to a `.npy`: `(width, height,
/// premultiplied RGBA)`.
fn render(file: &Path, tag: &str, extra: &[&str]) -> (usize, usize, Vec<f32>) {
    let out = std::env::temp_dir().join(format!("tvr-orient-{}-{tag}.npy", std::process::id()));
    let st = Command::new(tvr())
        .arg("render")
        .arg(file)
        .arg("-o")
        .arg(&out)
        .args([
            "--width",
            "64",
            "--height",
            "64",
            "--slices",
            "64",
            "--backend",
            "cpu",
            "--distance",
            "1.8",
        ])
        .args(extra)
        .status()
        .unwrap();
    assert!(st.success(), "{}", file.display());
    let (h, w, data) = tvr_testdata::kit::read_npy(&out);
    let _ = std::fs::remove_file(&out);
    (w, h, data)
}

/// Opacity summed over a window of the picture: columns `x0..x1`, rows
/// `y0..y1` (row 0 the top).
fn alpha_in(img: &(usize, usize, Vec<f32>), x: (usize, usize), y: (usize, usize)) -> f64 {
    let (w, _, d) = img;
    (y.0..y.1)
        .flat_map(|r| (x.0..x.1).map(move |c| (r, c)))
        .map(|(r, c)| d[(r * w + c) * 4 + 3] as f64)
        .sum()
}

#[test]
fn a_mirrored_file_renders_as_the_anatomy_and_the_default_view_faces_it() {
    let f = fixtures();
    let plain = render(&f.join("nifti_ras.nii"), "ras", &[]);
    let mirrored = render(&f.join("nifti_mirrored.nii"), "mirrored", &[]);
    // The same anatomy, stored mirrored and declared so: the same picture.
    assert!(
        plain.2 == mirrored.2,
        "the mirrored file renders differently"
    );
    // The control: those stored bytes declared as not mirrored render as
    // the mirror image, so the check above can fail.
    let ignored = render(&f.join("nifti_ras_flipped_data.nii"), "ignored", &[]);
    assert!(ignored.2 != plain.2);
    // The view from the front, superior up: the bright block at the top of
    // k lands in the top half; the marker at low i (the patient's left in
    // RAS) on the picture's right, as one sees a face.
    let (w, h, _) = plain;
    for (img, what) in [(&plain, "plain"), (&mirrored, "mirrored")] {
        let top = alpha_in(img, (0, w), (0, h / 2));
        let bottom = alpha_in(img, (0, w), (h / 2, h));
        assert!(top > bottom, "{what}: top {top} vs bottom {bottom}");
        let right = alpha_in(img, (w / 2, w), (0, h));
        let left = alpha_in(img, (0, w / 2), (0, h));
        assert!(right > left * 1.05, "{what}: right {right} vs left {left}");
    }
    let mirror_seen = (
        alpha_in(&ignored, (w / 2, w), (0, h)),
        alpha_in(&ignored, (0, w / 2), (0, h)),
    );
    assert!(
        mirror_seen.1 > mirror_seen.0,
        "the control is not a mirror image: {mirror_seen:?}"
    );
    // --up names the axis: the file's front no longer applies, the mirror
    // still does.
    let z = render(
        &f.join("nifti_mirrored.nii"),
        "mirrored-up",
        &["--up", "+z"],
    );
    let zp = render(&f.join("nifti_ras.nii"), "ras-up", &["--up", "+z"]);
    assert!(z.2 == zp.2);
    assert!(z.2 != plain.2, "--up +z gave the file's default view");
}
