//! The GPU renderer against the CPU production renderer (itself held to
//! the scalar reference by render-cpu's tests), through the same
//! `RegionRenderer` calls the frame makes: random scenes with both eye
//! orders, 8-bit, 16-bit and float densities, non-cubic boxes, `k_a > 0`,
//! scattering, the light on both sides, a camera inside the box; pass 1's
//! transmittance too; an objdiv brick and a halfvecdiv slab. Bound
//! (docs/design.md, "Precision"): 1e-3 max abs per channel, 1e-5 mean abs.
//!
//! Needs a Vulkan adapter; lavapipe (Debian's mesa-vulkan-drivers, which
//! scripts/setup.sh installs) will do. Without one the tests say they were
//! skipped, except under CI=true, where that is a failure.

use tvr_composite::Image;
use tvr_frame::{Held, Job, Layout, Region, RegionRenderer, Shading};
use tvr_render_cpu::{CpuRenderer, Options};
use tvr_render_gpu::{open, GpuRenderer, VolumeFormat, Want};
use tvr_scene::{Camera, DVec3, Decomposition, Light, LightDir};
use tvr_slicing::Plan;
use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::Densities;

use tvr_testdata::kit::{crop, random_curve, Rng};

/// The GPU renderer, or `None` after a skip line (a failure under CI).
fn gpu() -> Option<GpuRenderer> {
    // lavapipe takes one or two threads at random unless told.
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        std::env::set_var("LP_NUM_THREADS", "2");
    }
    match open(Want::Any, None, 0) {
        Ok(g) => Some(g),
        Err(e) => {
            assert!(
                !tvr_testdata::in_ci(),
                "CI=true, where the GPU renderer must run (on lavapipe): {e}"
            );
            tvr_testdata::skip(&format!("needs a Vulkan adapter: {e}"));
            None
        }
    }
}

/// The held share of `vol` for `region`'s rank: here the whole volume.
fn held_of(vol: &Densities, levels: Option<f64>) -> Held {
    Held {
        dims: vol.dims,
        origin: [0; 3],
        global: vol.dims,
        range: (0.0, levels.unwrap_or(1.0)),
    }
}

/// Both renderers' framelets of `job` over the whole image, as images.
fn both(
    gpu: &mut GpuRenderer,
    cpu: &mut CpuRenderer,
    job: &Job<'_>,
    vol: &Densities,
    initial: &[f32],
) -> (Image, Image, u64, u64) {
    gpu.prepare(job.held, vol.clone().into()).unwrap();
    cpu.prepare(job.held, vol.clone().into()).unwrap();
    let (w, h) = (job.plan.camera.width, job.plan.camera.height);
    let (fg, sg) = gpu.framelet(job, initial);
    let (fc, sc) = cpu.framelet(job, initial);
    assert_eq!(fg.rect, fc.rect, "both framelets cover the same pixels");
    let (mut ig, mut ic) = (Image::transparent(w, h), Image::transparent(w, h));
    ig.over_framelet_below(&fg);
    ic.over_framelet_below(&fc);
    (ig, ic, sg.samples, sc.samples)
}

/// Max and mean abs difference over every channel.
fn diff(a: &Image, b: &Image) -> (f64, f64) {
    let (mut max, mut sum) = (0.0f64, 0.0f64);
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..4 {
            let d = (p[c] as f64 - q[c] as f64).abs();
            max = max.max(d);
            sum += d;
        }
    }
    (max, sum / (4 * a.pixels.len()).max(1) as f64)
}

