//! The row loops of both passes on AVX2 + FMA, four samples at a time in
//! double precision: the same arithmetic as the scalar loops (positions,
//! ownership, the empty-brick test, trilinear sampling, classification,
//! `(1 − A)^e`, the light-buffer lookup, compositing), with gathers for the
//! voxels (the rows of `f32` densities) and tables. Also the kernels'
//! shared view of a region ([`LightKernel`], [`EyeRow`]) and the pieces
//! [`crate::simd256`] reuses. Since the AVX2 block kernels these loops run
//! only where those cannot: indices past 32 bits in the bricked copy, or a
//! block longer than they take.

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;
use tvr_scene::DVec3;

use crate::field::BRICK;
use crate::passes::{
    Pixels, RayRow, EXP_SERIES, EXP_SMALL, LN_SMALL, LOG_SERIES, SMALL_A, SMALL_E,
};

/// What the kernel reads, laid out for gathers.
///
/// The vector kernels read it by gathers, which check no bounds, so they
/// need it as `Ctx::kernel` and the ceiling's sampler build it:
/// - `data`: the `dims` held voxels, `i` fastest, densities in `[0, 1]`;
/// - `empty`: none, or a flag per brick of `bricks`, the grid of the held
///   voxels (`brick_grid(dims)`, with `brick_origin` = `origin`);
/// - `bricked`, `bricked16`: none, or the held voxels' [`crate::Bricks`]
///   copy on that grid;
/// - the owned box (`vlo`, `vhi`, `closed`) only holds samples whose
///   neighbours are held voxels;
/// - `xs` (ending in `+∞`), `alpha0`, `slope`, `start`: tables as
///   `Classifier::alpha_tables` gives them.
pub(crate) struct LightKernel<'a> {
    /// Held densities.
    pub data: &'a [f32],
    /// The same in bricks ([`crate::Bricks`]; both empty: none), as `f32`
    /// densities or as `u16` numerators of density `q·inv_levels`.
    pub bricked: &'a [f32],
    pub bricked16: &'a [u16],
    pub inv_levels: f64,
    /// Held voxels, and their global index origin.
    pub dims: [usize; 3],
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub global: [usize; 3],
    /// Per brick, 1 if of zero opacity (empty when not skipping).
    pub empty: &'a [i32],
    /// Bricks along each axis ([`crate::field::brick_grid`]): the grid of
    /// `empty` and of the bricked copy.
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
    /// The owned box's exclusive top along axis `a`: `vhi`, or the next
    /// float above it where the top is closed (`x ≤ vhi` is `x < next_up(vhi)`
    /// for every finite `x`), so the vector kernels test ownership with one
    /// compare and no branch per axis.
    #[inline(always)]
    pub(crate) fn owned_below(&self, a: usize) -> f64 {
        if self.closed[a] {
            self.vhi[a].next_up()
        } else {
            self.vhi[a]
        }
    }

    /// Whether the kernel's 32-bit indices reach every voxel and table.
    pub fn fits(&self) -> bool {
        self.data.len() < (1 << 31) && self.empty.len() < (1 << 31)
    }

    /// Densities at four voxel indices `v` for the lanes of `mask` that the
    /// region owns, and the mask less the lanes it does not own or that lie
    /// in empty bricks; `None` when no lane is left.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `self.fits()`, and `self` must be as
    /// [`LightKernel`] says.
    #[inline(always)]
    pub(crate) unsafe fn owned_density4(
        &self,
        v: [__m256d; 3],
        mut mask: __m256d,
    ) -> Option<(__m256d, __m256d)> {
        // SAFETY: the caller guarantees AVX2 and FMA and `density4`'s
        // conditions, which are this function's.
        unsafe {
            for (a, &va) in v.iter().enumerate() {
                let lo = _mm256_cmp_pd(va, splat(self.vlo[a]), _CMP_GE_OQ);
                let hi = _mm256_cmp_pd(va, splat(self.owned_below(a)), _CMP_LT_OQ);
                mask = _mm256_and_pd(mask, _mm256_and_pd(lo, hi));
            }
            if _mm256_movemask_pd(mask) == 0 {
                return None;
            }
            self.density4(v, mask)
        }
    }

    /// Densities at four voxel indices `v` for the lanes of `mask`, and the
    /// mask less the lanes in empty bricks; `None` when no lane is left.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `self.fits()`, and `self` must be as
    /// [`LightKernel`] says.
    #[inline(always)]
    pub(crate) unsafe fn density4(
        &self,
        v: [__m256d; 3],
        mut mask: __m256d,
    ) -> Option<(__m256d, __m256d)> {
        // SAFETY: the caller guarantees AVX2 and FMA and a kernel as
        // `LightKernel` says: `axis` clamps every lane's voxels into the held
        // grid, which `data` holds, so their bricks are in `empty`'s grid,
        // and `fits()` keeps the `i32` indices from overflowing.
        unsafe {
            let (dx, dy) = (self.dims[0] as i32, self.dims[1] as i32);
            let (ix, sx, fx) = axis(v[0], self.global[0], self.origin[0], self.dims[0]);
            let (iy, sy, fy) = axis(v[1], self.global[1], self.origin[1], self.dims[1]);
            let (iz, sz, fz) = axis(v[2], self.global[2], self.origin[2], self.dims[2]);
            // The brick of the lower neighbour, from the grid's origin.
            if !self.empty.is_empty() {
                let off = |l: __m128i, held_origin: usize, grid_origin: usize| {
                    _mm_srli_epi32(
                        _mm_add_epi32(l, _mm_set1_epi32((held_origin - grid_origin) as i32)),
                        BRICK.trailing_zeros() as i32,
                    )
                };
                let (cx, cy, cz) = (
                    off(ix, self.origin[0], self.brick_origin[0]),
                    off(iy, self.origin[1], self.brick_origin[1]),
                    off(iz, self.origin[2], self.brick_origin[2]),
                );
                let (bx, by) = (self.bricks[0] as i32, self.bricks[1] as i32);
                let b = _mm_add_epi32(
                    cx,
                    _mm_mullo_epi32(
                        _mm_set1_epi32(bx),
                        _mm_add_epi32(cy, _mm_mullo_epi32(_mm_set1_epi32(by), cz)),
                    ),
                );
                let e = _mm_i32gather_epi32::<4>(self.empty.as_ptr(), b);
                let full = _mm256_cvtepi32_pd(e);
                mask = _mm256_and_pd(mask, _mm256_cmp_pd(full, splat(0.0), _CMP_EQ_OQ));
                if _mm256_movemask_pd(mask) == 0 {
                    return None;
                }
            }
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
                _mm256_cvtps_pd(_mm_i32gather_ps::<4>(
                    self.data.as_ptr(),
                    _mm_add_epi32(b0, o),
                ))
            };
            let z0 = _mm_setzero_si128();
            let lerp =
                |a: __m256d, b: __m256d, f: __m256d| _mm256_fmadd_pd(f, _mm256_sub_pd(b, a), a);
            let sxy = _mm_add_epi32(sx, sy);
            let c00 = lerp(g(z0), g(sx), fx);
            let c10 = lerp(g(sy), g(sxy), fx);
            let c01 = lerp(g(sz), g(_mm_add_epi32(sx, sz)), fx);
            let c11 = lerp(g(_mm_add_epi32(sy, sz)), g(_mm_add_epi32(sxy, sz)), fx);
            Some((lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz), mask))
        }
    }

    /// The classification segment `j` of four densities and `d − xs[j]`
    /// (0 at or below the first point).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA and `self` must be as [`LightKernel`]
    /// says.
    #[inline(always)]
    unsafe fn segment4(&self, d: __m256d) -> (__m128i, __m256d) {
        // SAFETY: the caller guarantees AVX2 and FMA; `bin` is clamped to
        // `0..=lut`, an index of `start`; `j` only steps
        // past starts at or below `d`, never past the final `+∞` of `xs`, so
        // `j` and `j + 1` stay in `xs`.
        unsafe {
            let lut = (self.start.len() - 1) as f64;
            // Clamped to [0, lut] both ways: a NaN lane gives `lut` (minpd
            // returns its second operand), a negative one 0, so the gather
            // stays in `start` even for densities below 0.
            let bin = _mm256_cvttpd_epi32(_mm256_max_pd(
                _mm256_min_pd(_mm256_mul_pd(d, splat(lut + 1.0)), splat(lut)),
                _mm256_setzero_pd(),
            ));
            let mut j = _mm_i32gather_epi32::<4>(self.start.as_ptr(), bin);
            for _ in 0..self.xs.len() {
                let next =
                    _mm256_i32gather_pd::<8>(self.xs.as_ptr(), _mm_add_epi32(j, _mm_set1_epi32(1)));
                let adv = _mm256_cmp_pd(next, d, _CMP_LE_OQ);
                if _mm256_movemask_pd(adv) == 0 {
                    break;
                }
                j = _mm_sub_epi32(j, narrow(adv));
            }
            let x_j = _mm256_i32gather_pd::<8>(self.xs.as_ptr(), j);
            let below = _mm256_cmp_pd(d, splat(self.xs[0]), _CMP_LE_OQ);
            (j, _mm256_andnot_pd(below, _mm256_sub_pd(d, x_j)))
        }
    }
}

