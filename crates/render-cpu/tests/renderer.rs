//! The renderer against numbers: the scalar reference on random scenes,
//! analytic slabs and shadows, and convergence in the slice count.

use tvr_composite::Image;
use tvr_render_cpu::{
    light_pass, reference, render_pass, Bricks, Field, LightBuffer, MinMax, Options, Region,
    Shading, Simd, EYE_EPSILON,
};
use tvr_scene::{Camera, DVec3, Light, LightDir};
use tvr_slicing::Plan;
use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::Densities;

use tvr_testdata::kit::Rng;

fn production(plan: &Plan, vol: &Densities, tf: &TransferFunction, shading: Shading) -> Image {
    render_with(plan, vol, tf, shading, Options::EXACT)
}

fn render_with(
    plan: &Plan,
    vol: &Densities,
    tf: &TransferFunction,
    shading: Shading,
    opts: Options,
) -> Image {
    render_with_levels(plan, vol, tf, shading, opts, 255.0)
}

/// [`render_with`] with the bricked copy in u16 where every density is
/// `q/levels`.
fn render_with_levels(
    plan: &Plan,
    vol: &Densities,
    tf: &TransferFunction,
    shading: Shading,
    opts: Options,
    levels: f64,
) -> Image {
    // As the binary runs it: with the skipping grid and the bricked copy
    // (in u16 where the data are 8-bit values, see `quantised`).
    let minmax = MinMax::new(&Field::whole(vol));
    let bricks = Bricks::new(&Field::whole(vol), Some(levels));
    let (f, _) = render_pass(
        plan,
        Field::whole(vol).with_minmax(&minmax).with_bricks(&bricks),
        tf,
        &Region::whole(),
        shading,
        LightBuffer::ones(plan.light.res),
        opts,
    );
    let mut img = Image::transparent(plan.camera.width, plan.camera.height);
    img.over_framelet_below(&f);
    img
}

/// The densities as 8-bit data normalise to, `q/255`: the bricked copy
/// then holds `q` as u16.
fn quantised(vol: &mut Densities) {
    quantised_to(vol, 255.0);
}

/// The densities rounded to multiples of `1/levels`.
fn quantised_to(vol: &mut Densities, levels: f64) {
    for d in &mut vol.data {
        *d = ((*d as f64 * levels).round() * (1.0 / levels)) as f32;
    }
}

fn random_curve(rng: &mut Rng, max_y: f64) -> Curve {
    random_curve_of(rng, max_y, 5)
}

use tvr_testdata::kit::random_curve as random_curve_of;

/// A random direction toward the light in camera coordinates: beside the
/// eye in even cases (front to back), behind the volume in odd ones (back
/// to front).
fn light_dir(rng: &mut Rng, case: usize) -> DVec3 {
    let mut dir = DVec3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(0.2, 1.0),
    );
    if case % 2 == 1 {
        dir.z = -dir.z;
    }
    dir
}

/// The largest difference of any channel between two frames.
fn max_diff(a: &Image, b: impl IntoIterator<Item = [f64; 4]>) -> f64 {
    diffs(a, b).0
}

/// The largest and the mean absolute difference of a channel between two
/// frames (the mean over every channel of every pixel).
fn diffs(a: &Image, b: impl IntoIterator<Item = [f64; 4]>) -> (f64, f64) {
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for (x, y) in a.pixels.iter().zip(b) {
        for c in 0..4 {
            let d = (x[c] as f64 - y[c]).abs();
            max = max.max(d);
            sum += d;
            n += 1;
        }
    }
    (max, sum / n.max(1) as f64)
}

/// The design's bound on a production frame against the reference:
/// 1e-3 max abs a channel, 1e-5 mean abs.
const MAX_BOUND: f64 = 1e-3;
const MEAN_BOUND: f64 = 1e-5;

/// The kernels this CPU runs, widest first, and the portable one-lane
/// instance of the same kernels.
fn kernel_levels() -> Vec<Simd> {
    let mut levels: Vec<Simd> = [Simd::Avx512, Simd::Avx2]
        .into_iter()
        .filter(|&l| l.available() == l)
        .collect();
    levels.push(Simd::Portable);
    levels
}

