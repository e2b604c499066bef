//! The format variants with no real file in shared/data, on tiny volumes
//! written by independent tools (pynrrd, nibabel, VTK, SimpleITK, numpy;
//! see fixtures/make_fixtures.py): every voxel must equal the value those
//! tools wrote, as recorded in fixtures/expected.json.

use serde_json::Value;
use std::path::PathBuf;
use tvr_volume::{read_volume, VoxelType};

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures"))
}

fn expected() -> Value {
    let p = fixtures().join("expected.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

fn voxel_type(name: &str) -> VoxelType {
    match name {
        "uint8" => VoxelType::U8,
        "int8" => VoxelType::I8,
        "uint16" => VoxelType::U16,
        "int16" => VoxelType::I16,
        "uint32" => VoxelType::U32,
        "int32" => VoxelType::I32,
        "float32" => VoxelType::F32,
        "float64" => VoxelType::F64,
        other => panic!("type {other}"),
    }
}

/// Reads every fixture whose file name ends with `suffix` and checks it;
/// returns how many there were.
fn check_all(suffixes: &[&str]) -> usize {
    let exp = expected();
    let mut n = 0;
    for fx in exp["fixtures"].as_array().unwrap() {
        let file = fx["file"].as_str().unwrap();
        if !suffixes.iter().any(|s| file.ends_with(s)) {
            continue;
        }
        n += 1;
        let path = fixtures().join(file);
        let v = read_volume(&path).unwrap_or_else(|e| panic!("{e}"));
        let t = fx["type"].as_str().unwrap();
        let dims: Vec<usize> = fx["dims"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(v.dims.to_vec(), dims, "{file}");
        assert_eq!(v.voxel_type(), voxel_type(t), "{file}");
        for (a, s) in fx["spacing"].as_array().unwrap().iter().enumerate() {
            let s = s.as_f64().unwrap();
            assert!(
                (v.spacing[a] - s).abs() <= 1e-9 * s,
                "{file}: spacing {:?}",
                v.spacing
            );
            assert!((v.extent[a] - dims[a] as f64 * v.spacing[a]).abs() <= 1e-12);
        }
        let want = exp["values"][t].as_array().unwrap();
        assert_eq!(v.samples.len(), want.len(), "{file}");
        for (i, w) in want.iter().enumerate() {
            assert_eq!(v.samples.get(i), w.as_f64().unwrap(), "{file}: voxel {i}");
        }
    }
    n
}

#[test]
fn nrrd_every_type_raw_gzip_attached_detached_both_endians() {
    assert_eq!(check_all(&[".nrrd", ".nhdr"]), 19);
}

#[test]
fn nifti_every_type_both_endians_and_gz() {
    assert_eq!(check_all(&[".nii", ".nii.gz"]), 11);
}

#[test]
fn vti_appended_binary_ascii_with_and_without_zlib() {
    assert_eq!(check_all(&[".vti"]), 23);
}

#[test]
fn metaimage_mha_and_mhd_raw_and_zlib() {
    assert_eq!(check_all(&[".mha", ".mhd"]), 13);
}

#[test]
fn raw_with_dims_in_the_name() {
    assert_eq!(check_all(&[".raw"]), 8);
}

#[test]
fn every_fixture_is_checked() {
    let n = expected()["fixtures"].as_array().unwrap().len();
    assert_eq!(n, 19 + 11 + 23 + 13 + 8);
}
