//! The row loops on AVX-512: eight samples per step in double precision,
//! the scalar loops' arithmetic up to rounding, with mask registers instead
//! of blends and branches, masked gathers (inactive lanes load nothing), no
//! scalar tail (the last step is masked). The voxels come from the bricked
//! copy ([`crate::Bricks`]) where there is one, else from the rows; the
//! curves' segments by permutes across registers (up to 32 segments) or
//! two lookups in a fine binning ([`crate::classify::Fine`]). Chosen at run
//! time where the CPU has AVX-512 F and VL.
//!
//! The render pass calls the block kernels, [`eye_block`] and
//! [`light_block`]: one visit of a row for up to eight slices, each pixel
//! or texel taking them in order with its state in registers; the light
//! pass and the per-slice fallbacks call [`light_row`].

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use crate::classify::{Few, Fine};
use crate::field::{APRON, BRICK};
use crate::passes::{Pixels, EXP_SERIES, LOG_SERIES, MAX_BLOCK};
use crate::simd::{lanes_below, span_lanes, BlockSlice, EyeRow, LightKernel, LightSlice};

/// `x` in all eight lanes.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn sp(x: f64) -> __m512d {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe { _mm512_set1_pd(x) }
}

/// `1/x` by the 14-bit estimate and two Newton steps (to within an ulp or
/// two, much cheaper than a division; NaN at `x = 0`).
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn recip(x: __m512d) -> __m512d {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe {
        let mut r = _mm512_rcp14_pd(x);
        for _ in 0..2 {
            r = _mm512_mul_pd(r, _mm512_fnmadd_pd(x, r, sp(2.0)));
        }
        r
    }
}

/// `i, i + 1, …, i + 7` as `f64` lanes.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn iota(i: usize) -> __m512d {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe { _mm512_add_pd(sp(i as f64), _mm512_setr_pd(0., 1., 2., 3., 4., 5., 6., 7.)) }
}

/// Voxel index `v` per axis to (lower neighbour, step to the upper one,
/// fraction) in the held grid, clamped so every lane's index is valid:
/// `crate::simd::axis` in eight lanes.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn axis8(v: __m512d, n: usize, origin: usize, held: usize) -> (__m256i, __m256i, __m512d) {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe {
        let nf = n as f64;
        let shifted = _mm512_min_pd(_mm512_max_pd(_mm512_add_pd(v, sp(1.0)), sp(0.0)), sp(nf));
        let fl = _mm512_sub_pd(
            _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(shifted),
            sp(1.0),
        );
        let frac = _mm512_sub_pd(v, fl);
        let i0 = _mm512_max_pd(fl, sp(0.0));
        let i1 = _mm512_min_pd(_mm512_add_pd(fl, sp(1.0)), sp(nf - 1.0));
        let o = sp(origin as f64);
        let hi = sp(held as f64 - 1.0);
        let l0 = _mm512_min_pd(_mm512_max_pd(_mm512_sub_pd(i0, o), sp(0.0)), hi);
        let l1 = _mm512_min_pd(_mm512_max_pd(_mm512_sub_pd(i1, o), sp(0.0)), hi);
        let l0i = _mm512_cvttpd_epi32(l0);
        let l1i = _mm512_cvttpd_epi32(l1);
        (l0i, _mm256_sub_epi32(l1i, l0i), frac)
    }
}