/// `x` in all four lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn splat(x: f64) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_set1_pd(x) }
}

/// `(1 − A)^e` for four opacities, as the scalar `transmit`: by its short
/// series where all four are small, else as `2^(e·log2(1 − A))` with its
/// polynomials, evaluated by Estrin's scheme (0 where `1 − A ≤ 0`). The
/// scalar code chooses sample by sample, so in a group of small and large
/// opacities the small ones differ from it by rounding (below 1e-13).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
pub(crate) unsafe fn transmit4(a: __m256d, e: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        // Four small opacities (soft tissue): the short series of the scalar
        // `transmit`, a third of the operations and no division.
        let small = _mm256_and_pd(
            _mm256_cmp_pd(a, splat(SMALL_A), _CMP_LE_OQ),
            _mm256_cmp_pd(e, splat(SMALL_E), _CMP_LE_OQ),
        );
        if _mm256_movemask_pd(small) == 0xf {
            let mut s = splat(LN_SMALL[0]);
            for &c in &LN_SMALL[1..] {
                s = _mm256_fmadd_pd(s, a, splat(c));
            }
            // y = e·ln(1 − A) = −e·A·s
            let y = _mm256_sub_pd(_mm256_setzero_pd(), _mm256_mul_pd(e, _mm256_mul_pd(a, s)));
            let mut p = splat(EXP_SMALL[0]);
            for &c in &EXP_SMALL[1..] {
                p = _mm256_fmadd_pd(p, y, splat(c));
            }
            return p;
        }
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
        // The series in z² by Estrin's scheme, b₀ + b₁z² + z⁴(b₂ + b₃z²) +
        // z⁸(b₄ + b₅z²): three dependent steps after z⁸ instead of Horner's
        // five (see `exp_series`).
        let b = |i: usize| splat(LOG_SERIES[LOG_SERIES.len() - 1 - i]);
        let z4 = _mm256_mul_pd(z2, z2);
        let z8 = _mm256_mul_pd(z4, z4);
        let low = _mm256_fmadd_pd(b(1), z2, b(0));
        let mid = _mm256_fmadd_pd(b(3), z2, b(2));
        let high = _mm256_fmadd_pd(b(5), z2, b(4));
        let s = _mm256_fmadd_pd(high, z8, _mm256_fmadd_pd(mid, z4, low));
        let log2 = _mm256_fmadd_pd(_mm256_mul_pd(z, s), splat(std::f64::consts::LOG2_E), k);
        // exp2 of y = e·log2(x) ≤ 0.
        let y = _mm256_mul_pd(e, log2);
        let underflow = _mm256_cmp_pd(y, splat(-1022.0), _CMP_LT_OQ);
        let y = _mm256_max_pd(y, splat(-1022.0));
        const MAGIC: f64 = 6_755_399_441_055_744.0;
        let shifted = _mm256_add_pd(y, splat(MAGIC));
        let n = _mm256_sub_pd(shifted, splat(MAGIC));
        let t = _mm256_mul_pd(_mm256_sub_pd(y, n), splat(std::f64::consts::LN_2));
        let p = exp_series(t);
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
}

