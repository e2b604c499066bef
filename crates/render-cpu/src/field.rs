//! Trilinear sampling of a density grid (a whole volume or a brick with its
//! ghost voxels) at texture coordinates of the whole volume, and the
//! min/max grid over bricks of voxels that empty-space skipping tests.

use rayon::prelude::*;
use tvr_volume::{density_of, Densities, Quantised};

/// Edge of a skipping brick, in voxels.
pub const BRICK: usize = 8;

/// Bricks along each axis of a field of `dims` voxels: the one grid that
/// the skipping grid ([`MinMax`]), the bricked copy ([`Bricks`]) and the
/// kernels' brick indices all use.
pub fn brick_grid(dims: [usize; 3]) -> [usize; 3] {
    dims.map(|v| v.div_ceil(BRICK))
}

/// Densities of voxels `origin .. origin + dims` of a `global`-sized grid:
/// the bricked copy where it has one (the renderer's one copy of the
/// volume: `data` is then empty), else the flat `f32` densities (a
/// caller's own field).
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// The held densities, `i` fastest (empty where only `bricks` holds
    /// them).
    pub data: &'a [f32],
    /// Held voxels along each axis.
    pub dims: [usize; 3],
    /// Global index of the first held voxel.
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub global: [usize; 3],
    /// Min/max per brick, for empty-space skipping (`None`: no skipping).
    pub minmax: Option<&'a MinMax>,
    /// The same densities in bricks, which the samplers read where
    /// present (`None`: they read the rows above).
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

    /// The bricked copy as the vector samplers read it ([`Bricks::views`];
    /// every slice empty without one).
    pub fn brick_views(&self) -> BrickViews<'a> {
        self.bricks.map_or(BrickViews::default(), |b| b.views())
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
    /// axis (any owned sample does): from the bricked copy where there is
    /// one, else from the flat densities.
    #[inline(always)]
    pub fn sample_voxel(&self, x: [f64; 3]) -> f64 {
        match self.bricks {
            Some(b) => self.sample_bricks(b, x),
            None => self.sample_flat(x),
        }
    }

    /// The lower neighbour's global index along axis `a` (floor of `x`,
    /// shifted into `[−1, n − 1]`) of a sample at voxel index `x`.
    #[inline(always)]
    fn floor_index(&self, x: f64, a: usize) -> i64 {
        // floor(x) for x ≥ −1: truncation after a shift by one. Clamp
        // first so the conversion is a plain one; `max`/`min` (not
        // `clamp`) also turn a NaN into 0, so no input can reach the
        // conversion out of range.
        let shifted = (x + 1.0).max(0.0).min(self.global[a] as f64);
        // SAFETY: `shifted` is within [0, n] (never NaN), so it fits.
        unsafe { shifted.to_int_unchecked::<i64>() - 1 }
    }

    /// [`Self::sample_voxel`] from the flat densities.
    #[inline(always)]
    fn sample_flat(&self, x: [f64; 3]) -> f64 {
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        let mut base = 0usize;
        let mut step = [0usize; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            let fl = self.floor_index(x[a], a);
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
        trilinear(
            [
                [at(0), at(sx)],
                [at(sy), at(sx + sy)],
                [at(sz), at(sx + sz)],
                [at(sy + sz), at(sx + sy + sz)],
            ],
            f,
        )
    }

    /// [`Self::sample_voxel`] from the bricked copy: the lower neighbour's
    /// brick and place in it, its `+1` neighbours in the apron. Below the
    /// volume (`x < 0`) the fraction is 0, so the clamped edge voxel alone
    /// counts, as on the flat densities; above it the apron repeats the
    /// last voxel.
    #[inline(always)]
    fn sample_bricks(&self, b: &Bricks, x: [f64; 3]) -> f64 {
        if b.rows {
            return self.sample_rows(b, x);
        }
        let mut local = [0usize; 3];
        let mut brick = [0usize; 3];
        let mut f = [0f64; 3];
        for a in 0..3 {
            let fl = self.floor_index(x[a], a);
            let (h, t) = if fl < 0 {
                (0, 0.0)
            } else {
                (fl as usize - self.origin[a], x[a] - fl as f64)
            };
            brick[a] = h / BRICK;
            local[a] = h % BRICK;
            f[a] = t;
        }
        let c = brick[0] + b.bricks[0] * (brick[1] + b.bricks[1] * brick[2]);
        let base = c * APRON * APRON * APRON + local[0] + APRON * (local[1] + APRON * local[2]);
        cell(b, base, [APRON, APRON * APRON], f)
    }

    /// [`Self::sample_voxel`] from voxels kept in rows: the lower
    /// neighbour's index clamped into the grid, and at the grid's top edge
    /// the fraction 0 (clamp to edge: the neighbour past it weighs nothing).
    #[inline(always)]
    fn sample_rows(&self, b: &Bricks, x: [f64; 3]) -> f64 {
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        let mut base = 0usize;
        let mut f = [0f64; 3];
        for a in 0..3 {
            let last = self.global[a] as f64 - 1.0;
            let fl = self.floor_index(x[a].min(last), a);
            let (h, t) = if fl < 0 {
                (0, 0.0)
            } else {
                (fl as usize - self.origin[a], x[a].min(last) - fl as f64)
            };
            base += h * stride[a];
            f[a] = t;
        }
        cell(b, base, [stride[1], stride[2]], f)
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

/// The trilinear density of the cell whose lowest voxel is `base` in
/// `b`'s voxels, its `+y` and `+z` neighbours `[sy, sz]` on (`+x`: the
/// next voxel): the numerators interpolated, then scaled, as the kernels
/// do.
#[inline(always)]
fn cell(b: &Bricks, base: usize, [sy, sz]: [usize; 2], f: [f64; 3]) -> f64 {
    let c = |at: &dyn Fn(usize) -> f64| {
        trilinear(
            [
                [at(base), at(base + 1)],
                [at(base + sy), at(base + sy + 1)],
                [at(base + sz), at(base + sz + 1)],
                [at(base + sy + sz), at(base + sy + sz + 1)],
            ],
            f,
        )
    };
    match &b.data {
        BrickData::F32(d) => c(&|i| d[i] as f64),
        BrickData::U16 { q, levels } => c(&|i| q[i] as f64) * (1.0 / levels),
        BrickData::U8 { q, levels } => c(&|i| q[i] as f64) * (1.0 / levels),
    }
}

/// Trilinear interpolation of a cell's corners `c[y + 2z] = [x0, x1]` at
/// fractions `f`: `lerp` along x, then y, then z.
#[inline(always)]
fn trilinear(c: [[f64; 2]; 4], f: [f64; 3]) -> f64 {
    let lerp = |a: f64, b: f64, t: f64| a + t * (b - a);
    let x = c.map(|[a, b]| lerp(a, b, f[0]));
    lerp(lerp(x[0], x[1], f[1]), lerp(x[2], x[3], f[1]), f[2])
}

/// Voxels along each axis of a stored brick: [`BRICK`] plus one of apron.
pub const APRON: usize = BRICK + 1;

/// The held densities brick by brick (the bricks of [`MinMax`]), each
/// stored as `APRON³` voxels, x fastest: its own `BRICK³` and, on the
/// upper side of each axis, the first voxels of the next bricks (clamped at
/// the held grid's end). A sample's eight neighbours then lie in one brick
/// at fixed offsets, and the samples of a slice touch a few cache lines per
/// brick instead of a few per sample, whatever the slice's orientation.
///
/// Where every density is `q/levels` for an integer `q` (the normalised
/// values of 8- and 16-bit data) the bricks hold `q`, as `u8` for
/// `levels ≤ 255` and as `u16` up to 65535: a quarter or half of the bytes
/// of `f32` bricks, so a slice's voxels stay in cache, and the sampler's
/// density is `trilinear(q)/levels`, the same as from the `f32` densities
/// up to their rounding (a few 1e-8). In a renderer this is the one copy
/// of the volume ([`Bricks::from_quantised`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Bricks {
    /// Bricks along each axis.
    pub bricks: [usize; 3],
    /// `APRON³` voxels per brick, bricks x fastest; or, with `rows`, the
    /// held grid itself row by row.
    pub data: BrickData,
    /// The voxels kept in rows (the held grid, x fastest, then
    /// [`rows_pad`] zeros) rather than in bricks: no second copy at all
    /// (1 byte a voxel for 8-bit data, 2 for 16-bit), the samplers reading
    /// the same four voxel pairs a sample at other offsets.
    pub rows: bool,
}

/// The zeros after a grid of `n` voxels kept in rows: a sample at the
/// top edge reads the pair after its voxel and the next row and plane
/// (weighted 0), up to one plane, one row and two voxels past the end,
/// and a `u8` pair gather reads two bytes more.
pub fn rows_pad(n: [usize; 3]) -> usize {
    n[0] * n[1] + n[0] + 2 + U8_PAD
}

/// Bytes after the last `u8` brick: a pair gather reads 32 bits at the
/// pair's first byte, so two past the last voxel.
pub const U8_PAD: usize = 4;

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
    /// `q` with density `q/levels`, `levels ≤ 255`; [`U8_PAD`] more bytes
    /// than the bricks hold.
    U8 {
        /// The integers.
        q: Vec<u8>,
        /// Their denominator.
        levels: f64,
    },
}

