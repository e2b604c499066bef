//! Trilinear sampling of a density grid (a whole volume or a brick with its
//! ghost voxels) at texture coordinates of the whole volume, and the
//! min/max grid over bricks of voxels that empty-space skipping tests.

use rayon::prelude::*;
use tvr_volume::Densities;

/// Edge of a skipping brick, in voxels.
pub const BRICK: usize = 8;

/// Bricks along each axis of a field of `dims` voxels: the one grid that
/// the skipping grid ([`MinMax`]), the bricked copy ([`Bricks`]) and the
/// kernels' brick indices all use.
pub fn brick_grid(dims: [usize; 3]) -> [usize; 3] {
    dims.map(|v| v.div_ceil(BRICK))
}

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

    /// The bricked copy as the AVX-512 sampler reads it ([`Bricks::views`];
    /// both slices empty without one).
    pub fn brick_views(&self) -> (&'a [f32], &'a [u16], f64) {
        self.bricks.map_or((&[], &[], 1.0), |b| b.views())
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
            // first so the conversion is a plain one; `max`/`min` (not
            // `clamp`) also turn a NaN into 0, so no input can reach the
            // conversion out of range.
            let shifted = (x[a] + 1.0).max(0.0).min(self.global[a] as f64);
            // SAFETY: `shifted` is within [0, n] (never NaN), so it fits.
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
///
/// Where every density is `q/levels` for an integer `q` (the normalised
/// values of 8- and 16-bit data) the bricks hold `q` as `u16`: a quarter
/// of the bytes of `f32` bricks, so a slice's voxels stay in cache, and the
/// sampler's density is `trilinear(q)/levels`, the same as from the `f32`
/// densities up to their rounding (a few 1e-8).
#[derive(Debug, Clone, PartialEq)]
pub struct Bricks {
    /// Bricks along each axis.
    pub bricks: [usize; 3],
    /// `APRON³` voxels per brick, bricks x fastest.
    pub data: BrickData,
}

/// The voxels of [`Bricks`].
#[derive(Debug, Clone, PartialEq)]
pub enum BrickData {
    /// The densities.
    F32(Vec<f32>),
    /// `q` with density `q/levels`.
    U16 {
        /// The integers.
        q: Vec<u16>,
        /// Their denominator.
        levels: f64,
    },
}

impl Bricks {
    /// The bricked copy of a field's held voxels: as `u16` numerators of
    /// `levels` where that reproduces every density exactly (pass the
    /// integer width of the normalisation range, if it has one), else as
    /// `f32`.
    pub fn new(field: &Field<'_>, levels: Option<f64>) -> Bricks {
        let n = field.dims;
        let bricks = brick_grid(n);
        let numerator = |d: f32, levels: f64| -> Option<u16> {
            let q = (d as f64 * levels).round();
            (q <= u16::MAX as f64 && ((q * (1.0 / levels)) as f32) == d).then_some(q as u16)
        };
        let levels = levels.filter(|&l| {
            l >= 1.0
                && l <= u16::MAX as f64
                && l.fract() == 0.0
                && field.data.par_iter().all(|&d| numerator(d, l).is_some())
        });
        let data = match levels {
            Some(levels) => BrickData::U16 {
                q: brick_copy(field, bricks, |d| numerator(d, levels).unwrap_or(0)),
                levels,
            },
            None => BrickData::F32(brick_copy(field, bricks, |d| d)),
        };
        Bricks { bricks, data }
    }
}

/// How a bricked copy holds its voxels: what the passes' samplers read,
/// and so what the sampling ceiling must read to be quoted against them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Voxels {
    /// `u16` numerators of a common denominator (8- and 16-bit data over
    /// an integer range).
    U16,
    /// `f32` densities (float data, or a range that is not an integer).
    F32,
}

impl Voxels {
    /// Its name in `tvr bench`'s output: `u16` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            Voxels::U16 => "u16",
            Voxels::F32 => "f32",
        }
    }
}

impl Bricks {
    /// Which voxels this copy holds.
    pub fn voxels(&self) -> Voxels {
        match self.data {
            BrickData::F32(_) => Voxels::F32,
            BrickData::U16 { .. } => Voxels::U16,
        }
    }

    /// The voxels as the AVX-512 sampler reads them: `f32` densities, or
    /// `u16` numerators and `1/levels` (the other slice empty).
    pub fn views(&self) -> (&[f32], &[u16], f64) {
        match &self.data {
            BrickData::F32(d) => (d, &[], 1.0),
            BrickData::U16 { q, levels } => (&[], q, 1.0 / levels),
        }
    }
}

/// A field's held voxels brick by brick, each through `f`.
fn brick_copy<T: Copy + Default + Send>(
    field: &Field<'_>,
    bricks: [usize; 3],
    f: impl Fn(f32) -> T + Sync,
) -> Vec<T> {
    let n = field.dims;
    let per = APRON * APRON * APRON;
    let mut data = vec![T::default(); bricks.iter().product::<usize>() * per];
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
                            brick[lx + APRON * (ly + APRON * lz)] = f(field.data[row + x]);
                        }
                    }
                }
            }
        });
    data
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
        let bricks = brick_grid(n);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bricks_hold_u16_only_where_exact() {
        let dims = [11, 7, 9];
        let n: usize = dims.iter().product();
        let f32s: Vec<f32> = (0..n).map(|i| ((i * 37) % 101) as f32 / 101.0).collect();
        let q8: Vec<f32> = (0..n)
            .map(|i| (((i * 37) % 256) as f64 * (1.0 / 255.0)) as f32)
            .collect();
        let field = |data: &[f32]| -> Bricks {
            let d = Densities {
                dims,
                data: data.to_vec(),
            };
            Bricks::new(&Field::whole(&d), Some(255.0))
        };
        assert!(matches!(field(&f32s).data, BrickData::F32(_)));
        let b = field(&q8);
        let BrickData::U16 { q, levels } = &b.data else {
            panic!("8-bit values give u16 bricks");
        };
        assert_eq!(*levels, 255.0);
        // Every stored voxel, apron included, is the (clamped) voxel it
        // stands for.
        for bz in 0..b.bricks[2] {
            for by in 0..b.bricks[1] {
                for bx in 0..b.bricks[0] {
                    let brick = bx + b.bricks[0] * (by + b.bricks[1] * bz);
                    for l in 0..APRON * APRON * APRON {
                        let (lx, ly, lz) = (l % APRON, l / APRON % APRON, l / (APRON * APRON));
                        let x = (bx * BRICK + lx).min(dims[0] - 1);
                        let y = (by * BRICK + ly).min(dims[1] - 1);
                        let z = (bz * BRICK + lz).min(dims[2] - 1);
                        let want = q8[x + dims[0] * (y + dims[1] * z)];
                        let got = q[brick * APRON * APRON * APRON + l] as f64 / levels;
                        assert_eq!(got as f32, want);
                    }
                }
            }
        }
    }
}
