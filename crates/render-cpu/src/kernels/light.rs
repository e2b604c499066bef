//! The light kernels: a row of light texels updated for one slice
//! ([`light_row`], in place) or for a block of slices at once
//! ([`light_block`], `T_k` in, `T_{k+1}, …` out), `W` texels a step:
//! `T_{k+1} = T_k·(1 − A)^(Δ/(l·h)/δ)` ([`optics::attenuate`]).

use super::curves::Curves;
use super::lanes::Lanes;
use super::sample::{sample, Volume};
use super::{optics, LightRow, LightSlice, MAX_BLOCK};
use std::mem::MaybeUninit;

/// Groups of `W` texels in one step of [`light_block`].
const G: usize = 8;

/// The sample of texel `i`: voxel index `base + i·step`, in `f64`.
#[inline(always)]
fn position<L: Lanes>(l: L, i: usize, base: tvr_scene::DVec3, step: tvr_scene::DVec3) -> [L::D; 3] {
    let iv = l.iota_d(i);
    [
        l.fma_d(iv, l.splat_d(step.x), l.splat_d(base.x)),
        l.fma_d(iv, l.splat_d(step.y), l.splat_d(base.y)),
        l.fma_d(iv, l.splat_d(step.z), l.splat_d(base.z)),
    ]
}

/// Texels `x0..=x1` of `row` for one slice, in place: texel `i`'s sample
/// at `base + i·k.step`. Returns the samples evaluated.
///
/// # Safety
/// `k.vol` as [`Volume`] says.
#[inline(always)]
pub(crate) unsafe fn light_row<L: Lanes>(
    l: L,
    k: &LightRow<'_>,
    c: &Curves,
    row: &mut [f32],
    x0: usize,
    x1: usize,
    base: tvr_scene::DVec3,
) -> u64 {
    if x0 > x1 {
        return 0;
    }
    assert!(x1 < row.len());
    let (stop, e) = (l.splat(k.stop), l.splat(k.exponent));
    let mut n = 0u64;
    let mut i = x0;
    while i <= x1 {
        let lanes = (x1 + 1 - i).min(L::W);
        let p = row.as_mut_ptr().wrapping_add(i);
        // SAFETY: texels i..i + lanes lie in the row (asserted).
        let t = unsafe { l.load(p, lanes) };
        let m = l.and(l.first(lanes), l.ge(t, stop));
        if l.any(m) {
            let v = position(l, i, base, k.step);
            // SAFETY: the caller's `Volume`.
            let (d, m) = unsafe { sample(l, &k.vol, &v, m) };
            n += l.count(m) as u64;
            let m = c.may_show(l, d, m);
            if l.any(m) {
                let s = c.segment(l, d, m);
                let a = c.channel(l, 3, s, m);
                let m = l.and(m, l.gt(a, l.splat(0.0)));
                if l.any(m) {
                    let t = l.select(m, optics::attenuate(l, t, a, e), t);
                    // SAFETY: as the load.
                    unsafe { l.store(p, lanes, t) };
                }
            }
        }
        i += L::W;
    }
    n
}