/// The steepest segment of any of the curves.
fn steepest(tf: &TransferFunction) -> f64 {
    tf.curves
        .iter()
        .flat_map(|c| {
            c.points()
                .windows(2)
                .map(|w| ((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

/// Every kernel (each instruction set this CPU has, and the portable one)
/// against the `f64` reference on random scenes: both eye orders, camera
/// and world lights, scattering, 8-bit and float data, every fourth case a
/// steep alpha segment (slope 4000–6000, as steep as the random curves'
/// 4640), with skipping and termination off and on.
#[test]
fn production_equals_scalar_reference_on_random_scenes() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut ftb, mut btf) = (0, 0);
    let mut worst = std::collections::BTreeMap::new();
    let mut steep = 0.0f64;
    for case in 0..24 {
        let dims = [rng.int(4, 18), rng.int(4, 18), rng.int(4, 18)];
        let n = dims[0] * dims[1] * dims[2];
        let mut vol = Densities {
            dims,
            data: (0..n).map(|_| rng.next() as f32).collect(),
        };
        if case % 2 == 1 {
            quantised(&mut vol);
        }
        let extent = [
            rng.range(0.3, 1.0),
            rng.range(0.3, 1.0),
            rng.range(0.3, 1.0),
        ];
        let m = extent.iter().cloned().fold(0.0, f64::max);
        let size = extent.map(|e| e / m);
        let mut tf = TransferFunction {
            curves: [
                random_curve(&mut rng, 1.0),
                random_curve(&mut rng, 1.0),
                random_curve(&mut rng, 1.0),
                random_curve(&mut rng, 0.6),
            ],
        };
        if case % 4 == 3 {
            // A steep step in opacity: 0 to y over 1e-4 of density.
            let x = rng.range(0.2, 0.7);
            let y = rng.range(0.4, 0.6);
            tf.curves[3] = Curve::new(vec![(x, 0.0), (x + 1e-4, y), (0.9, 0.5 * y)]).unwrap();
        }
        steep = steep.max(steepest(&tf));
        let camera = Camera {
            azimuth: rng.range(0.0, 360.0),
            elevation: rng.range(-70.0, 70.0),
            distance: rng.range(1.2, 4.0),
            fov_y: rng.range(15.0, 40.0),
            width: rng.int(16, 36),
            height: rng.int(16, 36),
            up: Default::default(),
            front: None,
        };
        let dir = light_dir(&mut rng, case);
        let light = Light {
            dir: if case % 4 < 2 {
                LightDir::Camera(dir)
            } else {
                LightDir::World(dir)
            },
            ambient: rng.range(0.0, 0.3),
            diffuse: rng.range(0.5, 1.0),
            scattering: if case % 3 == 0 {
                rng.range(0.05, 0.5)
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
        let shading = Shading::from(&light);
        let want = reference::render(&plan, &vol, &tf, shading);
        let covered = want.iter().filter(|w| w[3] > 0.01).count();
        assert!(
            covered > 0,
            "case {case} renders nothing: a vacuous comparison"
        );
        for simd in kernel_levels() {
            for (name, opts) in [
                (
                    "exact",
                    Options {
                        simd,
                        ..Options::EXACT
                    },
                ),
                (
                    "skip+terminate",
                    Options {
                        simd,
                        ..Options::default()
                    },
                ),
            ] {
                let got = render_with(&plan, &vol, &tf, shading, opts);
                let (max, mean) = diffs(&got, want.iter().copied());
                assert!(
                    max <= MAX_BOUND && mean <= MEAN_BOUND,
                    "case {case}, {simd:?} {name}: max abs {max:e}, mean abs {mean:e}"
                );
                let w = worst.entry((simd, name)).or_insert((0.0f64, 0.0f64));
                *w = (w.0.max(max), w.1.max(mean));
            }
        }
    }
    for ((simd, name), (max, mean)) in &worst {
        eprintln!(
            "{} {name}: worst max abs {max:e}, worst mean abs {mean:e} over 24 scenes",
            simd.name()
        );
    }
    eprintln!("steepest curve segment: slope {steep:.0}");
    assert!(steep > 4000.0, "no steep curve: {steep}");
    assert!(
        ftb >= 6 && btf >= 6,
        "both eye orders: {ftb} front-to-back, {btf} back-to-front"
    );
}

fn uniform(dims: [usize; 3], d: f32) -> Densities {
    Densities {
        dims,
        data: vec![d; dims[0] * dims[1] * dims[2]],
    }
}

/// Length of the ray `o + t·dir` inside the box `[−s/2, s/2]` (slab method).
fn chord(o: DVec3, dir: DVec3, s: DVec3) -> f64 {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let (lo, hi) = ((-0.5 * s[a] - o[a]) / dir[a], (0.5 * s[a] - o[a]) / dir[a]);
        t0 = t0.max(lo.min(hi));
        t1 = t1.min(lo.max(hi));
    }
    (t1 - t0).max(0.0)
}

#[test]
fn uniform_slab_alpha_is_one_minus_transmittance_of_its_thickness() {
    // A uniform box 1 × 1 × 0.5 of constant opacity A per voxel spacing δ:
    // along a ray of chord L the alpha is 1 − (1 − A)^(L/δ), within one sample.
    let a = 0.05;
    let tf = TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::constant(0.5),
            Curve::constant(0.25),
            Curve::constant(a),
        ],
    };
    let dims = [16, 16, 8];
    let vol = uniform(dims, 1.0);
    let shading = Shading {
        ambient: 1.0,
        diffuse: 0.0,
        scattering: 0.0,
    };
    for (light, az, el) in [
        (DVec3::Z, 0.0, 0.0),                        // h along the view: exact
        (DVec3::new(-0.4, 0.6, 1.0), 25.0, 15.0),    // oblique slices
        (DVec3::new(0.5, -0.3, -1.0), 200.0, -20.0), // back to front
    ] {
        let camera = Camera {
            azimuth: az,
            elevation: el,
            width: 33,
            height: 33,
            ..Camera::default()
        };
        let l = Light {
            dir: LightDir::Camera(light),
            ..Light::default()
        }
        .world_dir(&camera);
        let plan = Plan::new(&camera, l, [1.0, 1.0, 0.5], dims, 97, 32);
        let img = production(&plan, &vol, &tf, shading);
        let mut checked = 0;
        for y in 0..33 {
            for x in 0..33 {
                let dir = camera.ray_dir(&plan.basis, x, y);
                let len = chord(plan.eye, dir, plan.size);
                if len < 0.05 {
                    continue;
                }
                let p = img.get(x, y);
                let alpha = p[3] as f64;
                // Exponent n·Δ_eye/δ the samples sum to, against L/δ.
                let got = (1.0 - alpha).ln() / (1.0 - a).ln();
                let want = len / plan.voxel_spacing;
                let one_sample = plan.eye_exponent(dir);
                assert!(
                    (got - want).abs() <= one_sample + 1e-6,
                    "pixel ({x}, {y}): exponent {got} vs L/δ = {want} (one sample = {one_sample})"
                );
                let through_faces = (len - plan.size.z / dir.z.abs()).abs() < 1e-9;
                if light == DVec3::Z && through_faces {
                    assert!(
                        (got - want).abs() < 1e-4,
                        "aligned slices are exact through the z faces: {got} vs {want}"
                    );
                }
                // With k_a = 1, k_d = 0 the colour is c·alpha.
                assert!((p[1] as f64 - 0.5 * alpha).abs() < 1e-6);
                checked += 1;
            }
        }
        assert!(checked > 300, "only {checked} pixels checked");
    }
}

#[test]
fn occluder_shadow_is_its_transmittance_on_what_lies_behind() {
    // 32³ voxels in the unit box, lit from the eye (l = v = +z, so h = +z
    // and the planes are z = c_k). Density 1 in an occluder (layers k ≥ 24,
    // x < 0 only) and a receiver (layers k ≤ 7, all x), 0 elsewhere. Opacity
    // is 0 below density 0.99 and A at 1, so only samples between voxel-centre
    // planes of the solid layers count, and their number follows from c_k.
    let n = 32usize;
    let mut data = vec![0f32; n * n * n];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                if (k >= 24 && i < 16) || k <= 7 {
                    data[i + n * (j + n * k)] = 1.0;
                }
            }
        }
    }
    let vol = Densities { dims: [n; 3], data };
    let a = 0.1;
    let tf = TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::constant(1.0),
            Curve::constant(1.0),
            Curve::new(vec![(0.0, 0.0), (0.99, 0.0), (1.0, a)]).unwrap(),
        ],
    };
    let camera = Camera {
        width: 64,
        height: 64,
        ..Camera::default()
    };
    let slices = 64;
    let plan = Plan::new(&camera, DVec3::Z, [1.0; 3], [n; 3], slices, 64);
    assert!(plan.front_to_back && (plan.h - DVec3::Z).length() < 1e-15);
    // Voxel-centre planes z_c(k) = (k + ½)/n − ½ bound the solid parts.
    let zc = |k: usize| (k as f64 + 0.5) / n as f64 - 0.5;
    let planes: Vec<f64> = (0..slices).map(|k| plan.plane(k)).collect();
    let n_occ = planes.iter().filter(|&&c| c >= zc(24)).count();
    let n_rec = planes.iter().filter(|&&c| c <= zc(7)).count();
    assert_eq!((n_occ, n_rec), (15, 15));
    let exp_l = plan.spacing / plan.voxel_spacing; // Δ/(l·h)/δ with l·h = 1
    let alpha_l = 1.0 - (1.0f64 - a).powf(exp_l);

    // The light buffer after the whole volume: (1 − α')^n on each side.
    let (light, _) = light_pass(
        &plan,
        Field::whole(&vol),
        &tf,
        &Region::whole(),
        Shading::default(),
        Options::EXACT,
    );
    for (x, n_solid) in [(-0.25, n_occ + n_rec), (0.25, n_rec)] {
        let p = DVec3::new(x, 0.1, 0.0);
        let t = light.lookup(&plan.light, p);
        let want = (1.0 - alpha_l).powi(n_solid as i32);
        // In `f32` (the kernels): the control point 0.99 rounds by 1e-8,
        // which the curve's slope of 10 makes 1e-7 in A, 7e-6 relative in
        // T after 30 samples (measured).
        assert!(
            (t - want).abs() < 2e-5 * want,
            "x = {x}: T = {t}, (1 − α')^{n_solid} = {want}"
        );
    }

    // The picture: the j-th solid sample on a ray sees transmittance
    // (1 − α'_l)^j and lies behind (1 − α'_e)^j, so
    // C = α'_e·(1 − q^n)/(1 − q), q = (1 − α'_e)(1 − α'_l).
    let img = production(&plan, &vol, &tf, Shading::default());
    for (px, n_solid) in [(16usize, n_occ + n_rec), (47, n_rec)] {
        let dir = camera.ray_dir(&plan.basis, px, 32);
        let alpha_e = 1.0 - (1.0f64 - a).powf(plan.eye_exponent(dir));
        let q = (1.0 - alpha_e) * (1.0 - alpha_l);
        let want = alpha_e * (1.0 - q.powi(n_solid as i32)) / (1.0 - q);
        let got = img.get(px, 32);
        // 1e-5: the `f32` kernels' curve (above) over 30 samples.
        assert!(
            (got[0] as f64 - want).abs() < 1e-5,
            "pixel {px}: {} vs {want}",
            got[0]
        );
        let want_a = 1.0 - (1.0 - alpha_e).powi(n_solid as i32);
        assert!(
            (got[3] as f64 - want_a).abs() < 1e-5,
            "pixel {px}: alpha {} vs {want_a}",
            got[3]
        );
    }
    // The receiver's part behind the occluder is dimmed by exactly
    // (1 − α'_l)^n_occ against its lit part (the same eye path length).
    let shadowed = {
        let dir = camera.ray_dir(&plan.basis, 16, 32);
        let ae = 1.0 - (1.0f64 - a).powf(plan.eye_exponent(dir));
        let q = (1.0 - ae) * (1.0 - alpha_l);
        img.get(16, 32)[0] as f64 - ae * (1.0 - q.powi(n_occ as i32)) / (1.0 - q)
    };
    let lit = img.get(47, 32)[0] as f64;
    let dir = camera.ray_dir(&plan.basis, 16, 32);
    let ae = 1.0 - (1.0f64 - a).powf(plan.eye_exponent(dir));
    let ratio = shadowed / lit / (1.0 - ae).powi(n_occ as i32);
    assert!(
        (ratio - (1.0 - alpha_l).powi(n_occ as i32)).abs() < 1e-5,
        "ratio {ratio}"
    );
}