/// The bricked voxels as the vector samplers read them: one slice holds
/// them (the others are empty), with `1/levels` for numerators.
#[derive(Debug, Clone, Copy, Default)]
pub struct BrickViews<'a> {
    /// `f32` densities.
    pub f32: &'a [f32],
    /// `u16` numerators.
    pub u16: &'a [u16],
    /// `u8` numerators (with [`U8_PAD`] bytes after the bricks).
    pub u8: &'a [u8],
    /// `1/levels` (1 for `f32`).
    pub inv_levels: f64,
    /// The voxels are in rows, not bricks ([`Bricks::rows`]).
    pub rows: bool,
}

impl Bricks {
    /// The bricked copy of a field's flat densities: as numerators of
    /// `levels` where that reproduces every density exactly (pass the
    /// integer width of the normalisation range, if it has one), `u8` for
    /// `levels ≤ 255` and `u16` above, else as `f32`.
    pub fn new(field: &Field<'_>, levels: Option<f64>) -> Bricks {
        let d = Densities {
            dims: field.dims,
            data: field.data.to_vec(),
        };
        Bricks::from_quantised(Quantised::F32(d), levels)
    }

    /// The bricked copy of a renderer's held densities, taking them: the
    /// flat voxels are released slab by slab as their bricks are written
    /// (top slab first), so the two copies are never both whole in memory
    /// (peak about the bricked copy's size, 1.42 of the flat one, rather
    /// than the sum). `levels` is the range's integer width, tried for
    /// `f32` densities as in [`Bricks::new`].
    pub fn from_quantised(voxels: Quantised, levels: Option<f64>) -> Bricks {
        let n = voxels.dims();
        let bricks = brick_grid(n);
        let data = match narrowed(voxels, levels) {
            Quantised::U8 { q, levels, .. } => BrickData::U8 {
                q: brick_taking(q, n, bricks, U8_PAD),
                levels,
            },
            Quantised::U16 { q, levels, .. } => BrickData::U16 {
                q: brick_taking(q, n, bricks, 0),
                levels,
            },
            Quantised::F32(d) => BrickData::F32(brick_taking(d.data, n, bricks, 0)),
        };
        Bricks {
            bricks,
            data,
            rows: false,
        }
    }