/// The light updates of a block of slices over texels `a..=z` of one
/// row: from `T_k` in `src`, `T_{k+s+1}` into `outs[s]` over all of
/// `a..=z` (slice `s` samples its texels `slices[s].x0..=x1`). Returns the
/// samples evaluated.
///
/// # Safety
/// `k.vol` as [`Volume`] says.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn light_block<L: Lanes>(
    l: L,
    k: &LightRow<'_>,
    c: &Curves,
    src: &[f32],
    outs: &mut [&mut [f32]],
    a: usize,
    z: usize,
    slices: &[LightSlice],
) -> u64 {
    assert!(slices.len() <= MAX_BLOCK && outs.len() == slices.len());
    if a > z {
        return 0;
    }
    assert!(z < src.len() && outs.iter().all(|o| o.len() == src.len()));
    let w = L::W;
    let (stop, e) = (l.splat(k.stop), l.splat(k.exponent));
    let bounds: [(f32, f32); MAX_BLOCK] = std::array::from_fn(|j| {
        slices
            .get(j)
            .map_or((1.0, 0.0), |s| (s.x0 as f32, s.x1 as f32))
    });
    let mut n = 0u64;
    let mut dens = [[MaybeUninit::<L::F>::uninit(); MAX_BLOCK]; G];
    let mut masks = [[MaybeUninit::<L::M>::uninit(); MAX_BLOCK]; G];
    let mut set = [[false; MAX_BLOCK]; G];
    let mut c0 = a;
    while c0 <= z {
        let c1 = z.min(c0 + G * w - 1);
        let groups = (c1 + 1 - c0).div_ceil(w);
        for g in 0..groups {
            set[g] = [false; MAX_BLOCK];
            let i = c0 + g * w;
            let lanes = (c1 + 1 - i).min(w);
            // SAFETY: texels i..i + lanes lie in `src` (asserted).
            let t = unsafe { l.load(src.as_ptr().add(i), lanes) };
            // Texels stopped before the block; those stopped within it are
            // left alone in the second stage.
            let live = l.and(l.first(lanes), l.ge(t, stop));
            if !l.any(live) {
                continue;
            }
            let col = l.iota(i);
            for (j, sl) in slices.iter().enumerate() {
                let (x0, x1) = bounds[j];
                let span = l.and(l.ge(col, l.splat(x0)), l.le(col, l.splat(x1)));
                let m = l.and(live, span);
                if !l.any(m) {
                    continue;
                }
                let v = position(l, i, sl.base, k.step);
                // SAFETY: the caller's `Volume`.
                let (d, m) = unsafe { sample(l, &k.vol, &v, m) };
                n += l.count(m) as u64;
                let show = c.may_show(l, d, m);
                if l.any(show) {
                    dens[g][j].write(d);
                    masks[g][j].write(show);
                    set[g][j] = true;
                }
            }
        }
        for g in 0..groups {
            let i = c0 + g * w;
            let lanes = (c1 + 1 - i).min(w);
            // SAFETY: texels i..i + lanes lie in `src` and every output.
            let mut t = unsafe { l.load(src.as_ptr().add(i), lanes) };
            for (j, out) in outs.iter_mut().enumerate() {
                if set[g][j] {
                    // SAFETY: written in the first stage wherever `set`.
                    let (d, m) = unsafe { (dens[g][j].assume_init(), masks[g][j].assume_init()) };
                    let m = l.and(m, l.ge(t, stop));
                    let s = c.segment(l, d, m);
                    let alpha = c.channel(l, 3, s, m);
                    let opaque = l.and(m, l.gt(alpha, l.splat(0.0)));
                    if l.any(opaque) {
                        t = l.select(opaque, optics::attenuate(l, t, alpha, e), t);
                    }
                }
                // SAFETY: as the load.
                unsafe { l.store(out.as_mut_ptr().add(i), lanes, t) };
            }
        }
        c0 = c1 + 1;
    }
    n
}

/// One row of the ceiling's samples (`ceiling.rs`) through this sampler:
/// voxel indices `first + i·step` clamped to the grid, `i < n`, `W` at a
/// time (the last `n mod W` left out); their sum and how many it took.
///
/// # Safety
/// `vol` as [`Volume`] says, owning the whole grid `[−½, g − ½]³`.
#[inline(always)]
pub(crate) unsafe fn sample_row<L: Lanes>(
    l: L,
    vol: &Volume<'_>,
    first: tvr_scene::DVec3,
    step: tvr_scene::DVec3,
    n: usize,
    grid: f64,
) -> (f64, usize) {
    let all = l.first(L::W);
    let mut sum = l.splat(0.0);
    let mut i = 0;
    while i + L::W <= n {
        let v = position(l, i, first, step);
        let (lo, hi) = (-0.5, grid - 0.5);
        let v = [
            l.clamp_d(v[0], lo, hi),
            l.clamp_d(v[1], lo, hi),
            l.clamp_d(v[2], lo, hi),
        ];
        // SAFETY: the caller's `Volume`; clamped lanes are owned.
        let (d, _) = unsafe { sample(l, vol, &v, all) };
        sum = l.add(sum, d);
        i += L::W;
    }
    (l.sum(sum), i)
}