#[test]
fn converges_with_the_slice_count() {
    // A smooth blob, so the error is the slicing's, not aliasing.
    let n = 32usize;
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let p = [i, j, k].map(|v| (v as f64 + 0.5) / n as f64 - 0.5);
                let r2 = (p[0] + 0.08).powi(2) + p[1].powi(2) + (p[2] - 0.05).powi(2);
                data.push((-r2 / (2.0 * 0.18 * 0.18)).exp() as f32);
            }
        }
    }
    let vol = Densities { dims: [n; 3], data };
    let tf = TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::new(vec![(0.0, 0.6), (1.0, 1.0)]).unwrap(),
            Curve::new(vec![(0.0, 1.0), (1.0, 0.4)]).unwrap(),
            Curve::new(vec![(0.0, 0.0), (1.0, 0.35)]).unwrap(),
        ],
    };
    let camera = Camera {
        azimuth: 30.0,
        elevation: 20.0,
        width: 40,
        height: 40,
        ..Camera::default()
    };
    let l = Light::default().world_dir(&camera);
    let render = |slices| {
        let plan = Plan::new(&camera, l, [1.0; 3], [n; 3], slices, 48);
        production(&plan, &vol, &tf, Shading::default())
    };
    let truth = render(4096);
    let err = |img: &Image| -> f64 {
        img.pixels
            .iter()
            .zip(&truth.pixels)
            .map(|(a, b)| (0..4).map(|c| (a[c] - b[c]).abs() as f64).sum::<f64>())
            .sum::<f64>()
            / img.pixels.len() as f64
    };
    let errs: Vec<f64> = [64, 128, 256, 512, 1024]
        .iter()
        .map(|&s| err(&render(s)))
        .collect();
    eprintln!("mean abs error against 4096 slices, N = 64..1024: {errs:?}");
    for w in errs.windows(2) {
        assert!(w[1] > 0.0);
        assert!(
            w[0] / w[1] >= 1.5,
            "errors {errs:?}: ratio {} < 1.5",
            w[0] / w[1]
        );
    }
}

