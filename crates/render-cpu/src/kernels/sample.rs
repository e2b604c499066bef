//! The kernels' sampler: ownership, the empty-brick flags and the
//! trilinear density from the bricked copy ([`crate::Bricks`]), four
//! gathers of voxel pairs a sample.

use super::lanes::Lanes;
use super::optics;
use crate::field::{BrickViews, APRON, BRICK, U8_PAD};

/// What the kernels sample. Its conditions, which [`Volume::new`] checks
/// and [`sample`] relies on (the gathers check no bounds):
/// - `bricked8` or `bricked16` (`u8` or `u16` numerators of density
///   `q·inv_levels`) or else `bricked` (`f32`): the held voxels' bricked
///   copy, `bricks` bricks of `APRON³` on the held grid from global voxel
///   `origin` (`u8`: with [`U8_PAD`] bytes after it);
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
        } = views;
        let len = bricked
            .len()
            .max(bricked16.len())
            .max(bricked8.len().saturating_sub(U8_PAD));
        let fits = len == cells * APRON * APRON * APRON
            && (bricked8.is_empty() || bricked8.len() == len + U8_PAD)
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
    // low edge) and the fraction; its brick and place in the brick.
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
    const A: i32 = APRON as i32;
    let a = l.splat_i(A);
    let local = l.add_i(l.mul_i(l.add_i(l.mul_i(p[2], a), p[1]), a), p[0]);
    let base = l.add_i(l.mul_i(brick, l.splat_i(A * A * A)), local);
    let at = [
        base,
        l.add_i(base, a),
        l.add_i(base, l.splat_i(A * A)),
        l.add_i(base, l.splat_i(A * A + A)),
    ];
    let f = [fx, fy, fz];
    // SAFETY: in the lanes of `full`, the voxel at `x, y, z < BRICK` of its
    // brick: it and its `+1` neighbours along each axis lie in that brick
    // of `APRON³` (the caller's `Volume`).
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
