//! The kernels' sampler: ownership, the empty-brick flags and the
//! trilinear density from the bricked copy ([`crate::Bricks`], in bricks
//! or in rows), four gathers of voxel pairs a sample.

use super::lanes::Lanes;
use super::optics;
use crate::field::{rows_pad, BrickViews, APRON, BRICK, U8_PAD};

/// What the kernels sample. Its conditions, which [`Volume::new`] checks
/// and [`sample`] relies on (the gathers check no bounds):
/// - `bricked8` or `bricked16` (`u8` or `u16` numerators of density
///   `q·inv_levels`) or else `bricked` (`f32`): the held voxels' bricked
///   copy, `bricks` bricks of `APRON³` on the held grid from global voxel
///   `origin` (`u8`: with [`U8_PAD`] bytes after it);
///   or, with `rows`, the held grid itself, x fastest, with
///   [`rows_pad`] zeros after it;
/// - `empty`: none, or a flag per brick of that grid (non-zero: empty);
/// - the owned box `[lo, hi)` (voxel indices) holds only samples whose
///   lower neighbour is a held voxel; every index fits in `i32`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Volume<'a> {
    bricked: &'a [f32],
    bricked16: &'a [u16],
    bricked8: &'a [u8],
    inv_levels: f32,
    origin: [i32; 3],
    bricks: [i32; 3],
    empty: &'a [i32],
    /// Rows rather than bricks: the held grid's row and plane strides, and
    /// its last voxel per axis (global index), where samples are clamped.
    rows: Option<([i32; 2], [f64; 3])>,
    /// The owned box, exclusive above (a closed top is the next float).
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl<'a> Volume<'a> {
    /// The sampler's view, or `None` where it cannot run: no bricked
    /// copy, or indices past `i32`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        views: BrickViews<'a>,
        dims: [usize; 3],
        origin: [usize; 3],
        empty: &'a [i32],
        lo: [f64; 3],
        hi: [f64; 3],
        closed: [bool; 3],
    ) -> Option<Volume<'a>> {
        let grid = crate::field::brick_grid(dims);
        let cells: usize = grid.iter().product();
        let BrickViews {
            f32: bricked,
            u16: bricked16,
            u8: bricked8,
            inv_levels,
            rows,
        } = views;
        let len = bricked.len().max(bricked16.len()).max(bricked8.len());
        let voxels: usize = dims.iter().product();
        let fits = if rows {
            len == voxels + rows_pad(dims)
        } else {
            len == cells * APRON * APRON * APRON + if bricked8.is_empty() { 0 } else { U8_PAD }
        };
        let fits = fits
            && len < (1 << 31)
            && (empty.is_empty() || empty.len() == cells)
            && origin.iter().zip(dims).all(|(&o, n)| o + n < (1 << 30));
        fits.then(|| Volume {
            bricked,
            bricked16,
            bricked8,
            inv_levels: inv_levels as f32,
            origin: origin.map(|o| o as i32),
            bricks: grid.map(|b| b as i32),
            empty,
            rows: rows.then(|| {
                (
                    [dims[0] as i32, (dims[0] * dims[1]) as i32],
                    std::array::from_fn(|a| (origin[a] + dims[a] - 1) as f64),
                )
            }),
            lo,
            hi: std::array::from_fn(|a| if closed[a] { hi[a].next_up() } else { hi[a] }),
        })
    }
}

