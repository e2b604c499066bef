//! Trilinear sampling of a density grid (a whole volume or a brick with its
//! ghost voxels) at texture coordinates of the whole volume, and the
//! min/max grid over bricks of voxels that empty-space skipping tests.

use rayon::prelude::*;
use tvr_volume::Densities;

/// Edge of a skipping brick, in voxels.
pub const BRICK: usize = 8;

/// Densities of voxels `origin .. origin + dims` of a `global`-sized grid.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// The held densities, `i` fastest.
    pub data: &'a [f32],
    /// Held voxels along each axis.
    pub dims: [usize; 3],
    /// Global index of the first held voxel.
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub global: [usize; 3],
    /// Min/max per brick, for empty-space skipping (`None`: no skipping).
    pub minmax: Option<&'a MinMax>,
    /// The same densities in bricks, for the AVX-512 sampler (`None`: it
    /// reads the rows above).
    pub bricks: Option<&'a Bricks>,
}

impl<'a> Field<'a> {
    /// The whole volume.
    pub fn whole(d: &'a Densities) -> Field<'a> {
        Field {
            data: &d.data,
            dims: d.dims,
            origin: [0; 3],
            global: d.dims,
            minmax: None,
            bricks: None,
        }
    }

    /// The same field with its bricked copy for the AVX-512 sampler.
    pub fn with_bricks(self, b: &'a Bricks) -> Field<'a> {
        Field {
            bricks: Some(b),
            ..self
        }
    }

    /// The same field with a min/max grid for empty-space skipping.
    pub fn with_minmax(self, m: &'a MinMax) -> Field<'a> {
        Field {
            minmax: Some(m),
            ..self
        }
    }

    /// Trilinear, clamp-to-edge sample at continuous voxel index `x = u·n − ½`
    /// (voxel centres sit at `(i + ½)/n`), which must lie in `[−1, n]` per
    /// axis (any owned sample does).
    #[inline(always)]
    pub fn sample_voxel(&self, x: [f64; 3]) -> f64 {
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        let mut base = 0usize;
        let mut step = [0usize; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            // floor(x) for x ≥ −1: truncation after a shift by one. Clamp
            // first so the conversion is a plain one (x is finite: owned
            // samples lie within [−½, n − ½]).
            let shifted = (x[a] + 1.0).clamp(0.0, self.global[a] as f64);
            // SAFETY: `shifted` is finite and within [0, n], so it fits.
            let fl = unsafe { shifted.to_int_unchecked::<i64>() } - 1;
            f[a] = x[a] - fl as f64;
            let last = self.global[a] as i64 - 1;
            let i0 = fl.max(0) as usize;
            let i1 = (fl + 1).min(last) as usize;
            base += (i0 - self.origin[a]) * stride[a];
            step[a] = (i1 - i0) * stride[a];
        }
        // One bounds check for all eight neighbours.
        let cell = &self.data[base..=base + step[0] + step[1] + step[2]];
        let (sx, sy, sz) = (step[0], step[1], step[2]);
        // SAFETY: every offset is at most sx + sy + sz, the last index of
        // `cell`, checked just above.
        let at = |o: usize| unsafe { *cell.get_unchecked(o) } as f64;
        let lerp = |a: f64, b: f64, t: f64| a + t * (b - a);
        let c00 = lerp(at(0), at(sx), f[0]);
        let c10 = lerp(at(sy), at(sx + sy), f[0]);
        let c01 = lerp(at(sz), at(sx + sz), f[0]);
        let c11 = lerp(at(sy + sz), at(sx + sy + sz), f[0]);
        lerp(lerp(c00, c10, f[1]), lerp(c01, c11, f[1]), f[2])
    }

    /// Index of the brick a sample at voxel index `x` falls in, or `None`
    /// without a min/max grid.
    #[inline(always)]
    pub fn brick_of(&self, x: [f64; 3]) -> Option<usize> {
        let m = self.minmax?;
        let mut b = [0usize; 3];
        for a in 0..3 {
            let fl = (x[a] + 1.0) as isize - 1;
            let i = fl.clamp(0, self.global[a] as isize - 1) as usize;
            b[a] = (i - m.origin[a]) / BRICK;
        }
        Some(b[0] + m.bricks[0] * (b[1] + m.bricks[1] * b[2]))
    }
}

/// Voxels along each axis of a stored brick: [`BRICK`] plus one of apron.
pub const APRON: usize = BRICK + 1;

/// The held densities again, brick by brick (the bricks of [`MinMax`]),
/// each stored as `APRON³` voxels, x fastest: its own `BRICK³` and, on the
/// upper side of each axis, the first voxels of the next bricks (clamped at
/// the held grid's end). A sample's eight neighbours then lie in one brick
/// at fixed offsets, and the samples of a slice touch a few cache lines per
/// brick instead of a few per sample, whatever the slice's orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct Bricks {
    /// Bricks along each axis.
    pub bricks: [usize; 3],
    /// `APRON³` densities per brick, bricks x fastest.
    pub data: Vec<f32>,
}

impl Bricks {
    /// The bricked copy of a field's held voxels.
    pub fn new(field: &Field<'_>) -> Bricks {
        let n = field.dims;
        let bricks = n.map(|v| v.div_ceil(BRICK));
        let per = APRON * APRON * APRON;
        let mut data = vec![0f32; bricks.iter().product::<usize>() * per];
        data.par_chunks_mut(per * bricks[0] * bricks[1])
            .enumerate()
            .for_each(|(bz, slab)| {
                for (b, brick) in slab.chunks_mut(per).enumerate() {
                    let (bx, by) = (b % bricks[0], b / bricks[0]);
                    for lz in 0..APRON {
                        let z = (bz * BRICK + lz).min(n[2] - 1);
                        for ly in 0..APRON {
                            let y = (by * BRICK + ly).min(n[1] - 1);
                            let row = n[0] * (y + n[1] * z);
                            for lx in 0..APRON {
                                let x = (bx * BRICK + lx).min(n[0] - 1);
                                brick[lx + APRON * (ly + APRON * lz)] = field.data[row + x];
                            }
                        }
                    }
                }
            });
        Bricks { bricks, data }
    }
}

/// Smallest and largest density a trilinear sample can take in each brick:
/// a sample whose lower neighbour is voxel `i` mixes voxels `i` and `i + 1`,
/// so brick `b` spans voxels `B·b … B·b + B` (one into the next brick).
#[derive(Debug, Clone, PartialEq)]
pub struct MinMax {
    /// Bricks along each axis.
    pub bricks: [usize; 3],
    /// Global index of the first voxel (the field's origin).
    pub origin: [usize; 3],
    /// `(min, max)` per brick, x fastest.
    pub range: Vec<(f32, f32)>,
}

impl MinMax {
    /// The grid over a field's voxels.
    pub fn new(field: &Field<'_>) -> MinMax {
        let n = field.dims;
        let bricks = n.map(|v| v.div_ceil(BRICK));
        let mut range = vec![(f32::INFINITY, f32::NEG_INFINITY); bricks.iter().product()];
        for bz in 0..bricks[2] {
            for by in 0..bricks[1] {
                for bx in 0..bricks[0] {
                    let span =
                        |b: usize, a: usize| (b * BRICK)..=((b * BRICK + BRICK).min(n[a] - 1));
                    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                    for k in span(bz, 2) {
                        for j in span(by, 1) {
                            let row = n[0] * (j + n[1] * k);
                            for &v in &field.data
                                [row + bx * BRICK..=row + (bx * BRICK + BRICK).min(n[0] - 1)]
                            {
                                lo = lo.min(v);
                                hi = hi.max(v);
                            }
                        }
                    }
                    range[bx + bricks[0] * (by + bricks[1] * bz)] = (lo, hi);
                }
            }
        }
        MinMax {
            bricks,
            origin: field.origin,
            range,
        }
    }
}