/// `Σ tⁱ/i!` to `t⁹` ([`EXP_SERIES`]) by Estrin's scheme: pairs
/// `aᵢ + aᵢ₊₁t`, joined by `t²`, then `t⁴` and `t⁸`, so the chain of
/// dependent operations is four steps after `t⁸` instead of Horner's nine.
/// On Zen 3 that took 3–5 % off a CT-head frame, though shortening the
/// rest of its chain gained nothing, and later probes found the kernels
/// bound by their vector operations rather than by chains
/// (docs/performance.md). Equal to Horner's rule up to rounding.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn exp_series(t: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let a = |i: usize| splat(EXP_SERIES[EXP_SERIES.len() - 1 - i]);
        let t2 = _mm256_mul_pd(t, t);
        let t4 = _mm256_mul_pd(t2, t2);
        let t8 = _mm256_mul_pd(t4, t4);
        let pair = |i: usize| _mm256_fmadd_pd(a(i + 1), t, a(i));
        let low = _mm256_fmadd_pd(pair(2), t2, pair(0));
        let mid = _mm256_fmadd_pd(pair(6), t2, pair(4));
        _mm256_fmadd_pd(pair(8), t8, _mm256_fmadd_pd(mid, t4, low))
    }
}

/// Lanes of a 4 × f64 mask as an `i32` mask of 4 lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
pub(crate) unsafe fn narrow(mask: __m256d) -> __m128i {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let m = _mm256_castpd_si256(mask);
        let packed = _mm256_permutevar8x32_epi32(m, _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7));
        _mm256_castsi256_si128(packed)
    }
}