/// Densities at voxel indices `v` (`f64`, see [`optics`]) in the lanes of
/// `m` that the region owns outside empty bricks, and those lanes.
///
/// # Safety
/// `vol` must be as [`Volume`] says.
#[inline(always)]
pub(crate) unsafe fn sample<L: Lanes>(
    l: L,
    vol: &Volume<'_>,
    v: &[L::D; 3],
    m: L::M,
) -> (L::F, L::M) {
    let m = l.and(m, l.in_box_d(v, &vol.lo, &vol.hi));
    let zero = l.splat(0.0);
    if !l.any(m) {
        return (zero, m);
    }
    // Per axis, the lower neighbour's held index (clamped at the volume's
    // low edge) and the fraction; its brick and place in the brick. In
    // rows, the samples past the last held voxel are clamped to it first
    // (fraction 0: the pair's second voxel, past the edge, weighs nothing,
    // as the apron's repeated voxel does in bricks: the same value).
    let clamped;
    let v = match vol.rows {
        Some((_, last)) => {
            clamped = [
                l.clamp_d(v[0], -1.0, last[0]),
                l.clamp_d(v[1], -1.0, last[1]),
                l.clamp_d(v[2], -1.0, last[2]),
            ];
            &clamped
        }
        None => v,
    };
    let (hx, fx) = l.floor_frac_d(v[0]);
    let (hy, fy) = l.floor_frac_d(v[1]);
    let (hz, fz) = l.floor_frac_d(v[2]);
    let held = [
        l.sub_i(hx, l.splat_i(vol.origin[0])),
        l.sub_i(hy, l.splat_i(vol.origin[1])),
        l.sub_i(hz, l.splat_i(vol.origin[2])),
    ];
    const SHIFT: i32 = BRICK.trailing_zeros() as i32;
    const _: () = assert!(BRICK.is_power_of_two());
    let low = l.splat_i(BRICK as i32 - 1);
    let b = [
        l.shr_i::<SHIFT>(held[0]),
        l.shr_i::<SHIFT>(held[1]),
        l.shr_i::<SHIFT>(held[2]),
    ];
    let p = [
        l.and_i(held[0], low),
        l.and_i(held[1], low),
        l.and_i(held[2], low),
    ];
    let brick = l.add_i(
        l.mul_i(
            l.add_i(l.mul_i(b[2], l.splat_i(vol.bricks[1])), b[1]),
            l.splat_i(vol.bricks[0]),
        ),
        b[0],
    );
    let mut full = m;
    if !vol.empty.is_empty() {
        // SAFETY: owned lanes' lower neighbours are held voxels, whose
        // bricks index `empty` (the caller's `Volume`).
        let e = unsafe { l.gather_i(vol.empty.as_ptr(), brick, m) };
        full = l.and(m, l.zero_i(e));
        // Groups wholly in empty bricks skip their voxel reads.
        if !l.any(full) {
            return (zero, full);
        }
    }
    let at = match vol.rows {
        Some(([sy, sz], _)) => {
            let (y, z) = (l.splat_i(sy), l.splat_i(sz));
            let base = l.add_i(l.add_i(l.mul_i(held[2], z), l.mul_i(held[1], y)), held[0]);
            [
                base,
                l.add_i(base, y),
                l.add_i(base, z),
                l.add_i(base, l.splat_i(sy + sz)),
            ]
        }
        None => {
            const A: i32 = APRON as i32;
            let a = l.splat_i(A);
            let local = l.add_i(l.mul_i(l.add_i(l.mul_i(p[2], a), p[1]), a), p[0]);
            let base = l.add_i(l.mul_i(brick, l.splat_i(A * A * A)), local);
            [
                base,
                l.add_i(base, a),
                l.add_i(base, l.splat_i(A * A)),
                l.add_i(base, l.splat_i(A * A + A)),
            ]
        }
    };
    let f = [fx, fy, fz];
    // SAFETY: in the lanes of `full`, the voxel at `x, y, z < BRICK` of its
    // brick: it and its `+1` neighbours along each axis lie in that brick
    // of `APRON³`; in rows, a held voxel, whose `+1` neighbours lie at
    // most a plane, a row and a voxel on, within the pad (the caller's
    // `Volume`).
    unsafe {
        if !vol.bricked8.is_empty() {
            let t = vol.bricked8.as_ptr();
            let c = [
                l.pairs_u8(t, at[0], full),
                l.pairs_u8(t, at[1], full),
                l.pairs_u8(t, at[2], full),
                l.pairs_u8(t, at[3], full),
            ];
            let q = optics::trilinear(l, c, f);
            return (l.mul(q, l.splat(vol.inv_levels)), full);
        }
        if !vol.bricked16.is_empty() {
            let t = vol.bricked16.as_ptr();
            let c = [
                l.pairs_u16(t, at[0], full),
                l.pairs_u16(t, at[1], full),
                l.pairs_u16(t, at[2], full),
                l.pairs_u16(t, at[3], full),
            ];
            let q = optics::trilinear(l, c, f);
            return (l.mul(q, l.splat(vol.inv_levels)), full);
        }
        let t = vol.bricked.as_ptr();
        let c = [
            l.pairs_f32(t, at[0], full),
            l.pairs_f32(t, at[1], full),
            l.pairs_f32(t, at[2], full),
            l.pairs_f32(t, at[3], full),
        ];
        (optics::trilinear(l, c, f), full)
    }
}