/// A steep opacity step (slope 5000) on a CT-sized volume of 12-bit
/// noise, the worst case for the kernels' precision: a density gradient
/// of about one a voxel, voxel indices up to 256. Both eye orders, every
/// kernel, skipping and termination on. (With the sample positions in
/// `f32` this scene measured 7.5e-2 max abs and 2.0e-5 mean abs: the
/// positions are `f64`, see `kernels/optics.rs`.)
#[test]
fn a_steep_curve_on_a_large_noisy_volume_stays_within_the_bound() {
    let mut rng = Rng(0x0DDB_1A5E_5BAD_5EED);
    let dims = [256, 256, 128];
    let vol = Densities {
        dims,
        data: (0..dims.iter().product::<usize>())
            .map(|_| ((rng.next() * 4095.0).round() / 4095.0) as f32)
            .collect(),
    };
    let tf = TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::constant(0.7),
            Curve::constant(0.5),
            Curve::new(vec![(0.5, 0.0), (0.5 + 1e-4, 0.5), (0.9, 0.3)]).unwrap(),
        ],
    };
    let camera = Camera {
        azimuth: 30.0,
        elevation: 20.0,
        width: 48,
        height: 48,
        ..Camera::default()
    };
    let mut worst = (0.0f64, 0.0f64);
    let mut orders = Vec::new();
    for dir in [DVec3::new(-0.4, 0.6, 1.0), DVec3::new(0.3, -0.5, -1.0)] {
        let light = Light {
            dir: LightDir::Camera(dir),
            ..Light::default()
        };
        let plan = Plan::new(
            &camera,
            light.world_dir(&camera),
            [1.0, 1.0, 0.5],
            dims,
            200,
            96,
        );
        orders.push(plan.front_to_back);
        let shading = Shading::from(&light);
        let want = reference::render(&plan, &vol, &tf, shading);
        for simd in kernel_levels() {
            let opts = Options {
                simd,
                ..Options::default()
            };
            let got = render_with_levels(&plan, &vol, &tf, shading, opts, 4095.0);
            let (max, mean) = diffs(&got, want.iter().copied());
            assert!(
                max <= MAX_BOUND && mean <= MEAN_BOUND,
                "{simd:?}, front to back {}: max abs {max:e}, mean abs {mean:e}",
                plan.front_to_back
            );
            worst = (worst.0.max(max), worst.1.max(mean));
        }
    }
    eprintln!(
        "steep curve, 256 x 256 x 128 noise: worst max abs {:e}, worst mean abs {:e}",
        worst.0, worst.1
    );
    assert_eq!(orders, [true, false], "both eye orders");
}

