//! The demo's embedded default: a procedural volume made in code — a
//! Kniss-style noise cloud around a dense torus — with built-in curves, so
//! `tvr demo` needs no files at all.

use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::{Samples, Volume};

/// Edge length of the demo volume in voxels.
pub const DEMO_SIZE: usize = 128;

/// Lattice hash to `[0, 1)`, deterministic across machines.
fn hash(i: i64, j: i64, k: i64, seed: u64) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ seed;
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise at `p` (lattice spacing 1), in `[0, 1]`.
fn value_noise(p: [f64; 3], seed: u64) -> f64 {
    let fl = p.map(f64::floor);
    let f = [p[0] - fl[0], p[1] - fl[1], p[2] - fl[2]].map(|t| t * t * (3.0 - 2.0 * t));
    let b = fl.map(|v| v as i64);
    let mut acc = 0.0;
    for c in 0..8 {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let w: f64 = (0..3)
            .map(|a| if o[a] == 1 { f[a] } else { 1.0 - f[a] })
            .product();
        acc += w * hash(
            b[0] + o[0] as i64,
            b[1] + o[1] as i64,
            b[2] + o[2] as i64,
            seed,
        );
    }
    acc
}

/// Fractal sum of four octaves, in `[0, 1]`.
fn fbm(p: [f64; 3]) -> f64 {
    let (mut sum, mut amp, mut freq, mut norm) = (0.0, 0.5, 1.0, 0.0);
    for o in 0..4 {
        sum += amp * value_noise(p.map(|v| v * freq), o as u64 * 7919);
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / norm
}

/// The demo volume: stored as unsigned 8-bit, so density = value / 255.
pub fn demo_volume() -> Volume {
    let n = DEMO_SIZE;
    let mut v = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let p = [i, j, k].map(|c| (c as f64 + 0.5) / n as f64 * 2.0 - 1.0);
                // A torus in the xz plane, tilted a little about x.
                let (y, z) = (p[1] * 0.94 - p[2] * 0.34, p[1] * 0.34 + p[2] * 0.94);
                let ring = ((p[0] * p[0] + z * z).sqrt() - 0.45).hypot(y);
                let torus = (1.0 - ((ring - 0.14) / 0.03).clamp(0.0, 1.0)) * 0.92;
                // A noise cloud, fading out toward a sphere of radius 0.9.
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let fall = (1.0 - r / 0.9).clamp(0.0, 1.0);
                let cloud = (fbm(p.map(|c| c * 3.0 + 10.0)) * 1.6 - 0.45).clamp(0.0, 1.0)
                    * fall.sqrt()
                    * 0.6;
                v.push((255.0 * torus.max(cloud)).round() as u8);
            }
        }
    }
    Volume::from_samples([n; 3], [1.0; 3], Samples::U8(v), "<demo volume>")
        .expect("demo dims are consistent")
}

/// Built-in curves: a bluish translucent cloud, an opaque warm torus.
pub fn demo_transfer() -> TransferFunction {
    let c = |p: &[(f64, f64)]| Curve::new(p.to_vec()).expect("valid demo curve");
    TransferFunction {
        curves: [
            c(&[(0.0, 0.55), (0.5, 0.75), (0.8, 1.0), (1.0, 1.0)]),
            c(&[(0.0, 0.7), (0.5, 0.8), (0.8, 0.55), (1.0, 0.5)]),
            c(&[(0.0, 1.0), (0.5, 0.95), (0.8, 0.25), (1.0, 0.2)]),
            c(&[
                (0.0, 0.0),
                (0.06, 0.0),
                (0.3, 0.025),
                (0.6, 0.05),
                (0.8, 0.5),
                (1.0, 0.6),
            ]),
        ],
    }
}