#[test]
fn gpu_frames_equal_the_cpu_production_frames_on_random_scenes() {
    let Some(mut gpu) = gpu() else { return };
    let mut cpu = CpuRenderer::new(Options::default());
    let mut rng = Rng(0xA076_1D64_78BD_642F);
    let (mut worst_max, mut worst_mean, mut ftb, mut btf) = (0.0f64, 0.0f64, 0, 0);
    for case in 0..16 {
        let dims = [rng.int(5, 20), rng.int(5, 20), rng.int(5, 20)];
        let n = dims[0] * dims[1] * dims[2];
        // 8-bit, 16-bit (12-bit CT) and float densities in turn.
        let levels = [Some(255.0), Some(4095.0), None][case % 3];
        let data = (0..n)
            .map(|_| {
                let v = rng.next();
                match levels {
                    Some(l) => ((v * l).round() / l) as f32,
                    None => v as f32,
                }
            })
            .collect();
        let vol = Densities { dims, data };
        let extent = [
            rng.range(0.3, 1.0),
            rng.range(0.3, 1.0),
            rng.range(0.3, 1.0),
        ];
        let m = extent.iter().cloned().fold(0.0, f64::max);
        let size = extent.map(|e| e / m);
        let tf = TransferFunction {
            curves: [
                random_curve(&mut rng, 1.0, 5),
                random_curve(&mut rng, 1.0, 5),
                random_curve(&mut rng, 1.0, 5),
                // Steep ones in some cases.
                random_curve(&mut rng, 0.7, if case % 4 == 3 { 24 } else { 5 }),
            ],
        };
        let inside = case % 8 == 5;
        let camera = Camera {
            azimuth: rng.range(0.0, 360.0),
            elevation: rng.range(-70.0, 70.0),
            distance: if inside { 0.2 } else { rng.range(1.4, 4.0) },
            fov_y: rng.range(15.0, 40.0),
            width: rng.int(16, 40),
            height: rng.int(16, 40),
            up: Default::default(),
            front: None,
        };
        let mut dir = DVec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(0.2, 1.0),
        );
        if case % 2 == 1 {
            dir.z = -dir.z; // the light behind the volume: back to front
        }
        let light = Light {
            dir: LightDir::Camera(dir),
            ambient: if case % 3 == 1 {
                rng.range(0.05, 0.4)
            } else {
                0.0
            },
            diffuse: rng.range(0.5, 1.0),
            scattering: if case % 4 == 2 {
                rng.range(0.05, 0.4)
            } else {
                0.0
            },
        };
        let plan = Plan::new(
            &camera,
            light.world_dir(&camera),
            size,
            dims,
            rng.int(8, 60),
            rng.int(8, 40),
        );
        if plan.front_to_back {
            ftb += 1;
        } else {
            btf += 1;
        }
        let held = held_of(&vol, levels);
        let job = Job {
            held: &held,
            plan: &plan,
            transfer: &tf,
            shading: Shading::from(&light),
            region: Region::whole(),
        };
        let ones = vec![1.0f32; plan.light.res * plan.light.res];
        let (g, c, sg, sc) = both(&mut gpu, &mut cpu, &job, &vol, &ones);
        // The narrowest exact texture: 8-bit numerators, 16-bit, floats.
        let want = [
            VolumeFormat::R8Uint,
            VolumeFormat::R16Uint,
            VolumeFormat::R32Float,
        ][case % 3];
        assert_eq!(gpu.volume_format(), Some(want), "case {case}");
        let (max, mean) = diff(&g, &c);
        assert!(
            c.pixels.iter().any(|p| p[3] > 0.01),
            "case {case} renders nothing: a vacuous comparison"
        );
        assert!(max <= 1e-3, "case {case}: max abs {max:e}");
        assert!(mean <= 1e-5, "case {case}: mean abs {mean:e}");
        assert!(sg > 0 && sc > 0);
        worst_max = worst_max.max(max);
        worst_mean = worst_mean.max(mean);
        // Pass 1 alike.
        let (tg, _) = gpu.transmittance(&job);
        let (tc, _) = cpu.transmittance(&job);
        let tmax = tg
            .iter()
            .zip(&tc)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(tmax <= 1e-3, "case {case}: transmittance max abs {tmax:e}");
        assert!(
            tc.iter().any(|&t| t < 0.9),
            "case {case}: no shadow to compare"
        );
    }
    eprintln!(
        "GPU vs CPU production over 16 random scenes: worst max abs {worst_max:.2e}, worst mean abs {worst_mean:.2e} ({ftb} front to back, {btf} back to front)"
    );
    assert!(ftb >= 3 && btf >= 3, "both eye orders: {ftb} / {btf}");
}