impl LightKernel<'_> {
    /// Whether these kernels can sample the held grid: 32-bit indices, and
    /// two voxels along x for the pair gathers of the rows.
    pub fn fits512(&self) -> bool {
        self.fits()
            && self.dims[0] >= 2
            && self.bricked.len() < (1 << 31)
            && self.bricked16.len() < (1 << 31)
    }

    /// Whether the sampler reads a bricked copy.
    pub fn has_bricks(&self) -> bool {
        !self.bricked.is_empty() || !self.bricked16.is_empty()
    }

    /// Densities at eight voxel indices `v` for the lanes of `m` the region
    /// owns outside empty bricks, and those lanes (`0`: none left).
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, VL, AVX2 and FMA, `self.fits512()`, and
    /// `self` must be as [`LightKernel`] says.
    #[inline(always)]
    unsafe fn owned_density8(&self, v: [__m512d; 3], mut m: __mmask8) -> (__m512d, __mmask8) {
        // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and the
        // kernel's conditions; the gathers read only owned lanes
        // (`bricked_density8` needs no more), whose voxels `axis8` clamps
        // into the held grid, so their bricks are in `empty`'s grid, and each
        // pair stays in its row of `data` (two voxels along x, `fits512`).
        unsafe {
            for (a, &va) in v.iter().enumerate() {
                m = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(m, va, sp(self.vlo[a]));
                m = if self.closed[a] {
                    _mm512_mask_cmp_pd_mask::<_CMP_LE_OQ>(m, va, sp(self.vhi[a]))
                } else {
                    _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, va, sp(self.vhi[a]))
                };
            }
            if m == 0 {
                return (sp(0.0), 0);
            }
            if self.has_bricks() {
                return self.bricked_density8(v, m);
            }
            let (dx, dy) = (self.dims[0] as i32, self.dims[1] as i32);
            let (ix, sx, fx) = axis8(v[0], self.global[0], self.origin[0], self.dims[0]);
            let (iy, sy, fy) = axis8(v[1], self.global[1], self.origin[1], self.dims[1]);
            let (iz, sz, fz) = axis8(v[2], self.global[2], self.origin[2], self.dims[2]);
            let set = _mm256_set1_epi32;
            // The voxels are read for every owned lane, empty brick or not, so
            // the reads need not wait for the flags (a chain of two gathers).
            let mut full = m;
            if !self.empty.is_empty() {
                // The brick of the lower neighbour, from the grid's origin.
                let off = |l: __m256i, held_origin: usize, grid_origin: usize| {
                    _mm256_srli_epi32::<{ BRICK.trailing_zeros() as i32 }>(_mm256_add_epi32(
                        l,
                        set((held_origin - grid_origin) as i32),
                    ))
                };
                let cx = off(ix, self.origin[0], self.brick_origin[0]);
                let cy = off(iy, self.origin[1], self.brick_origin[1]);
                let cz = off(iz, self.origin[2], self.brick_origin[2]);
                let (bx, by) = (self.bricks[0] as i32, self.bricks[1] as i32);
                let b = _mm256_add_epi32(
                    cx,
                    _mm256_mullo_epi32(
                        set(bx),
                        _mm256_add_epi32(cy, _mm256_mullo_epi32(set(by), cz)),
                    ),
                );
                let e = _mm256_mmask_i32gather_epi32::<4>(
                    _mm256_setzero_si256(),
                    m,
                    b,
                    self.empty.as_ptr(),
                );
                // No branch on the flags: it would wait for the gather, and
                // mispredict wherever empty and occupied bricks mix.
                full = _mm256_mask_cmpeq_epi32_mask(m, e, _mm256_setzero_si256());
            }
            // Trilinear from four gathers of voxel pairs (x, x + 1) as one
            // 64-bit element. Where the upper x neighbour is clamped onto the
            // lower one (step 0), the pair ending at it is read with fraction
            // 1 (or, at x = 0, the pair starting there with fraction 0), so no
            // pair reaches past the held row (`fits` needs two voxels in x).
            let clamped = _mm256_mask_cmpeq_epi32_mask(m, sx, _mm256_setzero_si256());
            let back = _mm256_mask_cmpgt_epi32_mask(clamped, ix, _mm256_setzero_si256());
            let ix = _mm256_mask_sub_epi32(ix, back, ix, set(1));
            let fx = _mm512_mask_mov_pd(fx, clamped, _mm512_maskz_mov_pd(back, sp(1.0)));
            let sy = _mm256_mullo_epi32(sy, set(dx));
            let sz = _mm256_mullo_epi32(sz, set(dx * dy));
            let b0 = _mm256_add_epi32(
                ix,
                _mm256_mullo_epi32(
                    set(dx),
                    _mm256_add_epi32(iy, _mm256_mullo_epi32(set(dy), iz)),
                ),
            );
            let d = self.data;
            let c00 = pairs32(d, b0, m, fx);
            let c10 = pairs32(d, _mm256_add_epi32(b0, sy), m, fx);
            let c01 = pairs32(d, _mm256_add_epi32(b0, sz), m, fx);
            let c11 = pairs32(d, _mm256_add_epi32(b0, _mm256_add_epi32(sy, sz)), m, fx);
            (lerp8(lerp8(c00, c10, fy), lerp8(c01, c11, fy), fz), full)
        }
    }
}

/// A curve segment per lane: 32-bit for gathers, or 64-bit for permutes
/// (when the curves have at most 32 segments).
#[derive(Clone, Copy)]
enum Seg {
    Gather(__m256i),
    Permute(__m512i),
}

/// Entry `i` of a 32-entry table per lane (only the first 16 unless
/// `wide`), by permutes across registers instead of memory gathers.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn lookup32(t: &[f64; 32], wide: bool, i: __m512i) -> __m512d {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA; the loads
    // read `t[0..32]`, inside the table.
    unsafe {
        let p = t.as_ptr();
        let lo = _mm512_permutex2var_pd(_mm512_loadu_pd(p), i, _mm512_loadu_pd(p.add(8)));
        if !wide {
            return lo;
        }
        let hi = _mm512_permutex2var_pd(_mm512_loadu_pd(p.add(16)), i, _mm512_loadu_pd(p.add(24)));
        _mm512_mask_blend_pd(_mm512_test_epi64_mask(i, _mm512_set1_epi64(16)), lo, hi)
    }
}

/// The segment of eight densities in a few segments: the number of
/// segment ends at or below `d`, by a binary search over `ends`.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn segment_few(few: &Few, d: __m512d) -> __m512i {
    // SAFETY: register operations and `lookup32` on `few.ends`, and the
    // caller guarantees AVX-512 F, VL, AVX2 and FMA.
    unsafe {
        let mut s = _mm512_setzero_si512();
        let steps: &[i64] = if few.wide {
            &[16, 8, 4, 2, 1]
        } else {
            &[8, 4, 2, 1]
        };
        for &step in steps {
            let probe = _mm512_add_epi64(s, _mm512_set1_epi64(step - 1));
            let end = lookup32(&few.ends, few.wide, probe);
            let up = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(d, end);
            s = _mm512_mask_add_epi64(s, up, s, _mm512_set1_epi64(step));
        }
        s
    }
}

