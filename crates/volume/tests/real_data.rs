//! Every reader on the real volumes in the data folder (`TVR_DATA`, default
//! `../shared/data`): dims, spacing and the stored min / max / mean the data
//! README lists, and the seed-format copies against their originals. The
//! two the repository carries (`data/`: fuel, headsq_quarter) run without
//! the data folder; a test whose files are missing says it was skipped
//! (`tvr_testdata`).

use std::path::Path;
use tvr_testdata::{carried, file, files};
use tvr_volume::{read_volume, Samples, Volume, VoxelType};

fn read(p: &Path) -> Volume {
    read_volume(p).unwrap_or_else(|e| panic!("{e}"))
}

/// Checks dims, type, spacing and the README's stored min / max / mean.
fn check(
    p: &Path,
    dims: [usize; 3],
    vt: VoxelType,
    spacing: [f64; 3],
    (min, max, mean): (f64, f64, f64),
) -> Volume {
    let rel = p.display();
    let v = read(p);
    assert_eq!(v.dims, dims, "{rel}");
    assert_eq!(v.voxel_type(), vt, "{rel}");
    for a in 0..3 {
        assert!(
            (v.spacing[a] - spacing[a]).abs() < 1e-4 * spacing[a],
            "{rel}: spacing {:?}",
            v.spacing
        );
        assert!((v.extent[a] - dims[a] as f64 * v.spacing[a]).abs() < 1e-9);
    }
    let st = v.stats().unwrap();
    assert_eq!((st.min, st.max), (min, max), "{rel}");
    assert!(
        (st.mean - mean).abs() <= 1e-3 * mean,
        "{rel}: mean {} vs {mean}",
        st.mean
    );
    v
}

#[test]
fn visible_human_gzip_nrrd() {
    let Some(p) = file("visible_human_female_ct_head/vhf_head_512x512x234_int16.nrrd") else {
        return;
    };
    let t = std::time::Instant::now();
    check(
        &p,
        [512, 512, 234],
        VoxelType::I16,
        [1.0, 1.0, 1.0],
        (0.0, 4087.0, 114.714),
    );
    eprintln!("vhf read + stats: {:?}", t.elapsed());
}

#[test]
fn cthead_unc_detached_gzip_big_endian() {
    let Some(p) = file("cthead_unc/CThead.nhdr") else {
        return;
    };
    check(
        &p,
        [256, 256, 113],
        VoxelType::I16,
        [1.0, 1.0, 2.0],
        (0.0, 3272.0, 379.542),
    );
}

#[test]
fn vti_appended_zlib() {
    let Some(p) = files(&[
        "engine/engine.vti",
        "bonsai/bonsai.vti",
        "aneurism/aneurism.vti",
    ]) else {
        return;
    };
    for (p, dims, mean) in [
        (&p[0], [256, 256, 128], 22.3488),
        (&p[1], [256, 256, 256], 13.7114),
        (&p[2], [256, 256, 256], 1.06921),
    ] {
        check(p, dims, VoxelType::U8, [1.0; 3], (0.0, 255.0, mean));
    }
}

#[test]
fn vti_inline_binary_zlib() {
    let Some(p) = file("lidc2_chest_ct/LIDC2.vti") else {
        return;
    };
    check(
        &p,
        [256, 256, 133],
        VoxelType::U8,
        [1.40625, 1.40625, 2.5],
        (0.0, 255.0, 7.05451),
    );
}

#[test]
fn nrrd_attached_raw_and_detached_raw() {
    let Some(p) = files(&["tooth/tooth.nrrd", "nucleon/nucleon.nrrd"]) else {
        return;
    };
    check(
        &p[0],
        [103, 94, 161],
        VoxelType::U8,
        [1.0; 3],
        (0.0, 255.0, 103.165),
    );
    check(
        &p[1],
        [41, 41, 41],
        VoxelType::U8,
        [1.0; 3],
        (0.0, 249.0, 39.3977),
    );
}

