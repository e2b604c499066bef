//! This machine's ceiling for the renderer's inner work: trilinear samples
//! per second from a density grid, taken the way the passes take them
//! (oblique planes of samples, one plane after another, in voxel units),
//! with the same sampler, voxels and run-time choice of instruction set:
//! the AVX-512 or else the AVX2 sampler, on a bricked copy of the voxel
//! type the scene's own copy has (16-bit numerators for the CT and MRI
//! sets, `f32` for float data; the plain loops on `f32` densities where
//! the CPU has neither). The renderer's samples per second are quoted as
//! a fraction of it.

use crate::field::{Field, Voxels};
use rayon::prelude::*;
use std::time::Instant;
use tvr_scene::DVec3;

/// The ceiling's densities are 16-bit values `q/LEVELS` (8-bit ones
/// `q/255` for `u8` voxels), held as such or as `f32`.
const LEVELS: f64 = 65535.0;

/// The denominator of the ceiling's densities for `voxels`.
fn levels_of(voxels: Voxels) -> f64 {
    match voxels {
        Voxels::U8 => 255.0,
        _ => LEVELS,
    }
}

/// Trilinear samples per second, all threads together, from an `n³` grid
/// of `voxels`, each thread taking `per_thread` samples.
pub fn trilinear_rate(n: usize, per_thread: usize, voxels: Voxels) -> f64 {
    let data = grid(n, levels_of(voxels));
    let field = plain(&data, n);
    // The passes' vector samplers read the bricked copy, as in a frame.
    let bricks = bricked(&field, voxels);
    let field = field.with_bricks(&bricks);
    let threads = rayon::current_num_threads();
    let t = Instant::now();
    let runs: Vec<(f64, usize)> = (0..threads)
        .into_par_iter()
        .map(|th| rows(n, per_thread, th, row_sampler(&field, n)))
        .collect();
    let secs = t.elapsed().as_secs_f64();
    let taken: usize = runs.iter().map(|r| r.1).sum();
    std::hint::black_box(runs);
    taken as f64 / secs
}

/// The bricked copy of `field` (densities `q/LEVELS`) that holds `voxels`.
fn bricked(field: &Field<'_>, voxels: Voxels) -> crate::field::Bricks {
    let levels = match voxels {
        Voxels::F32 => None,
        v => Some(levels_of(v)),
    };
    crate::field::Bricks::new(field, levels)
}

/// Densities `q/levels` (16-bit data, as the CT sets have, or 8-bit), on
/// an `n³` grid: a hash of the index, so no two neighbours agree.
fn grid(n: usize, levels: f64) -> Vec<f32> {
    (0..n * n * n)
        .map(|i| {
            let h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
            let q = (h % (levels as u64 + 1)) as f64;
            (q * (1.0 / levels)) as f32
        })
        .collect()
}

/// The whole `n³` grid `data` as a region's field, without bricks.
fn plain(data: &[f32], n: usize) -> Field<'_> {
    Field {
        data,
        dims: [n; 3],
        origin: [0; 3],
        global: [n; 3],
        minmax: None,
        bricks: None,
    }
}

/// The samples on oblique planes across an `n³` grid, rows of `n` samples
/// about 0.7 voxel apart, the plane moving by about a voxel each time,
/// until at least `count` are taken: `row(first, step)` takes one row
/// (voxel index of sample `i`: `first + i·step`, to be clamped to the grid)
/// and returns its sum and how many it took.
fn rows(
    n: usize,
    count: usize,
    thread: usize,
    mut row: impl FnMut(DVec3, DVec3) -> (f64, usize),
) -> (f64, usize) {
    let m = n as f64;
    let di = DVec3::new(0.61, 0.13, 0.32);
    let dj = DVec3::new(-0.12, 0.66, 0.21);
    let dk = DVec3::new(-0.3, -0.25, 0.92);
    let centre = DVec3::splat(0.5 * m - 0.5);
    let (mut sum, mut done) = (0.0, 0);
    let mut k = thread * 7;
    while done < count {
        let plane = centre + ((k % n) as f64 - 0.5 * m) * 0.5 * dk;
        for j in 0..n {
            let first = plane + (j as f64 - 0.5 * m) * 0.7 * dj - 0.35 * m * di;
            let (s, c) = row(first, 0.7 * di);
            sum += s;
            done += c;
        }
        k += 1;
    }
    (sum, done)
}