/// Voxel index `v` per axis to (lower neighbour, step to the upper one,
/// fraction) in the held grid, clamped so every lane's index is valid.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn axis(v: __m256d, n: usize, origin: usize, held: usize) -> (__m128i, __m128i, __m256d) {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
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
}

/// The light row `x0..=x1` of `row`: texel `i`'s sample at voxel index
/// `base + i·step` updates `T ← T·(1 − α')`; the last texels that do not
/// fill four lanes go to `scalar_tail`. Returns samples evaluated.
///
/// # Safety
/// The CPU must have AVX2 and FMA, `k.fits()`, `k` as [`LightKernel`] says,
/// and `x1 < row.len()` unless `x0 > x1`.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn light_row(
    k: &LightKernel<'_>,
    row: &mut [f64],
    x0: usize,
    x1: usize,
    scalar_tail: &mut dyn FnMut(&mut [f64], usize, usize) -> u64,
) -> u64 {
    // SAFETY: the caller guarantees AVX2 and FMA, the kernel's conditions and
    // `x1 < row.len()`: each step loads and stores `row[i..i + 4]` with
    // `i + 3 ≤ x1`, and gathers `alpha0` and `slope` at the segments
    // `segment4` gives.
    unsafe {
        let (base, step, exponent) = (k.base, k.step, k.exponent);
        let mut n = 0u64;
        let mut i = x0;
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
            let Some((d, m)) = k.owned_density4(v, mask) else {
                i += 4;
                continue;
            };
            mask = m;
            n += _mm256_movemask_pd(mask).count_ones() as u64;
            let (j, tt) = k.segment4(d);
            let alpha = _mm256_fmadd_pd(
                _mm256_i32gather_pd::<8>(k.slope.as_ptr(), j),
                tt,
                _mm256_i32gather_pd::<8>(k.alpha0.as_ptr(), j),
            );
            let opaque = _mm256_and_pd(mask, _mm256_cmp_pd(alpha, splat(0.0), _CMP_GT_OQ));
            if _mm256_movemask_pd(opaque) != 0 {
                // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ): T ← T·(1 − A)^e.
                let upd = _mm256_mul_pd(t, transmit4(alpha, splat(exponent)));
                _mm256_storeu_pd(tptr, _mm256_blendv_pd(t, upd, opaque));
            }
            i += 4;
        }
        if i <= x1 {
            n += scalar_tail(row, i, x1);
        }
        n
    }
}