    /// The held densities kept as they are, in rows (with [`rows_pad`]
    /// zeros after them), taking them; `f32` densities narrowed as in
    /// [`Bricks::from_quantised`].
    pub fn rows_of(voxels: Quantised, levels: Option<f64>) -> Bricks {
        let n = voxels.dims();
        let pad = rows_pad(n);
        fn padded<T: Default + Clone>(mut v: Vec<T>, pad: usize) -> Vec<T> {
            v.resize(v.len() + pad, T::default());
            v
        }
        let data = match narrowed(voxels, levels) {
            Quantised::U8 { q, levels, .. } => BrickData::U8 {
                q: padded(q, pad),
                levels,
            },
            Quantised::U16 { q, levels, .. } => BrickData::U16 {
                q: padded(q, pad),
                levels,
            },
            Quantised::F32(d) => BrickData::F32(padded(d.data, pad)),
        };
        Bricks {
            bricks: brick_grid(n),
            data,
            rows: true,
        }
    }
}

/// `f32` densities as `u8` (`levels ≤ 255`) or `u16` numerators where
/// every one is exactly `q/levels` (`levels`: the range's integer width,
/// tried), numerators as they are, other densities as they are.
fn narrowed(voxels: Quantised, levels: Option<f64>) -> Quantised {
    let Quantised::F32(d) = voxels else {
        return voxels;
    };
    let dims = d.dims;
    match exact_levels(&d.data, levels) {
        Some(l) if l <= 255.0 => Quantised::U8 {
            dims,
            q: d.data.par_iter().map(|&x| numerator(x, l) as u8).collect(),
            levels: l,
        },
        Some(l) => Quantised::U16 {
            dims,
            q: d.data.par_iter().map(|&x| numerator(x, l)).collect(),
            levels: l,
        },
        None => Quantised::F32(d),
    }
}

