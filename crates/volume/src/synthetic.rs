//! The synthetic volume: a deterministic procedural field made in code —
//! a Kniss-style value-noise cloud fading out in a sphere around a dense
//! tilted torus — at any resolution. It is the demo's volume (128³) and the
//! stand-in for sizes the project has no real data of (`synthetic:WxHxD`,
//! e.g. the seed's beetle, `synthetic:416x416x247`).
//!
//! Voxel `(i, j, k)` of a `W × H × D` grid holds `round(255·ρ(p))`, stored
//! as unsigned 8-bit, with `p = 2·((i, j, k) + ½)/(W, H, D) − 1` and `ρ` the
//! maximum of the torus profile and the cloud (see [`density`]'s code).
//! The hash, noise and constants are fixed, so every machine makes the same
//! voxels.

use crate::{FileError, Result, Samples, Volume};
use rayon::prelude::*;
use std::path::Path;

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

/// Density (0..1) of the synthetic volume at `p ∈ [−1, 1]³`.
fn density(p: [f64; 3]) -> f64 {
    // A torus in the xz plane, tilted a little about x.
    let (y, z) = (p[1] * 0.94 - p[2] * 0.34, p[1] * 0.34 + p[2] * 0.94);
    let a = (p[0] * p[0] + z * z).sqrt() - 0.45;
    // `hypot` (a fifth of the generator's time in glibc) only near the
    // tube: elsewhere `√(a² + y²)`, within a few ulps of it, is clearly past
    // 0.17, where the torus is exactly 0 either way.
    let near = (a * a + y * y).sqrt() < 0.1701;
    let torus = if near {
        let ring = a.hypot(y);
        (1.0 - ((ring - 0.14) / 0.03).clamp(0.0, 1.0)) * 0.92
    } else {
        0.0
    };
    // A noise cloud, fading out toward a sphere of radius 0.9.
    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let fall = (1.0 - r / 0.9).clamp(0.0, 1.0);
    // The cloud is at most `√fall · 0.6` (its noise term is clamped to
    // [0, 1], and rounding is monotone): where the torus reaches that (all
    // voxels outside the sphere, 62 % of a cube) the noise cannot win, and
    // is not evaluated. The same voxels, about 2.5 times sooner.
    if torus >= fall.sqrt() * 0.6 {
        return torus;
    }
    let cloud = (fbm(p.map(|c| c * 3.0 + 10.0)) * 1.6 - 0.45).clamp(0.0, 1.0) * fall.sqrt() * 0.6;
    torus.max(cloud)
}

/// The synthetic volume of `dims` voxels (unsigned 8-bit, spacing 1).
pub fn synthetic(dims: [usize; 3], name: &Path) -> Result<Volume> {
    let samples = synthetic_box(dims, [0; 3], dims, name)?;
    Volume::from_samples(dims, [1.0; 3], samples, name)
}

/// The `size` voxels from `lo` on of the synthetic volume of `dims` voxels
/// (the box must lie inside the dims).
pub(crate) fn synthetic_box(
    dims: [usize; 3],
    lo: [usize; 3],
    size: [usize; 3],
    name: &Path,
) -> Result<Samples> {
    crate::voxel_count(dims, name)?;
    let n = crate::voxel_count(size, name)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| FileError::new(name, format!("cannot allocate {n} voxels")))?;
    v.resize(n, 0u8);
    let [w, h, d] = dims;
    // One z-slice a task on all cores (512×512×1877 took over a minute
    // on one): each voxel is a pure function of its index.
    let slice = (size[0] * size[1]).max(1);
    v.par_chunks_mut(slice).enumerate().for_each(|(dk, out)| {
        let k = lo[2] + dk;
        let mut at = 0;
        for j in lo[1]..lo[1] + size[1] {
            for i in lo[0]..lo[0] + size[0] {
                let p =
                    [(i, w), (j, h), (k, d)].map(|(c, n)| (c as f64 + 0.5) / n as f64 * 2.0 - 1.0);
                out[at] = (255.0 * density(p)).round() as u8;
                at += 1;
            }
        }
    });
    Ok(Samples::U8(v))
}

/// Parses `synthetic:WxHxD` into dims.
pub fn parse_name(path: &Path) -> Option<Result<[usize; 3]>> {
    let s = path.to_str()?.strip_prefix("synthetic:")?;
    let dims: Vec<usize> = s.split('x').filter_map(|t| t.parse().ok()).collect();
    Some(match dims[..] {
        [a, b, c] if a > 0 && b > 0 && c > 0 => Ok([a, b, c]),
        _ => Err(FileError::new(
            path,
            "a synthetic volume is named synthetic:WxHxD, e.g. synthetic:416x416x247",
        )),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torus_core_is_dense_and_corners_empty() {
        // On the torus's core circle (radius 0.45 in its tilted plane) the
        // profile is 0.92; outside the cloud's sphere nothing remains.
        let on_ring = [0.45, 0.0, 0.0];
        assert!((density(on_ring) - 0.92).abs() < 1e-12);
        assert_eq!(density([0.95, 0.95, 0.95]), 0.0);
        let v = synthetic([16, 12, 8], Path::new("s")).unwrap();
        assert_eq!(v.dims, [16, 12, 8]);
        assert_eq!(v.samples.get(0), 0.0);
        let again = synthetic([16, 12, 8], Path::new("s")).unwrap();
        assert_eq!(v.samples, again.samples);
    }

    /// [`density`] as first written, without its two shortcuts (the noise
    /// skipped where it cannot win, `hypot` only near the tube).
    fn density_in_full(p: [f64; 3]) -> f64 {
        let (y, z) = (p[1] * 0.94 - p[2] * 0.34, p[1] * 0.34 + p[2] * 0.94);
        let ring = ((p[0] * p[0] + z * z).sqrt() - 0.45).hypot(y);
        let torus = (1.0 - ((ring - 0.14) / 0.03).clamp(0.0, 1.0)) * 0.92;
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let fall = (1.0 - r / 0.9).clamp(0.0, 1.0);
        let cloud =
            (fbm(p.map(|c| c * 3.0 + 10.0)) * 1.6 - 0.45).clamp(0.0, 1.0) * fall.sqrt() * 0.6;
        torus.max(cloud)
    }

    /// The shortcuts change no voxel: every voxel of a 96³ grid and
    /// 200 000 random points, the tube's edge and the sphere's included.
    #[test]
    fn shortcuts_give_the_same_densities() {
        let n = 96;
        let c = |i: usize| (i as f64 + 0.5) / n as f64 * 2.0 - 1.0;
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = [c(i), c(j), c(k)];
                    assert_eq!(density(p).to_bits(), density_in_full(p).to_bits(), "{p:?}");
                }
            }
        }
        let mut h = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200_000 {
            let p = [next(), next(), next()];
            assert_eq!(density(p).to_bits(), density_in_full(p).to_bits(), "{p:?}");
        }
    }

    #[test]
    fn names_parse() {
        let p = Path::new("synthetic:416x416x247");
        assert_eq!(parse_name(p).unwrap().unwrap(), [416, 416, 247]);
        assert!(parse_name(Path::new("synthetic:4x4")).unwrap().is_err());
        assert!(parse_name(Path::new("x.nrrd")).is_none());
    }
}
