//! The voxels kept in rows give the same passes as in bricks, bit for bit
//! (`VoxelLayout`, docs/design.md "Memory"): light and eye passes, with
//! and without skipping and termination, for 8-bit and 16-bit numerators
//! and float densities, over the whole volume and over each rank's held
//! box of two decompositions (the top-edge clamp at inner and outer faces).

use tvr_frame::{Held, Job, Layout, RegionRenderer, Shading};
use tvr_render_cpu::{CpuRenderer, Options, VoxelLayout};
use tvr_scene::{Camera, Decomposition, Light};
use tvr_slicing::Plan;
use tvr_testdata::kit::crop;
use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::{Densities, Quantised};

/// The held densities of `vol` as `form`: `u8`/`u16` numerators of
/// `levels` (the densities rounded to them), or the `f32` densities.
fn numerators(vol: &Densities, levels: Option<f64>) -> (Quantised, Densities) {
    let Some(l) = levels else {
        return (Quantised::F32(vol.clone()), vol.clone());
    };
    let q: Vec<u32> = vol
        .data
        .iter()
        .map(|&d| (d as f64 * l).round() as u32)
        .collect();
    let dens = Densities {
        dims: vol.dims,
        data: q
            .iter()
            .map(|&q| tvr_volume::density_of(q as f64, l))
            .collect(),
    };
    let dims = vol.dims;
    let voxels = if l <= 255.0 {
        Quantised::U8 {
            dims,
            q: q.iter().map(|&v| v as u8).collect(),
            levels: l,
        }
    } else {
        Quantised::U16 {
            dims,
            q: q.iter().map(|&v| v as u16).collect(),
            levels: l,
        }
    };
    (voxels, dens)
}

#[test]
fn rows_render_as_bricks_bit_for_bit() {
    let n = 20;
    // Curves that follow the density (a zero-opacity run too, so skipping
    // has bricks to skip), so every voxel a sample reads shows.
    let tf = TransferFunction {
        curves: [
            Curve::new(vec![(0.0, 0.2), (1.0, 1.0)]).unwrap(),
            Curve::new(vec![(0.0, 1.0), (1.0, 0.1)]).unwrap(),
            Curve::new(vec![(0.0, 0.3), (0.5, 0.9), (1.0, 0.4)]).unwrap(),
            Curve::new(vec![(0.0, 0.0), (0.15, 0.0), (1.0, 0.6)]).unwrap(),
        ],
    };
    // Densities everywhere, the faces too (where rows clamp and bricks
    // repeat their apron), no two neighbours alike.
    let vol = Densities {
        dims: [n; 3],
        data: (0..n * n * n)
            .map(|v| ((v * 7919) % 101) as f32 / 100.0)
            .collect(),
    };
    let dims = [n; 3];
    let camera = Camera {
        azimuth: 35.0,
        elevation: 20.0,
        width: 40,
        height: 36,
        ..Default::default()
    };
    let light = Light::default();
    let size = [1.0, 0.9, 0.8];
    let plan = Plan::new(&camera, light.world_dir(&camera), size, dims, 45, 32);
    let ones = vec![1.0f32; plan.light.res * plan.light.res];
    let mut compared = 0;
    for levels in [Some(255.0), Some(4095.0), None] {
        let (whole, _) = numerators(&vol, levels);
        let whole_f32 = match &whole {
            Quantised::F32(d) => d.clone(),
            q => q.to_densities(),
        };
        for (d, ranks) in [
            (Decomposition::ObjDiv, 1),
            (Decomposition::ObjDiv, 4),
            (Decomposition::HalfVecDiv, 3),
        ] {
            let layout = Layout::new(d, ranks, dims, size);
            for rank in 0..ranks {
                let (lo, hi) = layout.held(rank);
                let (region, _, _) = layout.frame(rank, &plan);
                let part = crop(&whole_f32, lo, hi);
                let (voxels, _) = numerators(&part, levels);
                let held = Held {
                    dims: part.dims,
                    origin: lo,
                    global: dims,
                    range: (0.0, levels.unwrap_or(1.0)),
                };
                let job = Job {
                    held: &held,
                    plan: &plan,
                    transfer: &tf,
                    shading: Shading::from(&light),
                    region,
                };
                for opts in [Options::default(), Options::EXACT] {
                    let mut bricks = CpuRenderer::new(opts).with_layout(VoxelLayout::Bricks);
                    let mut rows = CpuRenderer::new(opts).with_layout(VoxelLayout::Rows);
                    bricks.prepare(&held, voxels.clone()).unwrap();
                    rows.prepare(&held, voxels.clone()).unwrap();
                    assert_eq!(bricks.rows(), Some(false));
                    assert_eq!(rows.rows(), Some(true));
                    assert_eq!(bricks.voxels(), rows.voxels(), "the same voxel type");
                    let (lb, sb) = bricks.transmittance(&job);
                    let (lr, sr) = rows.transmittance(&job);
                    let what = format!("{levels:?} {d:?} rank {rank} {opts:?}");
                    assert_eq!(sb, sr, "{what}: light samples");
                    assert!(
                        lb.iter().zip(&lr).all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{what}: light buffers differ"
                    );
                    assert!(lb.iter().any(|&t| t < 0.99), "{what}: no shadow cast");
                    let (fb, sb) = bricks.framelet(&job, &ones);
                    let (fr, sr) = rows.framelet(&job, &ones);
                    assert_eq!(sb, sr, "{what}: eye samples");
                    assert_eq!(fb.rect, fr.rect, "{what}");
                    assert!(
                        fb.pixels
                            .iter()
                            .zip(&fr.pixels)
                            .all(|(a, b)| (0..4).all(|c| a[c].to_bits() == b[c].to_bits())),
                        "{what}: framelets differ"
                    );
                    compared += 1;
                }
            }
        }
    }
    assert_eq!(compared, 3 * 8 * 2);
}