/// The integer numerator of density `d` over `levels` (where
/// [`exact_levels`] said it is one).
fn numerator(d: f32, levels: f64) -> u16 {
    (d as f64 * levels).round().clamp(0.0, u16::MAX as f64) as u16
}

/// `levels` where every density of `data` is exactly `q/levels` for an
/// integer `q ≤ 65535` (`levels` an integer in `1..=65535`), else `None`.
fn exact_levels(data: &[f32], levels: Option<f64>) -> Option<f64> {
    levels.filter(|&l| {
        l >= 1.0
            && l <= u16::MAX as f64
            && l.fract() == 0.0
            && data.par_iter().all(|&d| {
                let q = (d as f64 * l).round();
                q >= 0.0 && q <= u16::MAX as f64 && density_of(q, l) == d
            })
    })
}

/// How a bricked copy holds its voxels: what the passes' samplers read,
/// and so what the sampling ceiling must read to be quoted against them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Voxels {
    /// `u8` numerators of a common denominator (8-bit data).
    U8,
    /// `u16` numerators of a common denominator (16-bit data, or 8-bit
    /// data over a range wider than 255).
    U16,
    /// `f32` densities (float data, or a range that is not an integer).
    F32,
}

impl Voxels {
    /// Its name in `tvr bench`'s output: `u8`, `u16` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            Voxels::U8 => "u8",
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
            BrickData::U8 { .. } => Voxels::U8,
        }
    }

    /// The voxels as the vector samplers read them.
    pub fn views(&self) -> BrickViews<'_> {
        let rows = self.rows;
        let v = match &self.data {
            BrickData::F32(d) => BrickViews {
                f32: d,
                inv_levels: 1.0,
                ..Default::default()
            },
            BrickData::U16 { q, levels } => BrickViews {
                u16: q,
                inv_levels: 1.0 / levels,
                ..Default::default()
            },
            BrickData::U8 { q, levels } => BrickViews {
                u8: q,
                inv_levels: 1.0 / levels,
                ..Default::default()
            },
        };
        BrickViews { rows, ..v }
    }

    /// Bytes the copy holds.
    pub fn bytes(&self) -> usize {
        match &self.data {
            BrickData::F32(d) => 4 * d.len(),
            BrickData::U16 { q, .. } => 2 * q.len(),
            BrickData::U8 { q, .. } => q.len(),
        }
    }
}

