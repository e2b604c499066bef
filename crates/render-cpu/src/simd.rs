//! The light pass's row loop on AVX2 + FMA, four light texels at a time in
//! double precision: the same arithmetic as the scalar loop (positions,
//! ownership, the empty-brick test, trilinear sampling, classification,
//! `(1 − A)^e`), with gathers for the voxels and tables. Chosen at run time.

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;
use tvr_scene::DVec3;

use crate::field::BRICK;

/// What the kernel reads, laid out for gathers.
pub(crate) struct LightKernel<'a> {
    /// Held densities.
    pub data: &'a [f32],
    /// Held voxels, and their global index origin.
    pub dims: [usize; 3],
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub global: [usize; 3],
    /// Per brick, 1 if of zero opacity (empty when not skipping).
    pub empty: &'a [i32],
    pub bricks: [usize; 3],
    pub brick_origin: [usize; 3],
    /// Classification: segment starts (with a trailing +∞), opacity at each
    /// start and its slope, and the segment-finding table.
    pub xs: &'a [f64],
    pub alpha0: &'a [f64],
    pub slope: &'a [f64],
    pub start: &'a [i32],
    /// Owned voxel-index box and whether its top is closed, per axis.
    pub vlo: [f64; 3],
    pub vhi: [f64; 3],
    pub closed: [bool; 3],
    /// Texels below this transmittance are left alone.
    pub stop: f64,
    /// The row's sample of texel `i` lies at voxel index `base + i·step`.
    pub base: DVec3,
    pub step: DVec3,
    /// The light's opacity-correction exponent `Δ/(l·h)/δ`.
    pub exponent: f64,
}

impl LightKernel<'_> {
    /// Whether the kernel's 32-bit indices reach every voxel and table.
    pub fn fits(&self) -> bool {
        self.data.len() < (1 << 31) && self.empty.len() < (1 << 31)
    }
}

#[inline(always)]
unsafe fn splat(x: f64) -> __m256d {
    _mm256_set1_pd(x)
}

/// `(1 − A)^e` for four opacities, as `2^(e·log2(1 − A))` with the scalar
/// code's polynomials (0 where `1 − A ≤ 0`).
#[inline(always)]
unsafe fn transmit4(a: __m256d, e: f64) -> __m256d {
    let x = _mm256_sub_pd(splat(1.0), a);
    let positive = _mm256_cmp_pd(x, splat(0.0), _CMP_GT_OQ);
    let x = _mm256_blendv_pd(splat(1.0), x, positive);
    // log2: x = m·2^k, m in [√½, √2).
    let bits = _mm256_castpd_si256(x);
    let biased = _mm256_srli_epi64(bits, 52);
    let two52 = _mm256_castpd_si256(splat(4_503_599_627_370_496.0));
    let k = _mm256_sub_pd(
        _mm256_castsi256_pd(_mm256_or_si256(biased, two52)),
        splat(4_503_599_627_370_496.0 + 1023.0),
    );
    let m = _mm256_castsi256_pd(_mm256_or_si256(
        _mm256_and_si256(bits, _mm256_set1_epi64x(0x000f_ffff_ffff_ffff)),
        _mm256_set1_epi64x(0x3ff0_0000_0000_0000),
    ));
    let big = _mm256_cmp_pd(m, splat(std::f64::consts::SQRT_2), _CMP_GT_OQ);
    let m = _mm256_blendv_pd(m, _mm256_mul_pd(m, splat(0.5)), big);
    let k = _mm256_add_pd(k, _mm256_and_pd(big, splat(1.0)));
    let z = _mm256_div_pd(_mm256_sub_pd(m, splat(1.0)), _mm256_add_pd(m, splat(1.0)));
    let z2 = _mm256_mul_pd(z, z);
    let mut s = splat(2.0 / 11.0);
    for c in [2.0 / 9.0, 2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0, 2.0] {
        s = _mm256_fmadd_pd(s, z2, splat(c));
    }
    let log2 = _mm256_fmadd_pd(_mm256_mul_pd(z, s), splat(std::f64::consts::LOG2_E), k);
    // exp2 of y = e·log2(x) ≤ 0.
    let y = _mm256_mul_pd(splat(e), log2);
    let underflow = _mm256_cmp_pd(y, splat(-1022.0), _CMP_LT_OQ);
    let y = _mm256_max_pd(y, splat(-1022.0));
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let shifted = _mm256_add_pd(y, splat(MAGIC));
    let n = _mm256_sub_pd(shifted, splat(MAGIC));
    let t = _mm256_mul_pd(_mm256_sub_pd(y, n), splat(std::f64::consts::LN_2));
    let mut p = splat(1.0 / 362_880.0);
    for c in [
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = _mm256_fmadd_pd(p, t, splat(c));
    }
    let ni = _mm256_sub_epi64(
        _mm256_castpd_si256(shifted),
        _mm256_castpd_si256(splat(MAGIC)),
    );
    let scale = _mm256_castsi256_pd(_mm256_slli_epi64(
        _mm256_add_epi64(ni, _mm256_set1_epi64x(1023)),
        52,
    ));
    let r = _mm256_mul_pd(p, scale);
    let r = _mm256_andnot_pd(underflow, r);
    _mm256_and_pd(r, positive)
}