/// An objdiv brick and a halfvecdiv slab: the ownership rule, the held
/// box's origin, the slab's slice range, and an initial light buffer.
#[test]
fn bricks_and_slabs_equal_the_cpu_ones() {
    let Some(mut gpu) = gpu() else { return };
    let mut cpu = CpuRenderer::new(Options::default());
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let dims = [18, 14, 16];
    let n = dims[0] * dims[1] * dims[2];
    let vol = Densities {
        dims,
        data: (0..n).map(|_| rng.next() as f32).collect(),
    };
    let tf = TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::new(vec![(0.0, 0.2), (1.0, 0.9)]).unwrap(),
            Curve::constant(0.5),
            Curve::new(vec![(0.3, 0.0), (1.0, 0.4)]).unwrap(),
        ],
    };
    let camera = Camera {
        azimuth: 40.0,
        elevation: 15.0,
        width: 30,
        height: 26,
        ..Default::default()
    };
    let light = Light::default();
    let size = [1.0, 0.8, 0.9];
    let plan = Plan::new(&camera, light.world_dir(&camera), size, dims, 40, 24);
    let res = plan.light.res;
    // A light buffer as an earlier rank's scan would give.
    let initial: Vec<f32> = (0..res * res).map(|_| rng.range(0.3, 1.0) as f32).collect();
    for (d, ranks) in [(Decomposition::ObjDiv, 4), (Decomposition::HalfVecDiv, 3)] {
        let layout = Layout::new(d, ranks, dims, size);
        for rank in 0..ranks {
            let (lo, hi) = layout.held(rank);
            let (region, _, _) = layout.frame(rank, &plan);
            let voxels = crop(&vol, lo, hi);
            let held = Held {
                dims: voxels.dims,
                origin: lo,
                global: dims,
                range: (0.0, 1.0),
            };
            let job = Job {
                held: &held,
                plan: &plan,
                transfer: &tf,
                shading: Shading::from(&light),
                region,
            };
            let (g, c, _, _) = both(&mut gpu, &mut cpu, &job, &voxels, &initial);
            let (max, mean) = diff(&g, &c);
            assert!(
                max <= 1e-3 && mean <= 1e-5,
                "{d:?} rank {rank}: max {max:e} mean {mean:e}"
            );
            assert!(
                c.pixels.iter().any(|p| p[3] > 0.01),
                "{d:?} rank {rank} draws nothing"
            );
            let (tg, _) = gpu.transmittance(&job);
            let (tc, _) = cpu.transmittance(&job);
            let tmax = tg
                .iter()
                .zip(&tc)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(
                tmax <= 1e-3,
                "{d:?} rank {rank}: transmittance max abs {tmax:e}"
            );
        }
    }
}

/// A volume wider than the adapter's 3D textures is one clear error that
/// gives its size, the limit and the ways out.
#[test]
fn a_volume_too_big_for_the_adapter_is_one_clear_error() {
    let Some(mut gpu) = gpu() else { return };
    gpu.limit_texture_3d(16);
    let vol = Densities {
        dims: [20, 8, 8],
        data: vec![0.5; 20 * 64],
    };
    let e = gpu
        .prepare(&held_of(&vol, None), vol.clone().into())
        .unwrap_err()
        .to_string();
    for want in [
        "20x8x8",
        "at most 16",
        "x has 20",
        "--backend cpu",
        "objdiv",
    ] {
        assert!(e.contains(want), "{e:?} lacks {want:?}");
    }
}

/// Empty-space skipping is exact and skips: on a volume that is empty but
/// for a ball, under a curve of zero opacity below 0.3, the GPU picture is
/// the CPU's and the GPU evaluates under half the samples the CPU's exact
/// mode (no skipping) does.
#[test]
fn empty_space_skipping_is_exact_and_skips() {
    let Some(mut gpu) = gpu() else { return };
    let mut cpu = CpuRenderer::new(Options::default());
    let mut exact = CpuRenderer::new(Options::EXACT);
    let dims = [40, 36, 32];
    let mut data = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let c = |i: usize, n: usize| (i as f64 + 0.5) / n as f64 - 0.6;
                let r =
                    (c(i, dims[0]).powi(2) + c(j, dims[1]).powi(2) + c(k, dims[2]).powi(2)).sqrt();
                data.push((1.0 - 5.0 * r).max(0.0) as f32);
            }
        }
    }
    let vol = Densities { dims, data };
    let tf = TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::constant(0.8),
            Curve::constant(0.6),
            Curve::new(vec![(0.3, 0.0), (1.0, 0.9)]).unwrap(),
        ],
    };
    let camera = Camera {
        azimuth: 30.0,
        elevation: 20.0,
        width: 48,
        height: 40,
        ..Default::default()
    };
    let light = Light::default();
    let plan = Plan::new(
        &camera,
        light.world_dir(&camera),
        [1.0, 0.9, 0.8],
        dims,
        60,
        48,
    );
    let held = held_of(&vol, None);
    let job = Job {
        held: &held,
        plan: &plan,
        transfer: &tf,
        shading: Shading::from(&light),
        region: Region::whole(),
    };
    let ones = vec![1.0f32; plan.light.res * plan.light.res];
    let (g, c, sg, _) = both(&mut gpu, &mut cpu, &job, &vol, &ones);
    let (max, mean) = diff(&g, &c);
    assert!(
        c.pixels.iter().filter(|p| p[3] > 0.05).count() > 20,
        "nothing drawn"
    );
    assert!(max <= 1e-3 && mean <= 1e-5, "max {max:e} mean {mean:e}");
    exact.prepare(&held, vol.clone().into()).unwrap();
    let (_, se) = exact.framelet(&job, &ones);
    eprintln!("samples: GPU {sg}, CPU without skipping {}", se.samples);
    assert!(
        2 * sg < se.samples,
        "GPU {sg} samples vs {} unskipped",
        se.samples
    );
}