/// On the copy the repository carries: runs without the data folder.
#[test]
fn nrrd_detached_raw_headsq_quarter() {
    let p = carried("headsq_quarter/headsq_quarter.nhdr");
    check(
        &p,
        [64, 64, 93],
        VoxelType::U16,
        [3.2, 3.2, 1.5],
        (0.0, 3926.0, 507.687),
    );
}

/// On the copy the repository carries: runs without the data folder.
#[test]
fn raw_with_dims_in_the_name_equals_its_nhdr() {
    let raw = read(&carried(
        "headsq_quarter/headsq_quarter_64x64x93_uint16_le.raw",
    ));
    let nhdr = read(&carried("headsq_quarter/headsq_quarter.nhdr"));
    assert_eq!(raw.dims, nhdr.dims);
    assert_eq!(raw.samples, nhdr.samples);
    assert_eq!(raw.spacing, [1.0; 3]);
}

#[test]
fn nifti_gz() {
    let Some(p) = file("seg3d_mr_head/MR.nii.gz") else {
        return;
    };
    let mr = check(
        &p,
        [160, 232, 160],
        VoxelType::U8,
        [1.0, 0.898437, 0.898437],
        (0.0, 255.0, 55.6883),
    );
    // scl_slope is 2.0078 in this file: the values stay as stored.
    assert_eq!(mr.stats().unwrap().max, 255.0);
}

/// On the copy the repository carries: runs without the data folder.
#[test]
fn nifti_gz_fuel() {
    check(
        &carried("fuel/fuel.nii.gz"),
        [64, 33, 32],
        VoxelType::U8,
        [1.0; 3],
        (0.0, 255.0, 7.54343),
    );
}

#[test]
fn seed_engine_equals_engine_vti() {
    let Some(p) = files(&["seed_format/engine/engine.volume", "engine/engine.vti"]) else {
        return;
    };
    let seed = read(&p[0]);
    let vti = read(&p[1]);
    assert_eq!(seed.dims, [256, 256, 128]);
    assert_eq!(seed.extent, [1.0, 1.0, 0.5]);
    assert_eq!(seed.spacing, [1.0 / 256.0, 1.0 / 256.0, 0.5 / 128.0]);
    assert_eq!(seed.voxel_type(), VoxelType::U8);
    assert_eq!(seed.samples, vti.samples);
    // Same physical shape either way.
    assert_eq!(seed.normalised_size(), vti.normalised_size());
}

#[test]
fn seed_cthead_matches_cthead_unc() {
    let Some(p) = files(&["seed_format/cthead/cthead.volume", "cthead_unc/CThead.nhdr"]) else {
        return;
    };
    let seed = read(&p[0]);
    let unc = read(&p[1]);
    assert_eq!(seed.dims, unc.dims);
    assert_eq!(seed.voxel_type(), VoxelType::U16);
    assert_eq!(seed.extent, [1.0, 1.0, 0.8828]);
    let (a, b) = (seed.stats().unwrap(), unc.stats().unwrap());
    eprintln!("seed cthead u16 {a:?}\nunc cthead int16 BE {b:?}");
    // The same voxels, the int16 ones all non-negative.
    assert_eq!((a.min, a.max), (b.min, b.max));
    assert!((a.mean - b.mean).abs() < 1e-9 * b.mean);
    let (Samples::U16(s), Samples::I16(u)) = (&seed.samples, &unc.samples) else {
        panic!("types")
    };
    assert!(s.iter().zip(u).all(|(&s, &u)| i32::from(s) == i32::from(u)));
}

#[test]
fn seed_nucleon_float_msb_is_nucleon_times_half_minus_20() {
    let Some(p) = files(&["seed_format/nucleon/nucleon.volume", "nucleon/nucleon.nrrd"]) else {
        return;
    };
    let seed = read(&p[0]);
    let orig = read(&p[1]);
    assert_eq!(seed.dims, [41, 41, 41]);
    let (Samples::F32(f), Samples::U8(u)) = (&seed.samples, &orig.samples) else {
        panic!("types")
    };
    assert_eq!(f.len(), u.len());
    for (&f, &u) in f.iter().zip(u) {
        assert_eq!(f, f32::from(u) * 0.5 - 20.0);
    }
}