/// Lanes of a 4 × f64 mask as an `i32` mask of 4 lanes.
#[inline(always)]
unsafe fn narrow(mask: __m256d) -> __m128i {
    let m = _mm256_castpd_si256(mask);
    let packed = _mm256_permutevar8x32_epi32(m, _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7));
    _mm256_castsi256_si128(packed)
}

/// Voxel index `v` per axis to (lower neighbour, step to the upper one,
/// fraction) in the held grid, clamped so every lane's index is valid.
#[inline(always)]
unsafe fn axis(v: __m256d, n: usize, origin: usize, held: usize) -> (__m128i, __m128i, __m256d) {
    let nf = n as f64;
    let shifted = _mm256_min_pd(
        _mm256_max_pd(_mm256_add_pd(v, splat(1.0)), splat(0.0)),
        splat(nf),
    );
    let fl = _mm256_sub_pd(_mm256_floor_pd(shifted), splat(1.0));
    let frac = _mm256_sub_pd(v, fl);
    let i0 = _mm256_max_pd(fl, splat(0.0));
    let i1 = _mm256_min_pd(_mm256_add_pd(fl, splat(1.0)), splat(nf - 1.0));
    // Into held indices, clamped (lanes outside the region are masked later).
    let o = splat(origin as f64);
    let hi = splat(held as f64 - 1.0);
    let l0 = _mm256_min_pd(_mm256_max_pd(_mm256_sub_pd(i0, o), splat(0.0)), hi);
    let l1 = _mm256_min_pd(_mm256_max_pd(_mm256_sub_pd(i1, o), splat(0.0)), hi);
    let l0i = _mm256_cvttpd_epi32(l0);
    let l1i = _mm256_cvttpd_epi32(l1);
    (l0i, _mm_sub_epi32(l1i, l0i), frac)
}