#[test]
fn skipping_and_termination_stay_within_the_bound_of_the_reference() {
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let (mut skipped, mut stopped) = (0, 0);
    let mut worst = (0.0f64, 0.0f64);
    for case in 0..16 {
        let dims = [rng.int(10, 24), rng.int(10, 24), rng.int(10, 24)];
        // A few dense blobs in empty space, so bricks empty out and rays
        // saturate.
        let blobs: Vec<([f64; 3], f64)> = (0..3)
            .map(|_| ([rng.next(), rng.next(), rng.next()], rng.range(0.1, 0.3)))
            .collect();
        let mut data = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let u = [i, j, k]
                        .iter()
                        .zip(dims)
                        .map(|(&v, n)| (v as f64 + 0.5) / n as f64)
                        .collect::<Vec<_>>();
                    let mut d: f64 = 0.0;
                    for (c, r) in &blobs {
                        let r2: f64 = (0..3).map(|a| (u[a] - c[a]).powi(2)).sum();
                        if r2 < r * r {
                            d = d.max(1.0 - r2.sqrt() / r + 0.2 * rng.next());
                        }
                    }
                    data.push(d.min(1.0) as f32);
                }
            }
        }
        let vol = Densities { dims, data };
        let t0 = rng.range(0.05, 0.3);
        let tf = TransferFunction {
            curves: [
                random_curve(&mut rng, 1.0),
                random_curve(&mut rng, 1.0),
                random_curve(&mut rng, 1.0),
                Curve::new(vec![(t0, 0.0), (t0 + 0.1, rng.range(0.5, 1.0))]).unwrap(),
            ],
        };
        let camera = Camera {
            azimuth: rng.range(0.0, 360.0),
            elevation: rng.range(-60.0, 60.0),
            width: rng.int(20, 40),
            height: rng.int(20, 40),
            ..Camera::default()
        };
        let dir = light_dir(&mut rng, case);
        let light = Light {
            dir: LightDir::Camera(dir),
            ambient: rng.range(0.0, 0.5),
            diffuse: rng.range(0.5, 1.5),
            scattering: 0.0,
        };
        let plan = Plan::new(
            &camera,
            light.world_dir(&camera),
            [1.0, 0.9, 0.8],
            dims,
            rng.int(20, 90),
            rng.int(16, 48),
        );
        let shading = Shading::from(&light);
        let want = reference::render(&plan, &vol, &tf, shading);
        let got = render_with(&plan, &vol, &tf, shading, Options::default());
        let (max, mean) = diffs(&got, want.iter().copied());
        assert!(
            max <= MAX_BOUND && mean <= MEAN_BOUND,
            "case {case}: max abs {max:e}, mean abs {mean:e}"
        );
        worst = (worst.0.max(max), worst.1.max(mean));
        // Count what the options saved, so the test is not vacuous.
        let minmax = MinMax::new(&Field::whole(&vol));
        let count = |opts| {
            render_pass(
                &plan,
                Field::whole(&vol).with_minmax(&minmax),
                &tf,
                &Region::whole(),
                shading,
                LightBuffer::ones(plan.light.res),
                opts,
            )
            .1
            .samples
        };
        let exact = count(Options::EXACT);
        let skip = count(Options {
            skip_empty: true,
            terminate: false,
            simd: Simd::Avx512,
        });
        let both = count(Options::default());
        if skip < exact {
            skipped += 1;
        }
        if both < skip {
            stopped += 1;
        }
    }
    eprintln!(
        "{}: worst max abs {:e}, worst mean abs {:e}",
        Simd::Avx512.available().name(),
        worst.0,
        worst.1
    );
    assert!(
        skipped >= 12,
        "empty-space skipping saved work in only {skipped} of 16 cases"
    );
    assert!(
        stopped >= 4,
        "termination saved work in only {stopped} of 16 cases"
    );
}