/// `a + f·(b − a)` in eight lanes.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn lerp8(a: __m512d, b: __m512d, f: __m512d) -> __m512d {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe { _mm512_fmadd_pd(f, _mm512_sub_pd(b, a), a) }
}

/// Eight `f32` voxel pairs `(x, x + 1)` gathered as 64-bit elements at
/// `data + idx` (lanes of `m`), interpolated at fractions `fx`. (Functions
/// rather than closures: a closure that is not inlined would call every
/// intrinsic in it as a function.)
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, and `data[idx..idx + 2]`
/// must lie in `data` for every lane of `m`.
#[inline(always)]
unsafe fn pairs32(data: &[f32], idx: __m256i, m: __mmask8, fx: __m512d) -> __m512d {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and that
    // every lane of `m` reads `data[idx..idx + 2]`, inside `data`; the other
    // lanes read nothing.
    unsafe {
        let q = _mm512_mask_i32gather_epi64::<4>(
            _mm512_setzero_si512(),
            m,
            idx,
            data.as_ptr() as *const i64,
        );
        let lo = _mm512_cvtps_pd(_mm256_castsi256_ps(_mm512_cvtepi64_epi32(q)));
        let hi = _mm512_cvtps_pd(_mm256_castsi256_ps(_mm512_cvtepi64_epi32(
            _mm512_srli_epi64::<32>(q),
        )));
        lerp8(lo, hi, fx)
    }
}

/// Eight `u16` voxel pairs gathered as 32-bit elements, likewise.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, and `data[idx..idx + 2]`
/// must lie in `data` for every lane of `m`.
#[inline(always)]
unsafe fn pairs16(data: &[u16], idx: __m256i, m: __mmask8, fx: __m512d) -> __m512d {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and that
    // every lane of `m` reads `data[idx..idx + 2]`, inside `data`; the other
    // lanes read nothing.
    unsafe {
        let q = _mm256_mmask_i32gather_epi32::<2>(
            _mm256_setzero_si256(),
            m,
            idx,
            data.as_ptr() as *const i32,
        );
        let lo = _mm512_cvtepi32_pd(_mm256_and_si256(q, _mm256_set1_epi32(0xffff)));
        let hi = _mm512_cvtepi32_pd(_mm256_srli_epi32::<16>(q));
        lerp8(lo, hi, fx)
    }
}

/// Voxel index `v` along an axis to the held index of the lower neighbour
/// (held voxels from `origin` on, as an integer-valued `f64`) and the
/// fraction. The upper neighbour is the next stored voxel (the apron holds
/// it, clamped at the end). Below the first voxel centre both neighbours
/// are voxel 0, so the fraction is 0 there. Only for owned lanes (`v`
/// within `[−½, n − ½]`, whose neighbours the held grid has): the gathers
/// load nothing for the others, so their indices need no clamping.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn brick_axis(v: __m512d, origin: usize) -> (__m512d, __m512d) {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe {
        let fl = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(v);
        let inside = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(fl, sp(0.0));
        let frac = _mm512_maskz_sub_pd(inside, v, fl);
        let held = _mm512_sub_pd(_mm512_max_pd(fl, sp(0.0)), sp(origin as f64));
        (held, frac)
    }
}

/// A held index to its brick and its place in the brick, `(⌊i/B⌋, i mod B)`,
/// exact in `f64` (integers, and `1/B` a power of two).
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn split_brick(held: __m512d) -> (__m512d, __m512d) {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe {
        let b = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(
            _mm512_mul_pd(held, sp(1.0 / BRICK as f64)),
        );
        (b, _mm512_fnmadd_pd(b, sp(BRICK as f64), held))
    }
}

