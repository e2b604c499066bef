//! Every real data set renders to a picture of the object whose volumetric
//! shadows matter: against the same render without shadows
//! (`--ambient 1 --diffuse 0`), mean brightness differs by ≥ 5 % and ≥ 10 %
//! of the covered pixels differ by more than 0.05. The data sets come from
//! the data folder (`TVR_DATA`); without it the two the repository carries
//! still run and the others say they were skipped (`tvr_testdata`).

use std::path::Path;
use std::process::Command;

use tvr_testdata::kit::read_npy;

fn render(scene: &Path, out: &Path, extra: &[&str]) -> Vec<f32> {
    let st = Command::new(env!("CARGO_BIN_EXE_tvr"))
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .args(["--width", "128", "--height", "128"])
        .args(extra)
        .status()
        .unwrap();
    assert!(st.success(), "tvr render {} failed", scene.display());
    let (h, w, px) = read_npy(out);
    assert_eq!((h, w), (128, 128));
    px
}

/// (mean brightness change, fraction of covered pixels changed by > 0.05,
/// fraction of pixels covered).
fn shadow_effect(scene: &Path, tag: &str) -> (f64, f64, f64) {
    let dir = std::env::temp_dir().join(format!("tvr-shadows-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lit = render(scene, &dir.join(format!("{tag}-shadowed.npy")), &[]);
    let flat = render(
        scene,
        &dir.join(format!("{tag}-unshadowed.npy")),
        &["--ambient", "1", "--diffuse", "0"],
    );
    let n = lit.len() / 4;
    let bright = |px: &[f32]| -> f64 {
        px.chunks_exact(4)
            .map(|p| (p[0] + p[1] + p[2]) as f64 / 3.0)
            .sum::<f64>()
            / n as f64
    };
    let (b_lit, b_flat) = (bright(&lit), bright(&flat));
    let mut covered = 0usize;
    let mut changed = 0usize;
    for (a, b) in lit.chunks_exact(4).zip(flat.chunks_exact(4)) {
        // Alpha is the same with and without shadows; only colour changes.
        assert!((a[3] - b[3]).abs() < 1e-6);
        if a[3] > 0.05 {
            covered += 1;
            if (0..3).any(|c| (a[c] - b[c]).abs() > 0.05) {
                changed += 1;
            }
        }
    }
    assert!(b_flat > 0.0, "{tag}: empty picture");
    (
        (b_flat - b_lit).abs() / b_flat,
        changed as f64 / covered.max(1) as f64,
        covered as f64 / n as f64,
    )
}

/// [`check_scene`] on each of `rels`, or on none (one skip line) when the
/// data folder lacks any of them.
fn check(rels: &[&str]) {
    let Some(scenes) = tvr_testdata::files(rels) else {
        return;
    };
    for (rel, scene) in rels.iter().zip(&scenes) {
        check_scene(rel, scene);
    }
}

fn check_scene(rel: &str, scene: &Path) {
    let tag = rel.replace('/', "_");
    let (db, changed, covered) = shadow_effect(scene, &tag);
    eprintln!(
        "{rel}: covered {:.1} % of pixels, brightness differs by {:.1} %, {:.1} % of covered pixels by > 0.05",
        100.0 * covered,
        100.0 * db,
        100.0 * changed
    );
    assert!(
        covered >= 0.01,
        "{rel}: the object covers only {:.2} % of the picture",
        100.0 * covered
    );
    assert!(
        db >= 0.05,
        "{rel}: mean brightness differs by only {:.1} %",
        100.0 * db
    );
    assert!(
        changed >= 0.10,
        "{rel}: only {:.1} % of covered pixels differ",
        100.0 * changed
    );
}

#[test]
fn seed_configs_have_shadows_that_matter() {
    check(&[
        "seed_format/cthead/cthead.cfg",
        "seed_format/engine/engine.cfg",
        "seed_format/nucleon/nucleon.cfg",
        "visible_human_female_ct_head/vhf.cfg",
    ]);
}

#[test]
fn nrrd_files_have_shadows_that_matter() {
    check(&[
        "cthead_unc/CThead.nhdr",
        "nucleon/nucleon.nrrd",
        "tooth/tooth.nrrd",
        "visible_human_female_ct_head/vhf_head_512x512x234_int16.nrrd",
    ]);
}

#[test]
fn vti_files_have_shadows_that_matter() {
    check(&[
        "engine/engine.vti",
        "bonsai/bonsai.vti",
        "aneurism/aneurism.vti",
        "lidc2_chest_ct/LIDC2.vti",
    ]);
}

#[test]
fn nifti_files_have_shadows_that_matter() {
    check(&["seg3d_mr_head/MR.nii.gz"]);
}

/// The NRRD and the NIfTI file the repository carries: without the data
/// folder too.
#[test]
fn carried_files_have_shadows_that_matter() {
    for rel in ["headsq_quarter/headsq_quarter.nhdr", "fuel/fuel.nii.gz"] {
        check_scene(rel, &tvr_testdata::carried(rel));
    }
}