/// The vector kernels this CPU runs (none elsewhere: then the SIMD tests
/// compare nothing, and say so).
fn vector_levels() -> Vec<Simd> {
    let levels: Vec<Simd> = [Simd::Avx2, Simd::Avx512]
        .into_iter()
        .filter(|&l| l.available() == l)
        .collect();
    if levels.is_empty() {
        eprintln!("this CPU runs no vector kernels: nothing to compare");
    }
    levels
}

#[test]
fn simd_light_pass_equals_the_scalar_one() {
    let mut rng = Rng(0x5DEE_CE66_D1CE_4E5B);
    // (vector vs one lane, one lane vs f64 loops)
    let mut worst = (0.0f64, 0.0f64);
    for case in 0..12 {
        let dims = [rng.int(5, 30), rng.int(5, 30), rng.int(5, 30)];
        let n = dims[0] * dims[1] * dims[2];
        // Half the cases sparse (empty bricks), half dense noise.
        let data = (0..n)
            .map(|i| {
                let v = rng.next() as f32;
                if case % 2 == 0 && (i / 97) % 3 != 0 {
                    0.0
                } else {
                    v
                }
            })
            .collect();
        let vol = Densities { dims, data };
        let tf = TransferFunction {
            curves: [
                Curve::constant(1.0),
                Curve::constant(1.0),
                Curve::constant(1.0),
                random_curve_of(&mut rng, 0.8, if case % 4 == 3 { 40 } else { 5 }),
            ],
        };
        let camera = Camera {
            azimuth: rng.range(0.0, 360.0),
            elevation: rng.range(-60.0, 60.0),
            ..Camera::default()
        };
        let l = DVec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let plan = Plan::new(
            &camera,
            l,
            [1.0, 0.8, 0.9],
            dims,
            rng.int(10, 80),
            rng.int(8, 70),
        );
        let minmax = MinMax::new(&Field::whole(&vol));
        let bricks = Bricks::new(&Field::whole(&vol), None);
        // Bricked copy or rows (the AVX-512 sampler reads either); every
        // sixth case the bricked copy without the skipping grid, so that
        // the kernels take the brick grid from the copy itself.
        let field = |bricked: bool| {
            let f = Field::whole(&vol);
            let f = if case % 6 == 5 {
                f
            } else {
                f.with_minmax(&minmax)
            };
            if bricked {
                f.with_bricks(&bricks)
            } else {
                f
            }
        };
        let run = |simd: Simd| {
            light_pass(
                &plan,
                field(case % 3 != 0),
                &tf,
                &Region::whole(),
                Shading::default(),
                Options {
                    simd,
                    ..Options::default()
                },
            )
        };
        // Each vector kernel against the one-lane loop of the same kernel
        // (`Portable`: the same operations, unfused multiply-adds), and
        // against the plain `f64` loops it replaces.
        let (b, sb) = run(Simd::Portable);
        let (f, _) = run(Simd::Scalar);
        let diff = |a: &LightBuffer, b: &LightBuffer| {
            a.t.iter()
                .zip(&b.t)
                .map(|(x, y)| (x - y).abs() as f64)
                .fold(0.0, f64::max)
        };
        let plain = diff(&b, &f);
        assert!(plain < 1e-4, "case {case}: portable vs f64 loops {plain:e}");
        worst.1 = worst.1.max(plain);
        for level in vector_levels() {
            let (a, sa) = run(level);
            assert_eq!(sa.samples, sb.samples, "case {case}, {level:?}: samples");
            let max = diff(&a, &b);
            worst.0 = worst.0.max(max);
            assert!(max < 1e-5, "case {case}, {level:?}: max difference {max:e}");
            assert!(
                a.t.iter().any(|&t| t < 0.9),
                "case {case}: the light must be attenuated"
            );
        }
    }
    eprintln!(
        "light pass: worst max abs, vector ({:?}) vs one lane {:e}, one lane vs f64 loops {:e}",
        vector_levels(),
        worst.0,
        worst.1
    );
}