impl LightKernel<'_> {
    /// [`Self::owned_density8`] from the bricked copy, for owned lanes `m`.
    /// The indices are formed in `f64` (exact: integers far below 2^53) and
    /// converted once, cheaper than 32-bit multiplies.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, VL, AVX2 and FMA, `self.fits512()`,
    /// `self` as [`LightKernel`] says with a bricked copy, and `m` only lanes
    /// the region owns.
    #[inline(always)]
    unsafe fn bricked_density8(&self, v: [__m512d; 3], m: __mmask8) -> (__m512d, __mmask8) {
        // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, the
        // kernel's conditions and owned lanes `m`, whose lower neighbours are
        // held voxels: their bricks are in `empty`'s grid, and their pairs
        // (at `x, y, z < BRICK` in the brick) in the bricked copy. The
        // gathers read only the lanes of `m`.
        unsafe {
            let axis = |a: usize| brick_axis(v[a], self.origin[a]);
            let ((hx, fx), (hy, fy), (hz, fz)) = (axis(0), axis(1), axis(2));
            let ((bx, lx), (by, ly), (bz, lz)) =
                (split_brick(hx), split_brick(hy), split_brick(hz));
            let (nbx, nby) = (self.bricks[0] as f64, self.bricks[1] as f64);
            let brick = _mm512_fmadd_pd(_mm512_fmadd_pd(bz, sp(nby), by), sp(nbx), bx);
            let mut full = m;
            if !self.empty.is_empty() {
                let e = _mm256_mmask_i32gather_epi32::<4>(
                    _mm256_setzero_si256(),
                    m,
                    _mm512_cvttpd_epi32(brick),
                    self.empty.as_ptr(),
                );
                full = _mm256_mask_cmpeq_epi32_mask(m, e, _mm256_setzero_si256());
                // A quarter of the CT head's groups lie wholly in empty bricks:
                // leaving out their voxel reads pays for the wait on the flags
                // (unlike masking the reads per lane, which measured no gain).
                if full == 0 {
                    return (sp(0.0), 0);
                }
            }
            const A: i32 = APRON as i32;
            let a = A as f64;
            let local = _mm512_fmadd_pd(lz, sp(a * a), _mm512_fmadd_pd(ly, sp(a), lx));
            let base = _mm512_cvttpd_epi32(_mm512_fmadd_pd(brick, sp(a * a * a), local));
            let at = |o: i32| _mm256_add_epi32(base, _mm256_set1_epi32(o));
            let (i00, i10, i01, i11) = (base, at(A), at(A * A), at(A * A + A));
            if !self.bricked16.is_empty() {
                // Four gathers of u16 pairs (x, x + 1) as one 32-bit element,
                // and the density q/levels at the end.
                let d = &self.bricked16;
                let (c00, c10) = (pairs16(d, i00, m, fx), pairs16(d, i10, m, fx));
                let (c01, c11) = (pairs16(d, i01, m, fx), pairs16(d, i11, m, fx));
                let q = lerp8(lerp8(c00, c10, fy), lerp8(c01, c11, fy), fz);
                return (_mm512_mul_pd(q, sp(self.inv_levels)), full);
            }
            // Four gathers of f32 voxel pairs (x, x + 1) as one 64-bit element.
            let d = &self.bricked;
            let (c00, c10) = (pairs32(d, i00, m, fx), pairs32(d, i10, m, fx));
            let (c01, c11) = (pairs32(d, i01, m, fx), pairs32(d, i11, m, fx));
            (lerp8(lerp8(c00, c10, fy), lerp8(c01, c11, fy), fz), full)
        }
    }
}

/// Lanes of `m` whose density `d` may have non-zero opacity: outside the
/// curves' runs of zero opacity at either end, which would be dropped after
/// classifying them anyway.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn may_show(f: &Fine, d: __m512d, m: __mmask8) -> __mmask8 {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe {
        let m = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(m, d, sp(f.zero_below));
        _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, d, sp(f.zero_above))
    }
}

/// The curve segment of eight densities (lanes of `m`).
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, and `f` must be tables of
/// `Classifier::fine`.
#[inline(always)]
unsafe fn segment8(f: &Fine, d: __m512d, m: __mmask8) -> Seg {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and tables
    // of `Classifier::fine`: `bin` is clamped to `0..bins` (NaN to 0), an
    // index of `start` and `next`, and the walk through `ends` stops at its
    // final `+∞`; the gathers read only the lanes of `m`.
    unsafe {
        if let Some(few) = &f.few {
            return Seg::Permute(segment_few(few, d));
        }
        let top = f.bins as f64 - 1.0;
        let bin = _mm512_cvttpd_epi32(_mm512_min_pd(
            _mm512_max_pd(_mm512_mul_pd(d, sp(f.bins as f64)), sp(0.0)),
            sp(top),
        ));
        let one = _mm256_set1_epi32(1);
        let start =
            _mm256_mmask_i32gather_epi32::<4>(_mm256_setzero_si256(), m, bin, f.start.as_ptr());
        let next = _mm512_mask_i32gather_pd::<8>(sp(0.0), m, bin, f.next.as_ptr());
        let up = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(m, d, next);
        let mut s = _mm256_mask_add_epi32(start, up, start, one);
        if !f.exact {
            loop {
                let end = _mm512_mask_i32gather_pd::<8>(sp(f64::INFINITY), m, s, f.ends.as_ptr());
                let up = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(m, d, end);
                if up == 0 {
                    break;
                }
                s = _mm256_mask_add_epi32(s, up, s, one);
            }
        }
        Seg::Gather(s)
    }
}

/// Channel `c` of the curves at densities `d` in segments `s`.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, and `s` must come from
/// [`segment8`] on `f` with the same lanes `m`.
#[inline(always)]
unsafe fn channel8(f: &Fine, c: usize, s: Seg, d: __m512d, m: __mmask8) -> __m512d {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and `s` from
    // `segment8(f, _, m)`: the lookups are in registers, or masked gathers of
    // `f.c0[c]` and `f.slope[c]` at segments of `f`, in the lanes of `m`
    // only.
    unsafe {
        match (s, &f.few) {
            (Seg::Permute(i), Some(few)) => _mm512_fmadd_pd(
                lookup32(&few.slope[c], few.wide, i),
                d,
                lookup32(&few.c0[c], few.wide, i),
            ),
            (seg, _) => {
                let s = match seg {
                    Seg::Gather(s) => s,
                    Seg::Permute(i) => _mm512_cvtepi64_epi32(i),
                };
                _mm512_fmadd_pd(
                    _mm512_mask_i32gather_pd::<8>(sp(0.0), m, s, f.slope[c].as_ptr()),
                    d,
                    _mm512_mask_i32gather_pd::<8>(sp(0.0), m, s, f.c0[c].as_ptr()),
                )
            }
        }
    }
}

