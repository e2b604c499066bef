//! The eye kernel: a block of up to [`MAX_BLOCK`] slices drawn into one
//! eye-buffer row, `W` pixels a step, each pixel taking the slices in
//! order. First the densities (and ray parameters) of every pixel and
//! slice of a step of `8·W` pixels (many independent gathers in flight),
//! then per pixel group the curves, `α'`, the light lookup and *over*,
//! with the pixel's RGBA in registers over the block.

use super::curves::Curves;
use super::lanes::Lanes;
use super::sample::sample;
use super::{optics, BlockSlice, EyeRow, Pixels, MAX_BLOCK};
use std::mem::MaybeUninit;

/// Groups of `W` pixels in one step.
const G: usize = 8;

/// Draws `slices` into the row `px` (see [`super::Backend::eye_block`]);
/// returns the samples evaluated.
///
/// # Safety
/// `e.vol` as [`super::Volume`] says; at most [`MAX_BLOCK`] slices, each
/// light buffer `e.res²` texels, `1 ≤ e.res ≤ 4096` (checked).
#[inline(always)]
pub(crate) unsafe fn eye_block<L: Lanes>(
    l: L,
    e: &EyeRow<'_>,
    c: &Curves,
    px: &mut Pixels<'_>,
    slices: &[BlockSlice<'_>],
) -> u64 {
    let live = || slices.iter().filter(|s| s.x0 <= s.x1);
    let (Some(x0), Some(x1)) = (live().map(|s| s.x0).min(), live().map(|s| s.x1).max()) else {
        return 0;
    };
    assert!(px.fits(x0, x1) && slices.len() <= MAX_BLOCK);
    assert!((1..=4096).contains(&e.res));
    assert!(slices.iter().all(|s| s.light.len() == e.res * e.res));
    let w = L::W;
    let mut n = 0u64;
    // The sample of pixel x on plane c: p = eye + t·D, t = (c − eye·h)/(D·h),
    // D = d0 + x·dx; in voxel units v = v0 + t·(vd0 + x·vdx) (f64, see
    // `optics`); its light coordinates A + t·(B + x·C) per axis (f32).
    let (d0, dx) = (e.d0, e.dx);
    let (h0, hx) = (d0.dot(e.h), dx.dot(e.h));
    let v0 = e.eye * e.scale + e.offset;
    let (vd0, vdx) = (d0 * e.scale, dx * e.scale);
    let kk = e.res as f64 / (2.0 * e.half_width);
    let texel = |ax: tvr_scene::DVec3| {
        [
            ((e.eye.dot(ax) + e.half_width) * kk - 0.5) as f32,
            (kk * d0.dot(ax)) as f32,
            (kk * dx.dot(ax)) as f32,
        ]
    };
    let (tx, ty) = (texel(e.e_x), texel(e.e_y));
    let bounds: [(f32, f32); MAX_BLOCK] = std::array::from_fn(|j| {
        slices
            .get(j)
            .map_or((1.0, 0.0), |s| (s.x0 as f32, s.x1 as f32))
    });
    let (stop, ka, kd) = (l.splat(e.stop), l.splat(e.ka), l.splat(e.kd));
    let mut dens = [[MaybeUninit::<L::F>::uninit(); MAX_BLOCK]; G];
    let mut ts = [[MaybeUninit::<L::F>::uninit(); MAX_BLOCK]; G];
    let mut masks = [[MaybeUninit::<L::M>::uninit(); MAX_BLOCK]; G];
    let mut set = [[false; MAX_BLOCK]; G];
    let mut c0 = x0;
    while c0 <= x1 {
        let c1 = x1.min(c0 + G * w - 1);
        let groups = (c1 + 1 - c0).div_ceil(w);
        for g in 0..groups {
            set[g] = [false; MAX_BLOCK];
            let i = c0 + g * w;
            let lanes = (c1 + 1 - i).min(w);
            // SAFETY: pixels i..i + lanes lie in the row (`px.fits`).
            let acc = unsafe { l.load(px.alpha.as_ptr().add(i), lanes) };
            // Pixels done before the block; those done within it are
            // stopped in the second stage.
            let live = l.and(l.first(lanes), l.lt(acc, stop));
            if !l.any(live) {
                continue;
            }
            let x = l.iota_d(i + e.column);
            let inv_dh = l.div_d(l.splat_d(1.0), l.fma_d(x, l.splat_d(hx), l.splat_d(h0)));
            let dv = [
                l.fma_d(x, l.splat_d(vdx.x), l.splat_d(vd0.x)),
                l.fma_d(x, l.splat_d(vdx.y), l.splat_d(vd0.y)),
                l.fma_d(x, l.splat_d(vdx.z), l.splat_d(vd0.z)),
            ];
            let col = l.iota(i);
            for (j, sl) in slices.iter().enumerate() {
                let (a, z) = bounds[j];
                let span = l.and(l.ge(col, l.splat(a)), l.le(col, l.splat(z)));
                let span = l.and(live, span);
                if !l.any(span) {
                    continue;
                }
                // No test of t < ∞: a ray along the slices puts a
                // coordinate at ±∞ or NaN, which the ownership test rejects.
                let t = l.mul_d(l.splat_d(sl.plane), inv_dh);
                let m = l.and(span, l.positive_d(t));
                let v = [
                    l.fma_d(t, dv[0], l.splat_d(v0.x)),
                    l.fma_d(t, dv[1], l.splat_d(v0.y)),
                    l.fma_d(t, dv[2], l.splat_d(v0.z)),
                ];
                // SAFETY: the caller's `Volume`.
                let (d, m) = unsafe { sample(l, &e.vol, &v, m) };
                n += l.count(m) as u64;
                let show = c.may_show(l, d, m);
                if l.any(show) {
                    dens[g][j].write(d);
                    ts[g][j].write(l.to_f_d(t));
                    masks[g][j].write(show);
                    set[g][j] = true;
                }
            }
        }
        for g in 0..groups {
            if !set[g].contains(&true) {
                continue;
            }
            let i = c0 + g * w;
            let lanes = (c1 + 1 - i).min(w);
            let x = l.iota(i + e.column);
            let planes = [
                px.red.as_mut_ptr(),
                px.green.as_mut_ptr(),
                px.blue.as_mut_ptr(),
                px.alpha.as_mut_ptr(),
            ];
            // SAFETY: pixels i..i + lanes lie in every plane (`px.fits`).
            let (exps, mut acc) = unsafe {
                (
                    l.load(px.exps.as_ptr().add(i), lanes),
                    [
                        l.load(planes[0].add(i), lanes),
                        l.load(planes[1].add(i), lanes),
                        l.load(planes[2].add(i), lanes),
                        l.load(planes[3].add(i), lanes),
                    ],
                )
            };
            for (j, sl) in slices.iter().enumerate() {
                if !set[g][j] {
                    continue;
                }
                // SAFETY: written in the first stage wherever `set`.
                let (d, t, m) = unsafe {
                    (
                        dens[g][j].assume_init(),
                        ts[g][j].assume_init(),
                        masks[g][j].assume_init(),
                    )
                };
                // Stopped by an earlier slice of the block?
                let m = l.and(m, l.lt(acc[3], stop));
                let s = c.segment(l, d, m);
                let a = c.channel(l, 3, s, m);
                let m = l.and(m, l.gt(a, l.splat(0.0)));
                if !l.any(m) {
                    continue;
                }
                let alpha = optics::sample_alpha(l, a, exps);
                let (s_, t_) = (light_coord(l, t, x, tx), light_coord(l, t, x, ty));
                // SAFETY: the light buffer holds `res²` texels (asserted).
                let tk = unsafe { optics::bilinear(l, sl.light, e.res, s_, t_) };
                let wgt = optics::shade(l, alpha, tk, ka, kd);
                let src = [
                    l.mul(wgt, c.channel(l, 0, s, m)),
                    l.mul(wgt, c.channel(l, 1, s, m)),
                    l.mul(wgt, c.channel(l, 2, s, m)),
                ];
                optics::over(l, e.front_to_back, &mut acc, src, alpha, m);
            }
            for (p, v) in planes.into_iter().zip(acc) {
                // SAFETY: pixels i..i + lanes lie in every plane.
                unsafe { l.store(p.add(i), lanes, v) };
            }
        }
        c0 = c1 + 1;
    }
    n
}

/// A light-buffer coordinate of the sample at ray parameter `t` of pixel
/// column `x`: `A + t·(B + x·C)` for `k = (A, B, C)`.
#[inline(always)]
fn light_coord<L: Lanes>(l: L, t: L::F, x: L::F, k: [f32; 3]) -> L::F {
    l.fma(t, l.fma(x, l.splat(k[2]), l.splat(k[1])), l.splat(k[0]))
}