#[test]
fn simd_eye_pass_equals_the_scalar_one() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    // (vector vs one lane, one lane vs f64 loops)
    let mut worst = (0.0f64, 0.0f64);
    for case in 0..12 {
        let dims = [rng.int(5, 24), rng.int(5, 24), rng.int(5, 24)];
        let n = dims[0] * dims[1] * dims[2];
        let data = (0..n)
            .map(|i| {
                if case % 2 == 0 && (i / 61) % 3 == 0 {
                    0.0
                } else {
                    rng.next() as f32
                }
            })
            .collect();
        let mut vol = Densities { dims, data };
        // Half the cases in u16 bricks, as multiples of 1/256: exact in the
        // f32 densities the plain loops read, so that the kernels'
        // arithmetic is compared rather than the rounding of q/255 to f32
        // (up to 3e-8 in a density, which steep curves magnify).
        if case % 4 >= 2 {
            quantised_to(&mut vol, 256.0);
        }
        // Every third case with more than 32 segments (the kernels' table
        // gathers instead of their in-register lookups).
        let most = if case % 3 == 2 { 14 } else { 5 };
        // Every fourth case nearly opaque, so that pixels stop part-way
        // through a block of slices.
        let opaque = case % 4 == 1;
        let tf = TransferFunction {
            curves: [
                random_curve_of(&mut rng, 1.0, most),
                random_curve_of(&mut rng, 1.0, most),
                random_curve_of(&mut rng, 1.0, most),
                if opaque {
                    Curve::constant(0.9)
                } else {
                    random_curve_of(&mut rng, 0.7, most)
                },
            ],
        };
        let camera = Camera {
            azimuth: rng.range(0.0, 360.0),
            elevation: rng.range(-60.0, 60.0),
            width: rng.int(17, 41),
            height: rng.int(17, 41),
            ..Camera::default()
        };
        let dir = light_dir(&mut rng, case);
        let light = Light {
            dir: LightDir::Camera(dir),
            ambient: rng.range(0.0, 0.4),
            diffuse: rng.range(0.5, 1.2),
            scattering: 0.0,
        };
        let plan = Plan::new(
            &camera,
            light.world_dir(&camera),
            [1.0, 0.7, 0.9],
            dims,
            rng.int(10, 70),
            rng.int(8, 50),
        );
        let shading = Shading::from(&light);
        // The same arithmetic without termination; with it, where rounding
        // moves a pixel's alpha across the stopping threshold the two stop
        // a slice apart, which changes the pixel by less than EYE_EPSILON.
        // Each vector kernel against the one-lane loop of the same kernel
        // (`Portable`), and that against the plain `f64` loops it replaces
        // (within the design's bound: `f32` densities, curves, light).
        for (terminate, bound) in [(false, 1e-5), (true, 1e-5 + EYE_EPSILON)] {
            let opts = |simd| Options {
                simd,
                terminate,
                ..Options::default()
            };
            let run = |o| render_with_levels(&plan, &vol, &tf, shading, o, 256.0);
            let b = run(opts(Simd::Portable));
            let f = run(opts(Simd::Scalar));
            let plain = max_diff(&b, f.pixels.iter().map(|p| p.map(f64::from)));
            assert!(
                plain <= MAX_BOUND,
                "case {case}: portable vs f64 loops {plain:e}"
            );
            worst.1 = worst.1.max(plain);
            for level in vector_levels() {
                let a = run(opts(level));
                let max = max_diff(&a, b.pixels.iter().map(|p| p.map(f64::from)));
                worst.0 = worst.0.max(max);
                assert!(
                    max < bound,
                    "case {case}, {level:?}, termination {terminate}: max difference {max:e}"
                );
                assert!(
                    a.pixels.iter().any(|p| p[3] > 0.05),
                    "case {case}: nothing drawn"
                );
                if opaque && terminate && plan.front_to_back {
                    assert!(
                        a.pixels.iter().any(|p| p[3] > 0.9999),
                        "case {case}: no pixel reached the stopping threshold"
                    );
                }
            }
        }
    }
    eprintln!(
        "eye pass: worst max abs, vector ({:?}) vs one lane {:e}, one lane vs f64 loops {:e}",
        vector_levels(),
        worst.0,
        worst.1
    );
}