/// One slice of a block of light updates (the block kernels'
/// `light_block`): texel `i`'s sample at voxel index `base + i·step`, for
/// texels `x0..=x1` (`x0 > x1`: none).
#[derive(Clone, Copy)]
pub(crate) struct LightSlice {
    pub base: DVec3,
    pub x0: usize,
    pub x1: usize,
}

/// One slice of a block drawn by the block kernels' `eye_block`: its
/// plane's `c − eye·h`, its light buffer `T_k` and the pixels of the row it
/// covers (`x0 > x1`: none).
#[derive(Clone, Copy)]
pub(crate) struct BlockSlice<'a> {
    pub plane: f64,
    pub light: &'a [f64],
    pub x0: usize,
    pub x1: usize,
}

/// Lanes `0..n` of `W` as a bit mask (`n ≥ W`: all).
#[inline(always)]
pub(crate) fn lanes_below<const W: usize>(n: usize) -> u32 {
    (1u32 << n.min(W)) - 1
}

/// Lanes of the `W` pixels from `i` that lie in `x0..=x1`, as a bit mask.
#[inline(always)]
pub(crate) fn span_lanes<const W: usize>(i: usize, x0: usize, x1: usize) -> u32 {
    // Lanes [lo, hi) of the group, clamped to [0, W]; none when x0 > x1
    // (then hi ≤ lo). Without branches: it runs for every group and slice.
    let w = W as i64;
    let lo = (x0 as i64 - i as i64).clamp(0, w);
    let hi = (x1 as i64 + 1 - i as i64).clamp(0, w);
    ((1u64 << hi) - 1) as u32 & !((1u64 << lo) - 1) as u32
}

/// The eye pass's row loop: the sampler and tables of a [`LightKernel`]
/// plus what drawing a slice into a row of the eye buffer needs.
pub(crate) struct EyeRow<'a> {
    /// Sampling and the opacity tables.
    pub k: LightKernel<'a>,
    /// Colour at each segment start and its slope, R, G, B.
    pub rgb0: [&'a [f64]; 3],
    pub rgb_slope: [&'a [f64]; 3],
    /// The eye, world to voxel index `p·scale + offset`, the half vector
    /// and `c − eye·h`.
    pub eye: DVec3,
    pub scale: DVec3,
    pub offset: DVec3,
    pub h: DVec3,
    pub plane: f64,
    /// The row's rays.
    pub ray: RayRow,
    /// Pixels at or above this alpha are done.
    pub stop: f64,
    /// `k_a`, `k_d`; front to back or back to front.
    pub ka: f64,
    pub kd: f64,
    pub front_to_back: bool,
    /// The light buffer `T_k`, its resolution and frame (`e_x`, `e_y`, `a`).
    pub light: &'a [f64],
    pub res: usize,
    pub e_x: DVec3,
    pub e_y: DVec3,
    pub half_width: f64,
}

/// The scalar loop over pixels `a..=b` of a row, for the last pixels.
pub(crate) type EyeTail<'a> = dyn FnMut(&mut Pixels<'_>, usize, usize) -> u64 + 'a;

