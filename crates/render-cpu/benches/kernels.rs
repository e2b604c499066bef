//! The renderer's hot kernels: `cargo bench -p tvr-render-cpu`.

use divan::{black_box, Bencher};
use tvr_render_cpu::{
    light_pass, render_pass, Classifier, Field, LightBuffer, MinMax, Options, Region, Shading,
};
use tvr_scene::{Camera, Light};
use tvr_slicing::Plan;
use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::Densities;

fn main() {
    divan::main();
}

/// A 64³ blob (dense centre, empty corners).
fn blob() -> Densities {
    let n = 64usize;
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let p = [i, j, k].map(|v| (v as f64 + 0.5) / n as f64 - 0.5);
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                data.push((1.0 - r / 0.45).clamp(0.0, 1.0) as f32);
            }
        }
    }
    Densities { dims: [n; 3], data }
}

fn tf() -> TransferFunction {
    TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::new(vec![(0.0, 0.5), (1.0, 0.9)]).unwrap(),
            Curve::new(vec![(0.0, 0.9), (1.0, 0.4)]).unwrap(),
            Curve::new(vec![(0.1, 0.0), (0.5, 0.05), (1.0, 0.3)]).unwrap(),
        ],
    }
}

fn plan() -> Plan {
    let camera = Camera {
        azimuth: 30.0,
        elevation: 20.0,
        width: 128,
        height: 128,
        ..Camera::default()
    };
    Plan::new(
        &camera,
        Light::default().world_dir(&camera),
        [1.0; 3],
        [64; 3],
        128,
        128,
    )
}

#[divan::bench]
fn trilinear_1k_samples(b: Bencher) {
    let d = blob();
    let f = Field::whole(&d);
    b.bench(|| {
        let mut s = 0.0;
        for i in 0..1000 {
            let t = i as f64 * 0.061;
            s += f.sample_voxel([3.0 + t, 5.0 + 0.5 * t, 7.0 + 0.3 * t]);
        }
        black_box(s)
    });
}

#[divan::bench]
fn classify_1k_samples(b: Bencher) {
    let c = Classifier::new(&tf());
    b.bench(|| {
        let mut s = 0.0;
        for i in 0..1000 {
            s += c.rgba(black_box(i as f64 / 1000.0))[3];
        }
        black_box(s)
    });
}

/// With skipping and termination (`true`) or every sample (`false`).
fn options(skip: bool) -> Options {
    if skip {
        Options::default()
    } else {
        Options::EXACT
    }
}

#[divan::bench(args = [false, true])]
fn light_pass_64cube(b: Bencher, skip: bool) {
    let (d, tf, plan) = (blob(), tf(), plan());
    let m = MinMax::new(&Field::whole(&d));
    let opts = options(skip);
    b.bench(|| {
        light_pass(
            &plan,
            Field::whole(&d).with_minmax(&m),
            &tf,
            &Region::whole(),
            Shading::default(),
            opts,
        )
    });
}

#[divan::bench(args = [false, true])]
fn render_pass_64cube_128px(b: Bencher, skip: bool) {
    let (d, tf, plan) = (blob(), tf(), plan());
    let m = MinMax::new(&Field::whole(&d));
    let opts = options(skip);
    b.bench(|| {
        render_pass(
            &plan,
            Field::whole(&d).with_minmax(&m),
            &tf,
            &Region::whole(),
            Shading::default(),
            LightBuffer::ones(plan.light.res),
            opts,
        )
    });
}

/// The forward-scattering blur of a 512² light buffer at σ = 6.7 texels
/// (the CT head's at `--scattering 0.3`: 43 taps), all threads.
#[divan::bench]
fn scattering_blur_512(b: Bencher) {
    let res = 512;
    let t: Vec<f32> = (0..res * res)
        .map(|i| {
            (((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64)
                as f32
        })
        .collect();
    let mut light = LightBuffer { res, t };
    b.bench_local(|| {
        light.blur(6.7);
        black_box(&light.t);
    });
}