/// `(1 − A)^e` in eight lanes, as `2^(e·log2(1 − A))` with the scalar
/// code's polynomials (0 where `1 − A ≤ 0`).
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA.
#[inline(always)]
unsafe fn transmit8(a: __m512d, e: __m512d) -> __m512d {
    // SAFETY: register operations only, and the caller guarantees AVX-512 F,
    // VL, AVX2 and FMA.
    unsafe {
        let x = _mm512_sub_pd(sp(1.0), a);
        let positive = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(x, sp(0.0));
        let x = _mm512_mask_blend_pd(positive, sp(1.0), x);
        // log2: x = m·2^k, m in [√½, √2).
        let m = _mm512_getmant_pd::<_MM_MANT_NORM_1_2, _MM_MANT_SIGN_SRC>(x);
        let k = _mm512_getexp_pd(x);
        let big = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(m, sp(std::f64::consts::SQRT_2));
        let m = _mm512_mask_mul_pd(m, big, m, sp(0.5));
        let k = _mm512_mask_add_pd(k, big, k, sp(1.0));
        let z = _mm512_mul_pd(_mm512_sub_pd(m, sp(1.0)), recip(_mm512_add_pd(m, sp(1.0))));
        let z2 = _mm512_mul_pd(z, z);
        let mut s = sp(LOG_SERIES[0]);
        for &c in &LOG_SERIES[1..] {
            s = _mm512_fmadd_pd(s, z2, sp(c));
        }
        let log2 = _mm512_fmadd_pd(_mm512_mul_pd(z, s), sp(std::f64::consts::LOG2_E), k);
        // exp2 of y = e·log2(x) ≤ 0.
        let y = _mm512_mul_pd(e, log2);
        let keep = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(positive, y, sp(-1022.0));
        let y = _mm512_max_pd(y, sp(-1022.0));
        let n = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(y);
        let t = _mm512_mul_pd(_mm512_sub_pd(y, n), sp(std::f64::consts::LN_2));
        let mut p = sp(EXP_SERIES[0]);
        for &c in &EXP_SERIES[1..] {
            p = _mm512_fmadd_pd(p, t, sp(c));
        }
        _mm512_maskz_mov_pd(keep, _mm512_scalef_pd(p, n))
    }
}

/// Pixels or texels a row loop takes in one go: first the densities of
/// all of them (many independent gathers in flight, which hides the
/// latency of the voxel loads), then the rest.
const CHUNK: usize = 256;

/// The light row `x0..=x1` of `row`, eight texels a step: texel `i`'s
/// sample at voxel index `base + i·step` updates `T ← T·(1 − α')`.
/// Returns the samples evaluated.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, `k.fits512()`, `k` as
/// [`LightKernel`] says, and `f` its classifier's `fine()` tables.
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
pub(crate) unsafe fn light_row(
    k: &LightKernel<'_>,
    f: &Fine,
    row: &mut [f64],
    x0: usize,
    x1: usize,
) -> u64 {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and the
    // kernel's and tables' conditions; `row` is loaded and stored in lanes
    // below `c1 + 1 ≤ row.len()` (asserted), and `dens` read only for groups
    // the first loop wrote.
    unsafe {
        assert!(x1 < row.len() || x0 > x1);
        let (base, step) = (k.base, k.step);
        let e = sp(k.exponent);
        let mut n = 0u64;
        let mut dens = [MaybeUninit::<__m512d>::uninit(); CHUNK / 8];
        let mut masks = [0 as __mmask8; CHUNK / 8];
        let mut c0 = x0;
        while c0 <= x1 {
            let c1 = x1.min(c0 + CHUNK - 1);
            let groups = (c1 + 1 - c0).div_ceil(8);
            for g in 0..groups {
                let i = c0 + 8 * g;
                let lanes = lanes_below::<8>(c1 + 1 - i) as __mmask8;
                let iv = iota(i);
                let v = [
                    _mm512_fmadd_pd(iv, sp(step.x), sp(base.x)),
                    _mm512_fmadd_pd(iv, sp(step.y), sp(base.y)),
                    _mm512_fmadd_pd(iv, sp(step.z), sp(base.z)),
                ];
                let t = _mm512_maskz_loadu_pd(lanes, row.as_ptr().add(i));
                let m = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(lanes, t, sp(k.stop));
                let (d, m) = k.owned_density8(v, m);
                dens[g].write(d);
                n += m.count_ones() as u64;
                masks[g] = may_show(f, d, m);
            }
            for g in 0..groups {
                let m = masks[g];
                if m == 0 {
                    continue;
                }
                // SAFETY: written in the first loop for every group.
                let d = dens[g].assume_init();
                let s = segment8(f, d, m);
                let alpha = channel8(f, 3, s, d, m);
                let opaque = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, alpha, sp(0.0));
                if opaque != 0 {
                    // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ): T ← T·(1 − A)^e.
                    let tptr = row.as_mut_ptr().add(c0 + 8 * g);
                    let t = _mm512_maskz_loadu_pd(opaque, tptr);
                    let upd = _mm512_mul_pd(t, transmit8(alpha, e));
                    _mm512_mask_storeu_pd(tptr, opaque, upd);
                }
            }
            c0 = c1 + 1;
        }
        n
    }
}