/// The public passes are safe functions, so densities outside `[0, 1]` (a
/// caller's own `Densities`; `tvr` always normalises) must not send the
/// vector kernels' table lookups out of bounds: they give the reference's
/// picture, which evaluates the curves clamped to their end points.
#[test]
fn densities_outside_0_1_give_the_reference_picture() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let dims = [14, 11, 9];
    let n = dims[0] * dims[1] * dims[2];
    let vol = Densities {
        dims,
        data: (0..n).map(|_| rng.range(-0.75, 1.75) as f32).collect(),
    };
    assert!(vol.data.iter().any(|&d| d < -0.5) && vol.data.iter().any(|&d| d > 1.5));
    let tf = TransferFunction {
        curves: [
            random_curve(&mut rng, 1.0),
            random_curve(&mut rng, 1.0),
            random_curve(&mut rng, 1.0),
            Curve::new(vec![(0.1, 0.4), (0.6, 0.05), (0.9, 0.3)]).unwrap(),
        ],
    };
    let camera = Camera {
        azimuth: 25.0,
        elevation: 30.0,
        width: 24,
        height: 20,
        ..Default::default()
    };
    let light = Light::default();
    let plan = Plan::new(&camera, light.world_dir(&camera), [1.0; 3], dims, 30, 24);
    let shading = Shading::from(&light);
    let want = reference::render(&plan, &vol, &tf, shading);
    assert!(want.iter().any(|w| w[3] > 0.1), "a vacuous comparison");
    for opts in [Options::EXACT, Options::default()] {
        let got = render_with(&plan, &vol, &tf, shading, opts);
        let (max, mean) = diffs(&got, want.iter().copied());
        assert!(
            max <= MAX_BOUND && mean <= MEAN_BOUND,
            "{opts:?}: max abs {max:e}, mean abs {mean:e}"
        );
    }
}