/// Fills one z-slab of bricks (`slab`: `APRON³` voxels a brick, bricks x
/// fastest) from the flat voxel `at(i)` of a grid of `n`, rows of bricks
/// on all cores.
fn fill_slab<T: Copy + Send>(
    slab: &mut [T],
    bz: usize,
    n: [usize; 3],
    bricks: [usize; 3],
    at: &(impl Fn(usize) -> T + Sync),
) {
    let per = APRON * APRON * APRON;
    slab.par_chunks_mut(per * bricks[0])
        .enumerate()
        .for_each(|(by, row)| {
            for (bx, brick) in row.chunks_mut(per).enumerate() {
                for lz in 0..APRON {
                    let z = (bz * BRICK + lz).min(n[2] - 1);
                    for ly in 0..APRON {
                        let y = (by * BRICK + ly).min(n[1] - 1);
                        let flat = n[0] * (y + n[1] * z);
                        for lx in 0..APRON {
                            let x = (bx * BRICK + lx).min(n[0] - 1);
                            brick[lx + APRON * (ly + APRON * lz)] = at(flat + x);
                        }
                    }
                }
            }
        });
}

/// The grid of `n` voxels `flat` brick by brick, with `pad` zeros after,
/// releasing the flat voxels as it goes:
/// slabs from the top down, and after each the planes no lower slab reads
/// (all above its first plane) are cut off the flat vector and given back
/// (`shrink_to_fit`: for a large vector, a shrinking `mremap`). The new
/// vector's pages are the allocator's fresh zero pages, resident only once
/// written, so resident memory stays near the larger of the two copies.
fn brick_taking<T: Copy + Default + Send + Sync>(
    mut flat: Vec<T>,
    n: [usize; 3],
    bricks: [usize; 3],
    pad: usize,
) -> Vec<T> {
    let slab = APRON * APRON * APRON * bricks[0] * bricks[1];
    let mut data = vec![T::default(); slab * bricks[2] + pad];
    let plane = n[0] * n[1];
    for bz in (0..bricks[2]).rev() {
        let s = &mut data[bz * slab..(bz + 1) * slab];
        fill_slab(s, bz, n, bricks, &|i| flat[i]);
        // Slab bz − 1 reads planes up to 8·bz, its apron.
        flat.truncate((bz * BRICK + 1).min(n[2]) * plane);
        flat.shrink_to_fit();
    }
    drop(flat);
    data
}