/// The light row `x0..=x1` of `row`: texel `i`'s sample at voxel index
/// `base + i·step` updates `T ← T·(1 − α')`; the last texels that do not
/// fill four lanes go to `scalar_tail`. Returns samples evaluated.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `k.fits()`.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn light_row(
    k: &LightKernel<'_>,
    row: &mut [f64],
    x0: usize,
    x1: usize,
    scalar_tail: &mut dyn FnMut(&mut [f64], usize, usize) -> u64,
) -> u64 {
    let (base, step, exponent) = (k.base, k.step, k.exponent);
    let mut n = 0u64;
    let mut i = x0;
    let (dx, dy) = (k.dims[0] as i32, k.dims[1] as i32);
    let (bx, by) = (k.bricks[0] as i32, k.bricks[1] as i32);
    while i + 3 <= x1 {
        let iv = _mm256_setr_pd(i as f64, (i + 1) as f64, (i + 2) as f64, (i + 3) as f64);
        let v = [
            _mm256_fmadd_pd(iv, splat(step.x), splat(base.x)),
            _mm256_fmadd_pd(iv, splat(step.y), splat(base.y)),
            _mm256_fmadd_pd(iv, splat(step.z), splat(base.z)),
        ];
        let tptr = row.as_mut_ptr().add(i);
        let t = _mm256_loadu_pd(tptr);
        let mut mask = _mm256_cmp_pd(t, splat(k.stop), _CMP_GE_OQ);
        for (a, &va) in v.iter().enumerate() {
            let lo = _mm256_cmp_pd(va, splat(k.vlo[a]), _CMP_GE_OQ);
            let hi = if k.closed[a] {
                _mm256_cmp_pd(va, splat(k.vhi[a]), _CMP_LE_OQ)
            } else {
                _mm256_cmp_pd(va, splat(k.vhi[a]), _CMP_LT_OQ)
            };
            mask = _mm256_and_pd(mask, _mm256_and_pd(lo, hi));
        }
        if _mm256_movemask_pd(mask) == 0 {
            i += 4;
            continue;
        }
        let (ix, sx, fx) = axis(v[0], k.global[0], k.origin[0], k.dims[0]);
        let (iy, sy, fy) = axis(v[1], k.global[1], k.origin[1], k.dims[1]);
        let (iz, sz, fz) = axis(v[2], k.global[2], k.origin[2], k.dims[2]);
        // The brick of the lower neighbour, from the grid's origin.
        if !k.empty.is_empty() {
            let off = |l: __m128i, held_origin: usize, grid_origin: usize| {
                _mm_srli_epi32(
                    _mm_add_epi32(l, _mm_set1_epi32((held_origin - grid_origin) as i32)),
                    BRICK.trailing_zeros() as i32,
                )
            };
            let (cx, cy, cz) = (
                off(ix, k.origin[0], k.brick_origin[0]),
                off(iy, k.origin[1], k.brick_origin[1]),
                off(iz, k.origin[2], k.brick_origin[2]),
            );
            let b = _mm_add_epi32(
                cx,
                _mm_mullo_epi32(
                    _mm_set1_epi32(bx),
                    _mm_add_epi32(cy, _mm_mullo_epi32(_mm_set1_epi32(by), cz)),
                ),
            );
            let e = _mm_i32gather_epi32::<4>(k.empty.as_ptr(), b);
            let full = _mm256_cvtepi32_pd(e);
            mask = _mm256_and_pd(mask, _mm256_cmp_pd(full, splat(0.0), _CMP_EQ_OQ));
            if _mm256_movemask_pd(mask) == 0 {
                i += 4;
                continue;
            }
        }
        n += _mm256_movemask_pd(mask).count_ones() as u64;
        // Trilinear: eight gathers around the lower neighbour.
        let sy = _mm_mullo_epi32(sy, _mm_set1_epi32(dx));
        let sz = _mm_mullo_epi32(sz, _mm_set1_epi32(dx * dy));
        let b0 = _mm_add_epi32(
            ix,
            _mm_mullo_epi32(
                _mm_set1_epi32(dx),
                _mm_add_epi32(iy, _mm_mullo_epi32(_mm_set1_epi32(dy), iz)),
            ),
        );
        let g = |o: __m128i| {
            _mm256_cvtps_pd(_mm_i32gather_ps::<4>(k.data.as_ptr(), _mm_add_epi32(b0, o)))
        };
        let z0 = _mm_setzero_si128();
        let lerp = |a: __m256d, b: __m256d, f: __m256d| _mm256_fmadd_pd(f, _mm256_sub_pd(b, a), a);
        let sxy = _mm_add_epi32(sx, sy);
        let c00 = lerp(g(z0), g(sx), fx);
        let c10 = lerp(g(sy), g(sxy), fx);
        let c01 = lerp(g(sz), g(_mm_add_epi32(sx, sz)), fx);
        let c11 = lerp(g(_mm_add_epi32(sy, sz)), g(_mm_add_epi32(sxy, sz)), fx);
        let d = lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
        // Classification: the segment from the table, then a step or two.
        let lut = (k.start.len() - 1) as f64;
        let bin = _mm256_cvttpd_epi32(_mm256_min_pd(
            _mm256_mul_pd(d, splat(lut + 1.0)),
            splat(lut),
        ));
        let mut j = _mm_i32gather_epi32::<4>(k.start.as_ptr(), bin);
        for _ in 0..k.xs.len() {
            let next = _mm256_i32gather_pd::<8>(k.xs.as_ptr(), _mm_add_epi32(j, _mm_set1_epi32(1)));
            let adv = _mm256_cmp_pd(next, d, _CMP_LE_OQ);
            if _mm256_movemask_pd(adv) == 0 {
                break;
            }
            j = _mm_sub_epi32(j, narrow(adv));
        }
        let x_j = _mm256_i32gather_pd::<8>(k.xs.as_ptr(), j);
        let below = _mm256_cmp_pd(d, splat(k.xs[0]), _CMP_LE_OQ);
        let tt = _mm256_andnot_pd(below, _mm256_sub_pd(d, x_j));
        let alpha = _mm256_fmadd_pd(
            _mm256_i32gather_pd::<8>(k.slope.as_ptr(), j),
            tt,
            _mm256_i32gather_pd::<8>(k.alpha0.as_ptr(), j),
        );
        let opaque = _mm256_and_pd(mask, _mm256_cmp_pd(alpha, splat(0.0), _CMP_GT_OQ));
        if _mm256_movemask_pd(opaque) != 0 {
            // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ): T ← T·(1 − A)^e.
            let upd = _mm256_mul_pd(t, transmit4(alpha, exponent));
            _mm256_storeu_pd(tptr, _mm256_blendv_pd(t, upd, opaque));
        }
        i += 4;
    }
    if i <= x1 {
        n += scalar_tail(row, i, x1);
    }
    n
}