/// Light updates of a block of slices over texels `a..=z` of one row,
/// eight texels a step, each texel taking the slices in order as
/// [`light_row`] does: from `T_k` in `src`, `T_{k+s+1}` is written into
/// `outs[s]` over all of `a..=z` (copied where slice `s` leaves a texel
/// alone). The transmittance stays in registers from slice to slice, and
/// the voxels the slices share are read while cached. Returns the samples
/// evaluated.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, `k.fits512()`, `k` as
/// [`LightKernel`] says, and `f` its classifier's `fine()` tables.
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
pub(crate) unsafe fn light_block(
    k: &LightKernel<'_>,
    f: &Fine,
    src: &[f64],
    outs: &mut [&mut [f64]],
    a: usize,
    z: usize,
    slices: &[LightSlice],
) -> u64 {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and the
    // kernel's and tables' conditions; `src` and the rows of `outs` are
    // loaded and stored in lanes below `c1 + 1 ≤ z + 1`, inside each
    // (asserted), and `dens` read only where the first loop set a mask.
    unsafe {
        assert!(slices.len() <= MAX_BLOCK && outs.len() == slices.len());
        assert!(z < src.len() && outs.iter().all(|o| o.len() == src.len()) || a > z);
        let (step, e) = (k.step, sp(k.exponent));
        let mut n = 0u64;
        const G: usize = BLOCK_CHUNK / 8;
        let mut dens = [[MaybeUninit::<__m512d>::uninit(); MAX_BLOCK]; G];
        let mut masks = [[0 as __mmask8; MAX_BLOCK]; G];
        let mut c0 = a;
        while c0 <= z {
            let c1 = z.min(c0 + BLOCK_CHUNK - 1);
            let groups = (c1 + 1 - c0).div_ceil(8);
            for g in 0..groups {
                let i = c0 + 8 * g;
                let lanes = lanes_below::<8>(c1 + 1 - i) as __mmask8;
                masks[g] = [0; MAX_BLOCK];
                // Texels stopped before the block; those stopped within it
                // are left alone in the second stage.
                let t = _mm512_maskz_loadu_pd(lanes, src.as_ptr().add(i));
                let lanes = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(lanes, t, sp(k.stop));
                if lanes == 0 {
                    continue;
                }
                let iv = iota(i);
                for (j, sl) in slices.iter().enumerate() {
                    let m = lanes & span_lanes::<8>(i, sl.x0, sl.x1) as __mmask8;
                    if m == 0 {
                        continue;
                    }
                    let v = [
                        _mm512_fmadd_pd(iv, sp(step.x), sp(sl.base.x)),
                        _mm512_fmadd_pd(iv, sp(step.y), sp(sl.base.y)),
                        _mm512_fmadd_pd(iv, sp(step.z), sp(sl.base.z)),
                    ];
                    let (d, m) = k.owned_density8(v, m);
                    n += m.count_ones() as u64;
                    dens[g][j].write(d);
                    masks[g][j] = may_show(f, d, m);
                }
            }
            for g in 0..groups {
                let i = c0 + 8 * g;
                let lanes = lanes_below::<8>(c1 + 1 - i) as __mmask8;
                let mut t = _mm512_maskz_loadu_pd(lanes, src.as_ptr().add(i));
                for (j, out) in outs.iter_mut().enumerate() {
                    let m = masks[g][j];
                    if m != 0 {
                        let m = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(m, t, sp(k.stop));
                        // SAFETY: written in the first loop wherever the mask is set.
                        let d = dens[g][j].assume_init();
                        let s = segment8(f, d, m);
                        let alpha = channel8(f, 3, s, d, m);
                        let opaque = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, alpha, sp(0.0));
                        if opaque != 0 {
                            // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ): T ← T·(1 − A)^e.
                            t = _mm512_mask_mul_pd(t, opaque, t, transmit8(alpha, e));
                        }
                    }
                    _mm512_mask_storeu_pd(out.as_mut_ptr().add(i), lanes, t);
                }
            }
            c0 = c1 + 1;
        }
        n
    }
}

/// Pixels one step of [`eye_block`] takes over all its slices.
const BLOCK_CHUNK: usize = 64;