/// One row of `n` samples (`first`, `step` in voxel units) as the passes'
/// sampler takes it on `field`: the AVX-512 or AVX2 sampler where the CPU
/// has one, else the plain loop. Returns the samples' sum and how many it
/// took.
type RowSampler<'a> = Box<dyn FnMut(DVec3, DVec3) -> (f64, usize) + 'a>;

/// The [`RowSampler`] of the passes on `field`, an `n³` grid.
fn row_sampler<'a>(field: &'a Field<'a>, n: usize) -> RowSampler<'a> {
    // The passes' kernels, as they run them (the widest this CPU has).
    let global = field.global;
    let vol = crate::kernels::Volume::new(
        field.brick_views(),
        field.dims,
        field.origin,
        &[],
        [-0.5; 3],
        global.map(|g| g as f64 - 0.5),
        [true; 3],
    );
    if let Some(vol) = vol {
        let backend = crate::kernels::Backend::new(crate::Simd::Avx512);
        // SAFETY: `Volume::new` checked the view of the whole grid, which
        // the sampler owns (`[−½, n − ½]³`).
        return Box::new(move |first, step| unsafe {
            backend.sample_row(&vol, first, step, n, n as f64)
        });
    }
    Box::new(move |first, step| row_body(field, first, step, n))
}

/// A row of `n` samples by the scalar sampler.
#[inline(always)]
fn row_body(field: &Field<'_>, first: DVec3, step: DVec3, n: usize) -> (f64, usize) {
    let m = n as f64;
    let mut sum = 0.0;
    for i in 0..n {
        let v = first + i as f64 * step;
        let x = [
            v.x.clamp(-0.5, m - 0.5),
            v.y.clamp(-0.5, m - 0.5),
            v.z.clamp(-0.5, m - 0.5),
        ];
        sum += field.sample_voxel(x);
    }
    (sum, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ceiling times real trilinear samples: the sampler it runs (the
    /// vector one on the bricked copy, 16-bit or `f32`, where the CPU has
    /// one) sums each row as the scalar sampler does on the plain `f32`
    /// grid, sample for sample, to the copy's rounding.
    #[test]
    fn the_ceiling_takes_the_trilinear_samples_of_the_scalar_sampler() {
        for voxels in [Voxels::U8, Voxels::U16, Voxels::F32] {
            ceiling_rows_equal_the_scalar_sampler(voxels);
        }
    }

    fn ceiling_rows_equal_the_scalar_sampler(voxels: Voxels) {
        let n = 24;
        let data = grid(n, levels_of(voxels));
        let field = plain(&data, n);
        let bricks = bricked(&field, voxels);
        assert_eq!(bricks.voxels(), voxels);
        let bricked = field.with_bricks(&bricks);
        let mut fast = row_sampler(&bricked, n);
        let (mut rows_seen, mut worst) = (0, 0.0f64);
        let (sum, taken) = rows(n, 20_000, 1, |first, step| {
            let (s, c) = fast(first, step);
            let (want, c_want) = row_body(&field, first, step, n);
            assert_eq!(c, c_want, "a row of {n} takes all {n} samples");
            worst = worst.max((s - want).abs());
            rows_seen += 1;
            (s, c)
        });
        assert!(
            taken >= 20_000 && rows_seen * n == taken,
            "{taken} samples, {rows_seen} rows"
        );
        // Random densities in [0, 1]: a row's sum is about n/2, and a
        // sample read one voxel off moves it by about 0.3, far above the
        // bound below.
        assert!(
            sum > 0.4 * taken as f64 && sum < 0.6 * taken as f64,
            "mean {}",
            sum / taken as f64
        );
        assert!(
            worst < 1e-6,
            "{voxels:?}: largest difference of a row's sum: {worst:e}"
        );
    }
}