/// The min/max grid of a grid of `n` voxels held in rows, voxel `i` of
/// density `at(i)`; bricks on all cores.
fn rows_min_max(n: [usize; 3], at: impl Fn(usize) -> f32 + Sync) -> Vec<(f32, f32)> {
    let bricks = brick_grid(n);
    (0..bricks.iter().product::<usize>())
        .into_par_iter()
        .map(|c| {
            let (bx, by, bz) = (
                c % bricks[0],
                c / bricks[0] % bricks[1],
                c / (bricks[0] * bricks[1]),
            );
            let span = |b: usize, a: usize| (b * BRICK)..=((b * BRICK + BRICK).min(n[a] - 1));
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for k in span(bz, 2) {
                for j in span(by, 1) {
                    let row = n[0] * (j + n[1] * k);
                    for i in span(bx, 0) {
                        let v = at(row + i);
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
            }
            (lo, hi)
        })
        .collect()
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
    /// The grid over a field's voxels: from its bricked copy where it has
    /// one (each stored brick is exactly the voxels its samples mix), else
    /// from the flat densities; bricks on all cores.
    pub fn new(field: &Field<'_>) -> MinMax {
        let n = field.dims;
        let bricks = brick_grid(n);
        let cells: usize = bricks.iter().product();
        let range: Vec<(f32, f32)> = match field.bricks {
            None => rows_min_max(n, |i| field.data[i]),
            Some(b) if b.rows => match &b.data {
                BrickData::F32(d) => rows_min_max(n, |i| d[i]),
                BrickData::U16 { q, levels } => {
                    rows_min_max(n, |i| density_of(q[i] as f64, *levels))
                }
                BrickData::U8 { q, levels } => {
                    rows_min_max(n, |i| density_of(q[i] as f64, *levels))
                }
            },
            Some(b) => {
                let per = APRON * APRON * APRON;
                let extremes = |c: usize| -> (f64, f64) {
                    let fold = |(lo, hi): (f64, f64), v: f64| (lo.min(v), hi.max(v));
                    let none = (f64::INFINITY, f64::NEG_INFINITY);
                    let r = c * per..(c + 1) * per;
                    match &b.data {
                        BrickData::F32(d) => d[r].iter().map(|&v| v as f64).fold(none, fold),
                        BrickData::U16 { q, .. } => q[r].iter().map(|&v| v as f64).fold(none, fold),
                        BrickData::U8 { q, .. } => q[r].iter().map(|&v| v as f64).fold(none, fold),
                    }
                };
                let scaled = |(lo, hi): (f64, f64)| match b.data {
                    BrickData::F32(_) => (lo as f32, hi as f32),
                    BrickData::U16 { levels, .. } | BrickData::U8 { levels, .. } => {
                        (density_of(lo, levels), density_of(hi, levels))
                    }
                };
                (0..cells)
                    .into_par_iter()
                    .map(|c| scaled(extremes(c)))
                    .collect()
            }
        };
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

    /// Numerators `q/levels` of a hash of the index on a grid of `dims`.
    fn quantised(dims: [usize; 3], levels: f64) -> Vec<f32> {
        let n: usize = dims.iter().product();
        (0..n)
            .map(|i| density_of(((i * 37) % (levels as usize + 1)) as f64, levels))
            .collect()
    }

    /// Every stored voxel, apron included, is the (clamped) voxel it
    /// stands for.
    fn check_bricks(b: &Bricks, dims: [usize; 3], want: &[f32]) {
        let per = APRON * APRON * APRON;
        for bz in 0..b.bricks[2] {
            for by in 0..b.bricks[1] {
                for bx in 0..b.bricks[0] {
                    let brick = bx + b.bricks[0] * (by + b.bricks[1] * bz);
                    for l in 0..per {
                        let (lx, ly, lz) = (l % APRON, l / APRON % APRON, l / (APRON * APRON));
                        let x = (bx * BRICK + lx).min(dims[0] - 1);
                        let y = (by * BRICK + ly).min(dims[1] - 1);
                        let z = (bz * BRICK + lz).min(dims[2] - 1);
                        let want = want[x + dims[0] * (y + dims[1] * z)];
                        let i = brick * per + l;
                        let got = match &b.data {
                            BrickData::F32(d) => d[i],
                            BrickData::U16 { q, levels } => density_of(q[i] as f64, *levels),
                            BrickData::U8 { q, levels } => density_of(q[i] as f64, *levels),
                        };
                        assert_eq!(got, want, "brick {brick}, voxel {l}");
                    }
                }
            }
        }
    }

    #[test]
    fn bricks_hold_numerators_only_where_exact() {
        let dims = [11, 7, 9];
        let n: usize = dims.iter().product();
        let f32s: Vec<f32> = (0..n).map(|i| ((i * 37) % 101) as f32 / 101.0).collect();
        let bricks = |data: &[f32], levels: f64| -> Bricks {
            let d = Densities {
                dims,
                data: data.to_vec(),
            };
            Bricks::new(&Field::whole(&d), Some(levels))
        };
        let b = bricks(&f32s, 255.0);
        assert!(matches!(b.data, BrickData::F32(_)));
        check_bricks(&b, dims, &f32s);
        let q8 = quantised(dims, 255.0);
        let b = bricks(&q8, 255.0);
        assert!(matches!(b.data, BrickData::U8 { levels: 255.0, .. }));
        let BrickData::U8 { q, .. } = &b.data else {
            unreachable!()
        };
        assert_eq!(
            q.len(),
            brick_grid(dims).iter().product::<usize>() * 729 + U8_PAD
        );
        check_bricks(&b, dims, &q8);
        let q12 = quantised(dims, 4095.0);
        let b = bricks(&q12, 4095.0);
        assert!(matches!(b.data, BrickData::U16 { levels: 4095.0, .. }));
        check_bricks(&b, dims, &q12);
    }

    /// The renderer's path (numerators taken, the flat copy released as it
    /// goes) gives the same bricks as the copy from `f32` densities.
    #[test]
    fn bricks_taken_from_numerators_equal_the_copied_ones() {
        for dims in [[11, 7, 9], [8, 8, 8], [17, 3, 25], [1, 1, 1]] {
            let n: usize = dims.iter().product();
            for levels in [255.0, 200.0, 4095.0, 65535.0] {
                let d = quantised(dims, levels);
                let want = Bricks::new(
                    &Field::whole(&Densities {
                        dims,
                        data: d.clone(),
                    }),
                    Some(levels),
                );
                let q: Vec<u32> = (0..n)
                    .map(|i| ((i * 37) % (levels as usize + 1)) as u32)
                    .collect();
                let voxels = if levels <= 255.0 {
                    Quantised::U8 {
                        dims,
                        q: q.iter().map(|&v| v as u8).collect(),
                        levels,
                    }
                } else {
                    Quantised::U16 {
                        dims,
                        q: q.iter().map(|&v| v as u16).collect(),
                        levels,
                    }
                };
                let got = Bricks::from_quantised(voxels, None);
                assert_eq!(got, want, "{dims:?}, levels {levels}");
                check_bricks(&got, dims, &d);
            }
        }
    }

    /// The scalar sampler and the skipping grid read the bricked copy (in
    /// bricks and in rows) as they read the flat densities: the same samples (to the numerators'
    /// rounding), the same min/max per brick.
    #[test]
    fn the_bricked_copy_samples_as_the_flat_densities() {
        let dims = [13, 10, 17];
        let mut next = crate::uniforms();
        for levels in [255.0, 65535.0] {
            let d = Densities {
                dims,
                data: quantised(dims, levels),
            };
            let flat = Field::whole(&d);
            let b = Bricks::new(&flat, Some(levels));
            let bricked = Field {
                data: &[],
                ..flat.with_bricks(&b)
            };
            assert_eq!(MinMax::new(&bricked), MinMax::new(&flat));
            let r = Bricks::rows_of(Quantised::F32(d.clone()), Some(levels));
            assert!(r.rows && r.voxels() == b.voxels(), "numerators in rows");
            let rows = Field {
                data: &[],
                ..flat.with_bricks(&r)
            };
            assert_eq!(MinMax::new(&rows), MinMax::new(&flat));
            for _ in 0..20_000 {
                // Within [−1, n] per axis, the edges included.
                let x: [f64; 3] = std::array::from_fn(|a| {
                    let t = next();
                    let n = dims[a] as f64;
                    if t < 0.05 {
                        -1.0 + 20.0 * t
                    } else if t > 0.95 {
                        n - 1.0 + 20.0 * (t - 0.95)
                    } else {
                        -1.0 + (n + 1.0) * t
                    }
                });
                let want = flat.sample_voxel(x);
                for (got, how) in [
                    (bricked.sample_voxel(x), "bricks"),
                    (rows.sample_voxel(x), "rows"),
                ] {
                    assert!(
                        (want - got).abs() < 1e-6,
                        "levels {levels}, {how}, at {x:?}: {got} vs {want}"
                    );
                }
            }
        }
    }
}