/// Draws slice planes into an eye-buffer row, eight pixels a step, each
/// pixel taking the slices in order as the scalar loop does (same
/// arithmetic, up to rounding). Several slices in one go keep a pixel's
/// colour in registers from slice to slice and read the voxels they share
/// once while they are in cache. Returns the samples evaluated.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, `e.k.fits512()`, `e.k` as
/// [`LightKernel`] says, `f` its classifier's `fine()` tables, at most
/// [`MAX_BLOCK`] slices, each light buffer `e.res²` texels.
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
pub(crate) unsafe fn eye_block(
    e: &EyeRow<'_>,
    f: &Fine,
    px: &mut Pixels<'_>,
    slices: &[BlockSlice<'_>],
) -> u64 {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and the
    // kernel's and tables' conditions; the planes are loaded and stored in
    // lanes below `c1 + 1 ≤ x1 + 1` (`px.fits`, asserted), the light buffers
    // (`e.res²` texels, asserted) gathered at texel indices clamped into
    // them, and `dens` and `ts` read only where the first loop set a mask.
    unsafe {
        let live = || slices.iter().filter(|s| s.x0 <= s.x1);
        let (Some(x0), Some(x1)) = (live().map(|s| s.x0).min(), live().map(|s| s.x1).max()) else {
            return 0;
        };
        assert!(px.fits(x0, x1) && slices.len() <= MAX_BLOCK);
        assert!(slices.iter().all(|s| s.light.len() == e.res * e.res));
        let k = &e.k;
        let mut n = 0u64;
        let r1 = e.res as f64 - 1.0;
        let kk = e.res as f64 / (2.0 * e.half_width);
        // Pixel x's unnormalised ray D = d0 + x·dx meets plane x·h = c at
        // p = eye + t·D, t = (c − eye·h)/(D·h). Everything the row needs of p
        // is affine in p, so of the form A + t·(B + x·C) with A, B, C per row:
        // D·h, the voxel index p·scale + offset, and the light buffer's
        // continuous texel coordinates ((p·e + a)·R/(2a) − ½ for e = e_x, e_y).
        let (d0, dx) = (e.ray.d0, e.ray.dx);
        let (h0, hx) = (d0.dot(e.h), dx.dot(e.h));
        let v0 = e.eye * e.scale + e.offset;
        let (vd0, vdx) = (d0 * e.scale, dx * e.scale);
        let texel = |ax: tvr_scene::DVec3| {
            (
                (e.eye.dot(ax) + e.half_width) * kk - 0.5,
                kk * d0.dot(ax),
                kk * dx.dot(ax),
            )
        };
        let (tx, ty) = (texel(e.e_x), texel(e.e_y));
        const G: usize = BLOCK_CHUNK / 8;
        let mut dens = [[MaybeUninit::<__m512d>::uninit(); MAX_BLOCK]; G];
        let mut ts = [[MaybeUninit::<__m512d>::uninit(); MAX_BLOCK]; G];
        let mut masks = [[0 as __mmask8; MAX_BLOCK]; G];
        let mut c0 = x0;
        while c0 <= x1 {
            let c1 = x1.min(c0 + BLOCK_CHUNK - 1);
            let groups = (c1 + 1 - c0).div_ceil(8);
            // Densities (and ray parameters) of every pixel and slice first.
            for g in 0..groups {
                let i = c0 + 8 * g;
                let lanes = lanes_below::<8>(c1 + 1 - i) as __mmask8;
                masks[g] = [0; MAX_BLOCK];
                let acc = _mm512_maskz_loadu_pd(lanes, px.alpha.as_ptr().add(i));
                // Pixels done before the block; those done within it are
                // stopped in the second stage.
                let lanes = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, acc, sp(e.stop));
                if lanes == 0 {
                    continue;
                }
                let x = iota(i + e.ray.column);
                let inv_dh = recip(_mm512_fmadd_pd(x, sp(hx), sp(h0)));
                let along = |b: f64, c: f64| _mm512_fmadd_pd(x, sp(c), sp(b));
                let dv = [
                    along(vd0.x, vdx.x),
                    along(vd0.y, vdx.y),
                    along(vd0.z, vdx.z),
                ];
                for (j, sl) in slices.iter().enumerate() {
                    let m = lanes & span_lanes::<8>(i, sl.x0, sl.x1) as __mmask8;
                    if m == 0 {
                        continue;
                    }
                    let t = _mm512_mul_pd(sp(sl.plane), inv_dh);
                    let m = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, t, sp(0.0));
                    let m = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, t, sp(f64::INFINITY));
                    if m == 0 {
                        continue;
                    }
                    let v = [
                        _mm512_fmadd_pd(t, dv[0], sp(v0.x)),
                        _mm512_fmadd_pd(t, dv[1], sp(v0.y)),
                        _mm512_fmadd_pd(t, dv[2], sp(v0.z)),
                    ];
                    let (d, m) = k.owned_density8(v, m);
                    n += m.count_ones() as u64;
                    dens[g][j].write(d);
                    ts[g][j].write(t);
                    masks[g][j] = may_show(f, d, m);
                }
            }
            for g in 0..groups {
                if masks[g].iter().all(|&m| m == 0) {
                    continue;
                }
                let at = c0 + 8 * g;
                let lanes = lanes_below::<8>(c1 + 1 - at) as __mmask8;
                let x = iota(at + e.ray.column);
                let exps = _mm512_maskz_loadu_pd(lanes, px.exps.as_ptr().add(at));
                let planes = [
                    px.red.as_mut_ptr().add(at),
                    px.green.as_mut_ptr().add(at),
                    px.blue.as_mut_ptr().add(at),
                    px.alpha.as_mut_ptr().add(at),
                ];
                // The pixels' colour and alpha stay in registers over the slices.
                let mut acc = planes.map(|p| _mm512_maskz_loadu_pd(lanes, p));
                for (j, sl) in slices.iter().enumerate() {
                    let m = masks[g][j];
                    if m == 0 {
                        continue;
                    }
                    // Stopped by an earlier slice of the block?
                    let m = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, acc[3], sp(e.stop));
                    // SAFETY: written in the first loop wherever the mask is set.
                    let d = dens[g][j].assume_init();
                    let s = segment8(f, d, m);
                    let a = channel8(f, 3, s, d, m);
                    let m = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, a, sp(0.0));
                    if m == 0 {
                        continue;
                    }
                    // α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)
                    let alpha = _mm512_sub_pd(sp(1.0), transmit8(a, exps));
                    // T_k by a bilinear lookup, indices clamped to [0, R − 1].
                    let t = ts[g][j].assume_init();
                    let coord = |(a, b, c): (f64, f64, f64)| {
                        _mm512_fmadd_pd(t, _mm512_fmadd_pd(x, sp(c), sp(b)), sp(a))
                    };
                    let (s_, q) = (coord(tx), coord(ty));
                    let floor = |x: __m512d| {
                        _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(x)
                    };
                    let (s0, q0) = (floor(s_), floor(q));
                    let (fs, fq) = (_mm512_sub_pd(s_, s0), _mm512_sub_pd(q, q0));
                    let clamp = |x: __m512d| _mm512_max_pd(_mm512_min_pd(x, sp(r1)), sp(0.0));
                    let (i0, i1) = (clamp(s0), clamp(_mm512_add_pd(s0, sp(1.0))));
                    // Rows j·R as integer-valued f64, exact (far below 2^53).
                    let row = |q: __m512d| _mm512_mul_pd(clamp(q), sp(e.res as f64));
                    let (j0, j1) = (row(q0), row(_mm512_add_pd(q0, sp(1.0))));
                    let tex = |ii: __m512d, jj: __m512d| {
                        _mm512_mask_i32gather_pd::<8>(
                            sp(0.0),
                            m,
                            _mm512_cvttpd_epi32(_mm512_add_pd(ii, jj)),
                            sl.light.as_ptr(),
                        )
                    };
                    let (t00, t10, t01, t11) = (tex(i0, j0), tex(i1, j0), tex(i0, j1), tex(i1, j1));
                    let la = _mm512_fmadd_pd(fs, _mm512_sub_pd(t10, t00), t00);
                    let lb = _mm512_fmadd_pd(fs, _mm512_sub_pd(t11, t01), t01);
                    let tk = _mm512_fmadd_pd(fq, _mm512_sub_pd(lb, la), la);
                    // Contribution α'·c·(k_a + k_d·T_k), composited with *over*.
                    let wgt = _mm512_mul_pd(alpha, _mm512_fmadd_pd(sp(e.kd), tk, sp(e.ka)));
                    let tr = if e.front_to_back {
                        _mm512_sub_pd(sp(1.0), acc[3])
                    } else {
                        _mm512_sub_pd(sp(1.0), alpha)
                    };
                    for (c, dst) in acc.iter_mut().take(3).enumerate() {
                        let src = _mm512_mul_pd(wgt, channel8(f, c, s, d, m));
                        let out = if e.front_to_back {
                            _mm512_fmadd_pd(tr, src, *dst)
                        } else {
                            _mm512_fmadd_pd(tr, *dst, src)
                        };
                        *dst = _mm512_mask_mov_pd(*dst, m, out);
                    }
                    let out = if e.front_to_back {
                        _mm512_fmadd_pd(tr, alpha, acc[3])
                    } else {
                        _mm512_fmadd_pd(tr, acc[3], alpha)
                    };
                    acc[3] = _mm512_mask_mov_pd(acc[3], m, out);
                }
                for (p, v) in planes.into_iter().zip(acc) {
                    _mm512_mask_storeu_pd(p, lanes, v);
                }
            }
            c0 = c1 + 1;
        }
        n
    }
}