/// Draws slice plane `c` into pixels `x0..=x1` of a row, four at a time,
/// as the scalar loop does; the last pixels that do not fill four lanes go
/// to `scalar_tail`. Returns samples evaluated.
///
/// # Safety
/// The CPU must have AVX2 and FMA, `e.k.fits()`, `e.k` as [`LightKernel`]
/// says, the colour tables as long as its `alpha0`, and `e.light` must hold
/// `e.res²` texels.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn eye_row(
    e: &EyeRow<'_>,
    px: &mut Pixels<'_>,
    x0: usize,
    x1: usize,
    scalar_tail: &mut EyeTail<'_>,
) -> u64 {
    // SAFETY: the caller guarantees AVX2 and FMA, the kernel's conditions and
    // the tables' lengths; the planes are loaded and stored at `i..i + 4`
    // with `i + 3 ≤ x1` (`px.fits`, asserted), the tables gathered at the
    // segments `segment4` gives, and the light buffer at texel indices
    // clamped to `[0, R − 1]` per axis.
    unsafe {
        assert!(px.fits(x0, x1));
        let k = &e.k;
        let mut n = 0u64;
        let mut i = x0;
        let r1 = e.res as f64 - 1.0;
        let kk = e.res as f64 / (2.0 * e.half_width);
        while i + 3 <= x1 {
            let aptr = px.alpha.as_mut_ptr().add(i);
            let acc = _mm256_loadu_pd(aptr);
            let mut mask = _mm256_cmp_pd(acc, splat(e.stop), _CMP_LT_OQ);
            // The unnormalised ray D = d0 + x·dx meets plane x·h = c at
            // eye + t·D, t = (c − eye·h)/(D·h).
            let c = (i + e.ray.column) as f64;
            let x = _mm256_setr_pd(c, c + 1.0, c + 2.0, c + 3.0);
            let (d0, dx) = (e.ray.d0, e.ray.dx);
            let dir = [
                _mm256_fmadd_pd(x, splat(dx.x), splat(d0.x)),
                _mm256_fmadd_pd(x, splat(dx.y), splat(d0.y)),
                _mm256_fmadd_pd(x, splat(dx.z), splat(d0.z)),
            ];
            let dh = _mm256_fmadd_pd(
                dir[2],
                splat(e.h.z),
                _mm256_fmadd_pd(dir[1], splat(e.h.y), _mm256_mul_pd(dir[0], splat(e.h.x))),
            );
            let t = _mm256_div_pd(splat(e.plane), dh);
            mask = _mm256_and_pd(
                mask,
                _mm256_and_pd(
                    _mm256_cmp_pd(t, splat(f64::INFINITY), _CMP_LT_OQ),
                    _mm256_cmp_pd(t, splat(0.0), _CMP_GT_OQ),
                ),
            );
            if _mm256_movemask_pd(mask) == 0 {
                i += 4;
                continue;
            }
            let p = [
                _mm256_fmadd_pd(t, dir[0], splat(e.eye.x)),
                _mm256_fmadd_pd(t, dir[1], splat(e.eye.y)),
                _mm256_fmadd_pd(t, dir[2], splat(e.eye.z)),
            ];
            let v = [
                _mm256_fmadd_pd(p[0], splat(e.scale.x), splat(e.offset.x)),
                _mm256_fmadd_pd(p[1], splat(e.scale.y), splat(e.offset.y)),
                _mm256_fmadd_pd(p[2], splat(e.scale.z), splat(e.offset.z)),
            ];
            let Some((d, m)) = k.owned_density4(v, mask) else {
                i += 4;
                continue;
            };
            mask = m;
            n += _mm256_movemask_pd(mask).count_ones() as u64;
            let (j, tt) = k.segment4(d);
            let at = |base: &[f64], slope: &[f64]| {
                _mm256_fmadd_pd(
                    _mm256_i32gather_pd::<8>(slope.as_ptr(), j),
                    tt,
                    _mm256_i32gather_pd::<8>(base.as_ptr(), j),
                )
            };
            let a = at(k.alpha0, k.slope);
            let opaque = _mm256_and_pd(mask, _mm256_cmp_pd(a, splat(0.0), _CMP_GT_OQ));
            if _mm256_movemask_pd(opaque) == 0 {
                i += 4;
                continue;
            }
            let exps = _mm256_loadu_pd(px.exps.as_ptr().add(i));
            // α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)
            let alpha = _mm256_sub_pd(splat(1.0), transmit4(a, exps));
            // T_k by a bilinear lookup at p, indices clamped to [0, R − 1].
            let coord = |ax: DVec3| {
                let dot = _mm256_fmadd_pd(
                    p[2],
                    splat(ax.z),
                    _mm256_fmadd_pd(p[1], splat(ax.y), _mm256_mul_pd(p[0], splat(ax.x))),
                );
                _mm256_sub_pd(
                    _mm256_mul_pd(_mm256_add_pd(dot, splat(e.half_width)), splat(kk)),
                    splat(0.5),
                )
            };
            let (s, q) = (coord(e.e_x), coord(e.e_y));
            let (s0, q0) = (_mm256_floor_pd(s), _mm256_floor_pd(q));
            let (fs, fq) = (_mm256_sub_pd(s, s0), _mm256_sub_pd(q, q0));
            let clampi = |x: __m256d| {
                _mm256_cvttpd_epi32(_mm256_max_pd(_mm256_min_pd(x, splat(r1)), splat(0.0)))
            };
            let (i0, i1) = (clampi(s0), clampi(_mm256_add_pd(s0, splat(1.0))));
            let (j0, j1) = (clampi(q0), clampi(_mm256_add_pd(q0, splat(1.0))));
            let rr = _mm_set1_epi32(e.res as i32);
            let tex = |ii: __m128i, jj: __m128i| {
                _mm256_i32gather_pd::<8>(
                    e.light.as_ptr(),
                    _mm_add_epi32(ii, _mm_mullo_epi32(rr, jj)),
                )
            };
            let (t00, t10, t01, t11) = (tex(i0, j0), tex(i1, j0), tex(i0, j1), tex(i1, j1));
            let la = _mm256_fmadd_pd(fs, _mm256_sub_pd(t10, t00), t00);
            let lb = _mm256_fmadd_pd(fs, _mm256_sub_pd(t11, t01), t01);
            let tk = _mm256_fmadd_pd(fq, _mm256_sub_pd(lb, la), la);
            // Contribution α'·c·(k_a + k_d·T_k), composited with *over*.
            let w = _mm256_mul_pd(alpha, _mm256_fmadd_pd(splat(e.kd), tk, splat(e.ka)));
            let tr = if e.front_to_back {
                _mm256_sub_pd(splat(1.0), acc)
            } else {
                _mm256_sub_pd(splat(1.0), alpha)
            };
            let planes = [
                px.red.as_mut_ptr().add(i),
                px.green.as_mut_ptr().add(i),
                px.blue.as_mut_ptr().add(i),
            ];
            for (c, &ptr) in planes.iter().enumerate() {
                let src = _mm256_mul_pd(w, at(e.rgb0[c], e.rgb_slope[c]));
                let dst = _mm256_loadu_pd(ptr);
                let out = if e.front_to_back {
                    _mm256_fmadd_pd(tr, src, dst)
                } else {
                    _mm256_fmadd_pd(tr, dst, src)
                };
                _mm256_storeu_pd(ptr, _mm256_blendv_pd(dst, out, opaque));
            }
            let out = if e.front_to_back {
                _mm256_fmadd_pd(tr, alpha, acc)
            } else {
                _mm256_fmadd_pd(tr, acc, alpha)
            };
            _mm256_storeu_pd(aptr, _mm256_blendv_pd(acc, out, opaque));
            i += 4;
        }
        if i <= x1 {
            n += scalar_tail(px, i, x1);
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`transmit4`] on four lanes, for the tests.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn transmit_lanes(a: [f64; 4], e: [f64; 4]) -> [f64; 4] {
        // SAFETY: the caller guarantees AVX2 and FMA; the loads and the store
        // are of four-element arrays.
        unsafe {
            let mut out = [0.0; 4];
            let t = transmit4(_mm256_loadu_pd(a.as_ptr()), _mm256_loadu_pd(e.as_ptr()));
            _mm256_storeu_pd(out.as_mut_ptr(), t);
            out
        }
    }

    /// The vector `(1 − A)^e` is the scalar one up to rounding (1e-12: its
    /// polynomials by Estrin's scheme, the scalar's by Horner's rule), and
    /// within the scalar's 1e-9 of `powf`, from clear to opaque, with
    /// exponents from far below to far above one.
    #[test]
    fn transmit4_equals_the_scalar_transmittance() {
        if !crate::avx2_or_skip() {
            return;
        }
        let mut next = crate::uniforms();
        let (mut worst_scalar, mut worst_pow, mut worst_small) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..4000 {
            // Opacities evenly over [0, 1], ever closer to 1, or all four
            // small (the short series), up to its bounds.
            let a: [f64; 4] = std::array::from_fn(|l| match i % 3 {
                0 => ((4 * i + l) as f64 / 16000.0).min(1.0),
                1 => 1.0 - next().powi(8),
                _ => crate::passes::SMALL_A * [next(), 1.0][(i / 3 + l) % 7 / 6],
            });
            let e: [f64; 4] = std::array::from_fn(|l| match i % 3 {
                2 => crate::passes::SMALL_E * [next(), 1.0][(i / 3 + l) % 5 / 4],
                _ => 0.01 + 25.0 * next() * next(),
            });
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            let got = unsafe { transmit_lanes(a, e) };
            for l in 0..4 {
                let scalar = crate::passes::transmit(a[l], e[l]);
                let pow = (1.0 - a[l]).powf(e[l]);
                worst_scalar = worst_scalar.max((got[l] - scalar).abs() / scalar.max(1e-300));
                let off = (got[l] - pow).abs() / pow.max(1e-300);
                if i % 3 == 2 {
                    worst_small = worst_small.max(off);
                } else {
                    worst_pow = worst_pow.max(off);
                }
            }
        }
        assert!(worst_scalar < 1e-12, "against the scalar: {worst_scalar:e}");
        assert!(worst_pow < 1e-9, "against powf: {worst_pow:e}");
        assert!(worst_small < 1e-13, "small, against powf: {worst_small:e}");
        // SAFETY: as above.
        let ends = unsafe { transmit_lanes([0.0, 1.0, 1.5, 0.5], [2.0, 2.0, 2.0, 1.0]) };
        assert_eq!(ends, [1.0, 0.0, 0.0, 0.5]);
    }

    #[test]
    fn lane_masks_hold_exactly_the_lanes_in_range() {
        for i in 0..20 {
            for x0 in 0..24 {
                for x1 in 0..24 {
                    let want = |w: usize| -> u32 {
                        (0..w)
                            .filter(|l| (x0..=x1).contains(&(i + l)))
                            .map(|l| 1 << l)
                            .sum()
                    };
                    assert_eq!(span_lanes::<4>(i, x0, x1), want(4), "{i} {x0} {x1}");
                    assert_eq!(span_lanes::<8>(i, x0, x1), want(8), "{i} {x0} {x1}");
                }
            }
        }
        for n in 0..12usize {
            assert_eq!(lanes_below::<4>(n), (0..n.min(4)).map(|l| 1u32 << l).sum());
            assert_eq!(lanes_below::<8>(n), (0..n.min(8)).map(|l| 1u32 << l).sum());
        }
    }
}