/// One row of the ceiling's samples (see `ceiling.rs`), eight at a time
/// through the passes' sampler: voxel indices `first + i·step` clamped to
/// the grid, `i < n` (the last `n mod 8` left out); returns their sum and
/// how many it took.
///
/// # Safety
/// The CPU must have AVX-512 F, VL, AVX2 and FMA, `k.fits512()`, and `k` as
/// [`LightKernel`] says.
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
pub(crate) unsafe fn sample_row(
    k: &LightKernel<'_>,
    first: tvr_scene::DVec3,
    step: tvr_scene::DVec3,
    n: usize,
) -> (f64, usize) {
    // SAFETY: the caller guarantees AVX-512 F, VL, AVX2 and FMA, and the
    // kernel's conditions, which `owned_density8` needs.
    unsafe {
        let m = n as f64;
        let (lo, hi) = (sp(-0.5), sp(m - 0.5));
        let mut sum = sp(0.0);
        let mut i = 0;
        while i + 7 < n {
            let iv = iota(i);
            let at = |o: f64, d: f64| {
                _mm512_min_pd(_mm512_max_pd(_mm512_fmadd_pd(iv, sp(d), sp(o)), lo), hi)
            };
            let v = [
                at(first.x, step.x),
                at(first.y, step.y),
                at(first.z, step.z),
            ];
            let (d, _) = k.owned_density8(v, 0xff);
            sum = _mm512_add_pd(sum, d);
            i += 8;
        }
        (_mm512_reduce_add_pd(sum), i)
    }
}
