//! The row loops on AVX2 + FMA, for CPUs without AVX-512 (AMD Zen 1–3,
//! Intel client cores): [`eye_block`], [`light_block`] and [`light_row`]
//! of [`crate::simd512`], four samples per step in double precision, the
//! same arithmetic up to rounding. Masks are vector lanes (all bits set)
//! in registers and 4-bit masks in the stage arrays; masked gathers load
//! nothing for inactive lanes, as on AVX-512. The voxels come from the
//! bricked copy ([`crate::Bricks`]) by four gathers of voxel pairs a
//! sample where there is one, else by the eight gathers of
//! [`crate::simd`]'s row sampler. The block kernels sample two groups of
//! four at once from the `u16` copy: brick and voxel indices in eight
//! `i32` lanes and eight-wide gathers, the interpolation in `f64` per
//! group (bit-identical to one group at a time, and 7 % faster a CT-head
//! frame on Zen 3, whose `f64` index arithmetic cost more than the
//! gathers' count suggests). The curves' segments by compares in
//! registers (up to 16 of the segments a classified sample can fall in,
//! [`crate::classify::Fine::shown`]; a curve constant over them takes no
//! lookup) or the fine binning's two lookups ([`crate::classify::Fine`]).

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use crate::classify::{Few, Fine};
use crate::field::{APRON, BRICK};
use crate::passes::{Pixels, MAX_BLOCK};
use crate::simd::{lanes_below, narrow, transmit4, BlockSlice, EyeRow, LightKernel, LightSlice};

/// `x` in all four lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn sp(x: f64) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_set1_pd(x) }
}

/// Lanes of 4-bit mask `b` as a vector mask.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn expand(b: u8) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let bits = _mm256_setr_epi64x(1, 2, 4, 8);
        let set = _mm256_and_si256(_mm256_set1_epi64x(b as i64), bits);
        _mm256_castsi256_pd(_mm256_cmpeq_epi64(set, bits))
    }
}

/// A vector mask as a 4-bit mask.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn bits(m: __m256d) -> u8 {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_movemask_pd(m) as u8 }
}

/// Lanes of `m` where `a op b`.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn cmp<const OP: i32>(m: __m256d, a: __m256d, b: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_and_pd(m, _mm256_cmp_pd::<OP>(a, b)) }
}

/// Lanes whose index `iv` lies in `x0..=x1` (none where `x0 > x1`), as
/// [`span_lanes`] in vector lanes: two compares instead of the scalar
/// mask and its expansion, for every group and slice. The bounds come as
/// `f64`, converted once a block ([`span_bounds`]): without AVX-512 a
/// `usize` takes six instructions to convert.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn span_mask(iv: __m256d, (x0, x1): (f64, f64)) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let lo = _mm256_cmp_pd::<_CMP_GE_OQ>(iv, sp(x0));
        _mm256_and_pd(lo, _mm256_cmp_pd::<_CMP_LE_OQ>(iv, sp(x1)))
    }
}

/// A block's slice that covers the columns `x0..=x1` of its row.
trait Span {
    fn span(&self) -> (usize, usize);
}

impl Span for LightSlice {
    fn span(&self) -> (usize, usize) {
        (self.x0, self.x1)
    }
}

impl Span for BlockSlice<'_> {
    fn span(&self) -> (usize, usize) {
        (self.x0, self.x1)
    }
}

/// The column spans of a block's slices as `f64`, for [`span_mask`] (slots
/// past the slices unused). A loop, not an iterator adaptor with a closure:
/// such closures were called rather than inlined into the AVX2 kernels.
#[inline(always)]
fn span_bounds<S: Span>(slices: &[S]) -> [(f64, f64); MAX_BLOCK] {
    let mut out = [(0.0, 0.0); MAX_BLOCK];
    for (b, s) in out.iter_mut().zip(slices) {
        let (x0, x1) = s.span();
        *b = (x0 as f64, x1 as f64);
    }
    out
}

/// `i, i + 1, i + 2, i + 3` as `f64` lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn iota(i: usize) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_add_pd(sp(i as f64), _mm256_setr_pd(0., 1., 2., 3.)) }
}

/// Four `f64` at `p` in the lanes of `m` (the others 0, and not read).
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `p` must be valid for reads of the
/// lanes of `m` (of `p..p + 4` where `m` is `0xf`).
#[inline(always)]
unsafe fn load(m: u8, p: *const f64) -> __m256d {
    // SAFETY: the caller guarantees AVX2 and FMA and that `p` may be read in
    // the lanes of `m`; the masked load reads no other lane.
    unsafe {
        if m == 0xf {
            _mm256_loadu_pd(p)
        } else {
            _mm256_maskload_pd(p, _mm256_castpd_si256(expand(m)))
        }
    }
}

/// `v` into the lanes of `m` at `p` (the others not written).
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `p` must be valid for writes of the
/// lanes of `m` (of `p..p + 4` where `m` is `0xf`).
#[inline(always)]
unsafe fn store(m: u8, p: *mut f64, v: __m256d) {
    // SAFETY: the caller guarantees AVX2 and FMA and that `p` may be written
    // in the lanes of `m`; the masked store writes no other lane.
    unsafe {
        if m == 0xf {
            _mm256_storeu_pd(p, v)
        } else {
            _mm256_maskstore_pd(p, _mm256_castpd_si256(expand(m)), v)
        }
    }
}

/// `a + f·(b − a)` in four lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn lerp(a: __m256d, b: __m256d, f: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_fmadd_pd(f, _mm256_sub_pd(b, a), a) }
}

/// Four `u16` voxel pairs `(x, x + 1)` gathered as 32-bit elements at
/// `data + idx` (lanes of `m`).
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `data[idx..idx + 2]` must lie in
/// `data` for every lane of `m`.
#[inline(always)]
unsafe fn pairs16(data: &[u16], idx: __m128i, m: __m128i) -> __m128i {
    // SAFETY: the caller guarantees AVX2 and FMA and that every lane of `m`
    // reads `data[idx..idx + 2]`, inside `data`; the other lanes read
    // nothing.
    unsafe {
        _mm_mask_i32gather_epi32::<2>(_mm_setzero_si128(), data.as_ptr() as *const i32, idx, m)
    }
}

/// Four lanes' `u16` voxel pairs `q` interpolated at fractions `fx`.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn lerp16(q: __m128i, fx: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let lo = _mm256_cvtepi32_pd(_mm_and_si128(q, _mm_set1_epi32(0xffff)));
        let hi = _mm256_cvtepi32_pd(_mm_srli_epi32::<16>(q));
        lerp(lo, hi, fx)
    }
}

/// The trilinear interpolation of four lanes' `u16` pairs `c` (rows
/// `y, y + 1` of layers `z, z + 1`).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn trilinear16(c: [__m128i; 4], fx: __m256d, fy: __m256d, fz: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let (c00, c10) = (lerp16(c[0], fx), lerp16(c[1], fx));
        let (c01, c11) = (lerp16(c[2], fx), lerp16(c[3], fx));
        lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
    }
}

/// The trilinear interpolation of four lanes from the bricked `f32` copy
/// `d` at voxel offsets `base` (lanes of `m`): `f32` pairs of rows
/// `y, y + 1` of layers `z, z + 1`, in that order (the four-lane and the
/// pair sampler both take it, so they agree bit for bit).
///
/// # Safety
/// The CPU must have AVX2 and FMA, and every lane of `m` must index a voxel
/// of the bricked copy `d` at `x, y, z < BRICK` in its brick.
#[inline(always)]
unsafe fn trilinear32(
    d: &[f32],
    base: __m128i,
    m: __m256d,
    fx: __m256d,
    fy: __m256d,
    fz: __m256d,
) -> __m256d {
    // SAFETY: the caller guarantees AVX2 and FMA and, in the lanes of `m`, a
    // voxel at `x, y, z < BRICK` in its brick of `APRON³`: the pairs from it
    // and from its neighbours `+ A`, `+ A²`, `+ A² + A` stay in that brick,
    // inside `d`.
    unsafe {
        const A: i32 = APRON as i32;
        let at = |o: i32| _mm_add_epi32(base, _mm_set1_epi32(o));
        let (c00, c10) = (pairs32(d, base, m, fx), pairs32(d, at(A), m, fx));
        let (c01, c11) = (
            pairs32(d, at(A * A), m, fx),
            pairs32(d, at(A * A + A), m, fx),
        );
        lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
    }
}

/// Four `f32` voxel pairs gathered as 64-bit elements, likewise.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `data[idx..idx + 2]` must lie in
/// `data` for every lane of `m`.
#[inline(always)]
unsafe fn pairs32(data: &[f32], idx: __m128i, m: __m256d, fx: __m256d) -> __m256d {
    // SAFETY: the caller guarantees AVX2 and FMA and that every lane of `m`
    // reads `data[idx..idx + 2]`, inside `data`; the other lanes read
    // nothing.
    unsafe {
        let q = _mm256_mask_i32gather_epi64::<4>(
            _mm256_setzero_si256(),
            data.as_ptr() as *const i64,
            idx,
            _mm256_castpd_si256(m),
        );
        // Even 32-bit elements (the lower voxels) to the low half.
        let q = _mm256_permutevar8x32_epi32(q, _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7));
        let lo = _mm256_cvtps_pd(_mm_castsi128_ps(_mm256_castsi256_si128(q)));
        let hi = _mm256_cvtps_pd(_mm_castsi128_ps(_mm256_extracti128_si256::<1>(q)));
        lerp(lo, hi, fx)
    }
}

/// The texel pairs `(t[i], t[i + 1])` of four lanes' indices `i` (each
/// with `i + 1` in the buffer), as the vectors of their first and second
/// texels: eight loads instead of four `vgatherdpd`, each of which takes
/// about twice as long as four loads on Zen 3 (a probe: 2.4–4.3 ns a
/// gather against 1.2–2.2 ns). (The voxel gathers done as loads measured
/// slower in the renderer: 1.02–1.10.)
///
/// # Safety
/// The CPU must have AVX2 and FMA, and every lane of `idx` must be at least 0
/// with `idx + 1 < t.len()`.
#[inline(always)]
unsafe fn texel_pairs(t: &[f64], idx: __m128i) -> (__m256d, __m256d) {
    // SAFETY: the caller guarantees AVX2 and FMA and `0 ≤ idx < t.len() − 1`
    // in every lane, so each load of `t[idx..idx + 2]` stays in `t`.
    unsafe {
        let lo = _mm_cvtsi128_si64(idx) as u64;
        let hi = _mm_extract_epi64::<1>(idx) as u64;
        let p = t.as_ptr();
        let at = |i: u64| p.add(i as u32 as usize);
        // Lanes 0 and 2, then 1 and 3, each a (first, second) pair.
        let even = _mm256_loadu2_m128d(at(hi), at(lo));
        let odd = _mm256_loadu2_m128d(at(hi >> 32), at(lo >> 32));
        (_mm256_unpacklo_pd(even, odd), _mm256_unpackhi_pd(even, odd))
    }
}

/// Voxel index `v` along an axis to the held index of the lower neighbour
/// and the fraction, as `crate::simd512`'s `brick_axis` (only for owned
/// lanes; the gathers load nothing for the others).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn brick_axis(v: __m256d, origin: usize) -> (__m256d, __m256d) {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let (fl, frac) = floor_frac(v);
        (_mm256_sub_pd(fl, sp(origin as f64)), frac)
    }
}

/// `max(⌊v⌋, 0)` and the fraction `v − ⌊v⌋`, 0 where `v < 0` (clamp to
/// edge): both from `max(v, 0)`, three vector operations instead of four
/// and the `max` on the index (the kernels are bound by their vector
/// operations). (A NaN lane, never owned, gives 0 and 0.)
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn floor_frac(v: __m256d) -> (__m256d, __m256d) {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let c = _mm256_max_pd(v, sp(0.0));
        let fl = _mm256_floor_pd(c);
        (fl, _mm256_sub_pd(c, fl))
    }
}

/// A held index to its brick and its place in the brick, `(⌊i/B⌋, i mod B)`,
/// exact in `f64`.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn split_brick(held: __m256d) -> (__m256d, __m256d) {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let b = _mm256_floor_pd(_mm256_mul_pd(held, sp(1.0 / BRICK as f64)));
        (b, _mm256_fnmadd_pd(b, sp(BRICK as f64), held))
    }
}

impl LightKernel<'_> {
    /// Whether these kernels can sample the held grid (32-bit indices).
    pub fn fits256(&self) -> bool {
        self.fits() && self.bricked.len() < (1 << 31) && self.bricked16.len() < (1 << 31)
    }

    /// The lanes of `m` whose voxel indices `v` the region owns.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[inline(always)]
    unsafe fn owned(&self, v: [__m256d; 3], mut m: __m256d) -> __m256d {
        // SAFETY: register operations only, and the caller guarantees AVX2
        // and FMA.
        unsafe {
            for (a, &va) in v.iter().enumerate() {
                m = cmp::<_CMP_GE_OQ>(m, va, sp(self.vlo[a]));
                m = cmp::<_CMP_LT_OQ>(m, va, sp(self.owned_below(a)));
            }
            m
        }
    }

    /// Densities at four voxel indices `v` for the lanes of `m` the region
    /// owns outside empty bricks, and those lanes (all clear: none left).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `self.fits256()`, and `self` must be
    /// as [`LightKernel`] says.
    #[inline(always)]
    unsafe fn owned_density(&self, v: [__m256d; 3], m: __m256d) -> (__m256d, __m256d) {
        // SAFETY: the caller guarantees AVX2 and FMA and the kernel's
        // conditions, which `bricked_density` (for the owned lanes it passes)
        // and `density4` need.
        unsafe {
            let m = self.owned(v, m);
            if bits(m) == 0 {
                return (sp(0.0), m);
            }
            if self.has_bricks() {
                return self.bricked_density(v, m);
            }
            match self.density4(v, m) {
                Some(r) => r,
                None => (sp(0.0), _mm256_setzero_pd()),
            }
        }
    }

    /// [`Self::owned_density`] from the bricked copy, for owned lanes `m`
    /// (indices formed in `f64`, exact, and converted once).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `self.fits256()`, `self` as
    /// [`LightKernel`] says with a bricked copy, and `m` only lanes the
    /// region owns.
    #[inline(always)]
    unsafe fn bricked_density(&self, v: [__m256d; 3], m: __m256d) -> (__m256d, __m256d) {
        // SAFETY: the caller guarantees AVX2 and FMA, the kernel's conditions
        // and owned lanes `m`, whose lower neighbours are held voxels: their
        // bricks are in `empty`'s grid, and their pairs in the bricked copy
        // (at `x, y, z < BRICK` in the brick, for `pairs16` and
        // `trilinear32`). The gathers read only the lanes of `m`.
        unsafe {
            let axis = |a: usize| brick_axis(v[a], self.origin[a]);
            let ((hx, fx), (hy, fy), (hz, fz)) = (axis(0), axis(1), axis(2));
            let ((bx, lx), (by, ly), (bz, lz)) =
                (split_brick(hx), split_brick(hy), split_brick(hz));
            let (nbx, nby) = (self.bricks[0] as f64, self.bricks[1] as f64);
            let brick = _mm256_fmadd_pd(_mm256_fmadd_pd(bz, sp(nby), by), sp(nbx), bx);
            let m32 = narrow(m);
            let mut full = m;
            if !self.empty.is_empty() {
                let e = _mm_mask_i32gather_epi32::<4>(
                    _mm_setzero_si128(),
                    self.empty.as_ptr(),
                    _mm256_cvttpd_epi32(brick),
                    m32,
                );
                let clear = _mm256_cvtepi32_epi64(_mm_cmpeq_epi32(e, _mm_setzero_si128()));
                full = _mm256_and_pd(m, _mm256_castsi256_pd(clear));
                // Groups wholly in empty bricks skip their voxel reads.
                if bits(full) == 0 {
                    return (sp(0.0), full);
                }
            }
            const A: i32 = APRON as i32;
            let a = A as f64;
            let local = _mm256_fmadd_pd(lz, sp(a * a), _mm256_fmadd_pd(ly, sp(a), lx));
            let base = _mm256_cvttpd_epi32(_mm256_fmadd_pd(brick, sp(a * a * a), local));
            if !self.bricked16.is_empty() {
                // Four gathers of u16 pairs (x, x + 1), and q/levels at the end.
                let at = |o: i32| _mm_add_epi32(base, _mm_set1_epi32(o));
                let d = &self.bricked16;
                let c = [base, at(A), at(A * A), at(A * A + A)].map(|i| pairs16(d, i, m32));
                let q = trilinear16(c, fx, fy, fz);
                return (_mm256_mul_pd(q, sp(self.inv_levels)), full);
            }
            (trilinear32(self.bricked, base, m, fx, fy, fz), full)
        }
    }
}

impl LightKernel<'_> {
    /// [`Self::owned_density`] for two groups of four at once (`a` and
    /// `b`): where both read a bricked copy, the brick and voxel indices
    /// are formed as eight `i32` lanes (the `u16` and `f32` copies share
    /// their layout), and the voxels come by eight-wide gathers of `u16`
    /// pairs or four-wide ones of `f32` pairs; the interpolation is the
    /// four-lane one, so the densities are bit-identical.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `self.fits256()`, and `self` must be
    /// as [`LightKernel`] says.
    #[inline(always)]
    unsafe fn owned_density_pair(
        &self,
        va: [__m256d; 3],
        ma: __m256d,
        vb: [__m256d; 3],
        mb: __m256d,
    ) -> [(__m256d, __m256d); 2] {
        // SAFETY: the caller guarantees AVX2 and FMA and the kernel's
        // conditions; the gathers read only the lanes `owned` leaves, whose
        // lower neighbours are held voxels: their bricks are in `empty`'s
        // grid, and their pairs (at `x, y, z < BRICK` in the brick) in the
        // bricked copy. Without one, `owned_density`, under the same
        // conditions.
        unsafe {
            if !self.has_bricks() {
                return [self.owned_density(va, ma), self.owned_density(vb, mb)];
            }
            let (ma, mb) = (self.owned(va, ma), self.owned(vb, mb));
            let none = [(sp(0.0), _mm256_setzero_pd()); 2];
            if bits(_mm256_or_pd(ma, mb)) == 0 {
                return none;
            }
            // Per axis: the held index `max(⌊v⌋, 0) − origin` in i32 lanes (the
            // floor converts exactly) and the fractions, per half, in f64.
            let mut held = [_mm256_setzero_si256(); 3];
            let mut frac = [[sp(0.0); 2]; 3];
            for a in 0..3 {
                let (fla, fa) = floor_frac(va[a]);
                let (flb, fb) = floor_frac(vb[a]);
                let fl = _mm256_set_m128i(_mm256_cvttpd_epi32(flb), _mm256_cvttpd_epi32(fla));
                held[a] = _mm256_sub_epi32(fl, _mm256_set1_epi32(self.origin[a] as i32));
                frac[a] = [fa, fb];
            }
            let ((bx, lx), (by, ly), (bz, lz)) =
                (split8(held[0]), split8(held[1]), split8(held[2]));
            let brick = _mm256_add_epi32(
                mul8(
                    _mm256_add_epi32(mul8(bz, self.bricks[1]), by),
                    self.bricks[0],
                ),
                bx,
            );
            let mut full = _mm256_set_m128i(narrow(mb), narrow(ma));
            if !self.empty.is_empty() {
                let zero = _mm256_setzero_si256();
                let e = _mm256_mask_i32gather_epi32::<4>(zero, self.empty.as_ptr(), brick, full);
                // Lanes whose brick is not empty; groups wholly in empty
                // bricks skip their voxel reads.
                full = _mm256_and_si256(full, _mm256_cmpeq_epi32(e, zero));
                if _mm256_testz_si256(full, full) != 0 {
                    return none;
                }
            }
            let fa = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(full)));
            let fb =
                _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm256_extracti128_si256::<1>(full)));
            const A: usize = APRON;
            let local = _mm256_add_epi32(mul8(_mm256_add_epi32(mul8(lz, A), ly), A), lx);
            let base = _mm256_add_epi32(mul8(brick, A * A * A), local);
            if self.bricked16.is_empty() {
                // `f32` pairs (x, x + 1) as 64-bit elements, a half at a time.
                let d = self.bricked;
                let (lo, hi) = (
                    _mm256_castsi256_si128(base),
                    _mm256_extracti128_si256::<1>(base),
                );
                let da = trilinear32(d, lo, fa, frac[0][0], frac[1][0], frac[2][0]);
                let db = trilinear32(d, hi, fb, frac[0][1], frac[1][1], frac[2][1]);
                return [(da, fa), (db, fb)];
            }
            let d = self.bricked16.as_ptr() as *const i32;
            let q = [
                pairs16x8(d, base, 0, full),
                pairs16x8(d, base, A, full),
                pairs16x8(d, base, A * A, full),
                pairs16x8(d, base, A * A + A, full),
            ];
            // Written out, not `q.map(…)`: as a closure these intrinsics were
            // not inlined into the AVX2 caller but called (`objdump` showed the
            // calls; the first build of this sampler took 2.7 times as long a
            // frame).
            let lo = [
                _mm256_castsi256_si128(q[0]),
                _mm256_castsi256_si128(q[1]),
                _mm256_castsi256_si128(q[2]),
                _mm256_castsi256_si128(q[3]),
            ];
            let hi = [
                _mm256_extracti128_si256::<1>(q[0]),
                _mm256_extracti128_si256::<1>(q[1]),
                _mm256_extracti128_si256::<1>(q[2]),
                _mm256_extracti128_si256::<1>(q[3]),
            ];
            let inv = sp(self.inv_levels);
            let da = _mm256_mul_pd(trilinear16(lo, frac[0][0], frac[1][0], frac[2][0]), inv);
            let db = _mm256_mul_pd(trilinear16(hi, frac[0][1], frac[1][1], frac[2][1]), inv);
            [(da, fa), (db, fb)]
        }
    }
}

/// Held indices (eight `i32` lanes) to their brick and place in it.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn split8(h: __m256i) -> (__m256i, __m256i) {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        const SHIFT: i32 = BRICK.trailing_zeros() as i32;
        const _: () = assert!(BRICK.is_power_of_two());
        let low = _mm256_set1_epi32(BRICK as i32 - 1);
        (_mm256_srli_epi32::<SHIFT>(h), _mm256_and_si256(h, low))
    }
}

/// `x · c` in eight `i32` lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn mul8(x: __m256i, c: usize) -> __m256i {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe { _mm256_mullo_epi32(x, _mm256_set1_epi32(c as i32)) }
}

/// Eight `u16` voxel pairs at `d + base + o` (lanes of `m`), as 32-bit elements.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and in every lane of `m`, the two `u16` at
/// `base + o` must lie in the bricked copy `d` points into.
#[inline(always)]
unsafe fn pairs16x8(d: *const i32, base: __m256i, o: usize, m: __m256i) -> __m256i {
    // SAFETY: the caller guarantees AVX2 and FMA and that every lane of `m`
    // reads two `u16` inside the copy at `d`; the other lanes read nothing.
    unsafe {
        let idx = _mm256_add_epi32(base, _mm256_set1_epi32(o as i32));
        _mm256_mask_i32gather_epi32::<2>(_mm256_setzero_si256(), d, idx, m)
    }
}

/// Lanes of `m` whose density `d` may have non-zero opacity (outside the
/// curves' end runs of zero opacity).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn may_show(f: &Fine, d: __m256d, m: __m256d) -> __m256d {
    // SAFETY: register operations only, and the caller guarantees AVX2 and
    // FMA.
    unsafe {
        let m = cmp::<_CMP_GE_OQ>(m, d, sp(f.zero_below));
        cmp::<_CMP_LT_OQ>(m, d, sp(f.zero_above))
    }
}

/// The curve segment of four densities: an index into the fine binning's
/// tables for gathers, or, with at most 16 segments, what in-register
/// lookups need.
#[derive(Clone, Copy)]
enum Seg<'f> {
    Gather(__m128i),
    /// Per 64-bit lane, the 32-bit indices `(2s, 2s + 1)` of entry
    /// `s mod 4` of a register of four `f64`, and `s`'s bits 2 and 3 in the
    /// sign bits (for blends between the registers).
    /// And the densities clamped to the tables' `[lo, hi]`.
    Regs {
        few: &'f Few,
        pair: __m256i,
        bit2: __m256d,
        bit3: __m256d,
        d: __m256d,
    },
}

/// Whether the curves take the in-register lookups: at most 16 of the
/// segments a classified sample can fall in ([`Fine::shown`]), so a table
/// is four registers of four `f64`.
#[inline(always)]
fn in_registers(f: &Fine) -> Option<&Few> {
    f.shown.as_deref().filter(|few| few.segments <= 16)
}

/// The curve segment of four densities (lanes of `m`, each density in
/// `[f.zero_below, f.zero_above)`, as [`may_show`] leaves them). With few
/// segments, the number of the shown segments' ends at or below `d`
/// (clamped to the first and last control point), by one compare per end
/// (no memory reads); else by the fine binning: `start + (d ≥ next)`,
/// then on through `ends` where a bin holds several starts.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `f` must be tables of
/// `Classifier::fine`.
#[inline(always)]
unsafe fn segment(f: &Fine, d: __m256d, m: __m256d) -> Seg<'_> {
    // SAFETY: the caller guarantees AVX2 and FMA and tables of
    // `Classifier::fine`: `bin` is clamped to `0..bins` (NaN to 0), an index
    // of `start` and `next`, and the walk through `ends` stops at its final
    // `+∞`; the gathers read only the lanes of `m`.
    unsafe {
        if let Some(few) = in_registers(f) {
            let d = _mm256_min_pd(_mm256_max_pd(d, sp(few.lo)), sp(few.hi));
            let mut s = _mm256_setzero_si256();
            for &end in &few.ends[..few.segments - 1] {
                // Lanes are −1 where set: subtracting them adds one.
                let up = _mm256_cmp_pd::<_CMP_GE_OQ>(d, sp(end));
                s = _mm256_sub_epi64(s, _mm256_castpd_si256(up));
            }
            let lo = _mm256_slli_epi64::<1>(s);
            let hi = _mm256_slli_epi64::<32>(_mm256_add_epi64(lo, _mm256_set1_epi64x(1)));
            return Seg::Regs {
                few,
                pair: _mm256_or_si256(lo, hi),
                bit2: _mm256_castsi256_pd(_mm256_slli_epi64::<61>(s)),
                bit3: _mm256_castsi256_pd(_mm256_slli_epi64::<60>(s)),
                d,
            };
        }
        let top = f.bins as f64 - 1.0;
        // `max` gives its second operand for NaN, so every index is in range.
        let bin = _mm256_cvttpd_epi32(_mm256_min_pd(
            _mm256_max_pd(_mm256_mul_pd(d, sp(f.bins as f64)), sp(0.0)),
            sp(top),
        ));
        let m32 = narrow(m);
        let start = _mm_mask_i32gather_epi32::<4>(_mm_setzero_si128(), f.start.as_ptr(), bin, m32);
        let next = _mm256_mask_i32gather_pd::<8>(sp(0.0), f.next.as_ptr(), bin, m);
        let mut s = _mm_sub_epi32(start, narrow(cmp::<_CMP_GE_OQ>(m, d, next)));
        if !f.exact {
            loop {
                let end = _mm256_mask_i32gather_pd::<8>(sp(f64::INFINITY), f.ends.as_ptr(), s, m);
                let up = cmp::<_CMP_GE_OQ>(m, d, end);
                if bits(up) == 0 {
                    break;
                }
                s = _mm_sub_epi32(s, narrow(up));
            }
        }
        Seg::Gather(s)
    }
}

/// Entry `s` of a table of at most 16 `f64` (its first `segments`), by
/// permutes of its registers and blends between them.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
unsafe fn lookup16(
    t: &[f64; 32],
    segments: usize,
    pair: __m256i,
    bit2: __m256d,
    bit3: __m256d,
) -> __m256d {
    // SAFETY: the caller guarantees AVX2 and FMA; the loads read
    // `t[4r..4r + 4]`, `r ≤ 3`, inside its 32 entries.
    unsafe {
        let reg = |r: usize| {
            let v = _mm256_castpd_ps(_mm256_loadu_pd(t.as_ptr().add(4 * r)));
            _mm256_castps_pd(_mm256_permutevar8x32_ps(v, pair))
        };
        let low = if segments > 4 {
            _mm256_blendv_pd(reg(0), reg(1), bit2)
        } else {
            reg(0)
        };
        if segments <= 8 {
            return low;
        }
        let high = if segments > 12 {
            _mm256_blendv_pd(reg(2), reg(3), bit2)
        } else {
            reg(2)
        };
        _mm256_blendv_pd(low, high, bit3)
    }
}

/// Channel `c` of the curves at densities `d` in segments `s` (lanes of `m`).
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `s` must come from [`segment`] on `f`
/// with the same lanes `m`.
#[inline(always)]
unsafe fn channel(f: &Fine, c: usize, s: Seg<'_>, d: __m256d, m: __m256d) -> __m256d {
    // SAFETY: the caller guarantees AVX2 and FMA and `s` from
    // `segment(f, _, m)`: the masked gathers read `f.c0[c]` and `f.slope[c]`
    // at segments of `f`, in the lanes of `m` only.
    unsafe {
        match s {
            Seg::Regs {
                few,
                pair,
                bit2,
                bit3,
                d,
            } => {
                if let Some(v) = few.constant[c] {
                    return sp(v);
                }
                let n = few.segments;
                _mm256_fmadd_pd(
                    lookup16(&few.slope[c], n, pair, bit2, bit3),
                    d,
                    lookup16(&few.c0[c], n, pair, bit2, bit3),
                )
            }
            Seg::Gather(s) => _mm256_fmadd_pd(
                _mm256_mask_i32gather_pd::<8>(sp(0.0), f.slope[c].as_ptr(), s, m),
                d,
                _mm256_mask_i32gather_pd::<8>(sp(0.0), f.c0[c].as_ptr(), s, m),
            ),
        }
    }
}

/// Texels [`light_row`] takes in one go: first the densities of all of
/// them (many independent gathers in flight), then the rest.
const CHUNK: usize = 256;

/// The light row `x0..=x1` of `row`, four texels a step, as
/// [`crate::simd512::light_row`]: texel `i`'s sample at voxel index
/// `base + i·step` updates `T ← T·(1 − α')`. Returns the samples evaluated.
///
/// # Safety
/// The CPU must have AVX2 and FMA, `k.fits256()`, `k` as [`LightKernel`]
/// says, and `f` its classifier's `fine()` tables.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn light_row(
    k: &LightKernel<'_>,
    f: &Fine,
    row: &mut [f64],
    x0: usize,
    x1: usize,
) -> u64 {
    // SAFETY: the caller guarantees AVX2 and FMA and the kernel's and tables'
    // conditions; `row` is loaded and stored in lanes below
    // `c1 + 1 ≤ row.len()` (asserted), and `dens` read only for groups the
    // first loop wrote.
    unsafe {
        assert!(x1 < row.len() || x0 > x1);
        let (base, step) = (k.base, k.step);
        let e = sp(k.exponent);
        let mut n = 0u64;
        let mut dens = [MaybeUninit::<__m256d>::uninit(); CHUNK / 4];
        let mut masks = [0u8; CHUNK / 4];
        let mut c0 = x0;
        while c0 <= x1 {
            let c1 = x1.min(c0 + CHUNK - 1);
            let groups = (c1 + 1 - c0).div_ceil(4);
            for g in 0..groups {
                let i = c0 + 4 * g;
                let lanes = lanes_below::<4>(c1 + 1 - i) as u8;
                let iv = iota(i);
                let v = [
                    _mm256_fmadd_pd(iv, sp(step.x), sp(base.x)),
                    _mm256_fmadd_pd(iv, sp(step.y), sp(base.y)),
                    _mm256_fmadd_pd(iv, sp(step.z), sp(base.z)),
                ];
                let t = load(lanes, row.as_ptr().add(i));
                let m = cmp::<_CMP_GE_OQ>(expand(lanes), t, sp(k.stop));
                let (d, m) = k.owned_density(v, m);
                dens[g].write(d);
                n += bits(m).count_ones() as u64;
                masks[g] = bits(may_show(f, d, m));
            }
            for g in 0..groups {
                if masks[g] == 0 {
                    continue;
                }
                let m = expand(masks[g]);
                // SAFETY: written in the first loop for every group.
                let d = dens[g].assume_init();
                let s = segment(f, d, m);
                let alpha = channel(f, 3, s, d, m);
                let opaque = cmp::<_CMP_GT_OQ>(m, alpha, sp(0.0));
                if bits(opaque) != 0 {
                    // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ): T ← T·(1 − A)^e.
                    let tptr = row.as_mut_ptr().add(c0 + 4 * g);
                    let ob = bits(opaque);
                    let t = load(ob, tptr);
                    let upd = _mm256_mul_pd(t, transmit4(alpha, e));
                    store(ob, tptr, upd);
                }
            }
            c0 = c1 + 1;
        }
        n
    }
}

/// Of the groups of four `g` and `g + 1` in the step `c0..=c1`, those
/// there are: `(half, first pixel, lanes in the step)`.
fn pair_groups(c0: usize, c1: usize, g: usize) -> impl Iterator<Item = (usize, usize, u8)> {
    (0..2)
        .map(move |h| (h, c0 + 4 * (g + h)))
        .take_while(move |&(_, i)| i <= c1)
        .map(move |(h, i)| (h, i, lanes_below::<4>(c1 + 1 - i) as u8))
}

/// Pixels or texels one step of the block kernels takes over all slices.
const BLOCK_CHUNK: usize = 64;
/// Groups of four in a step.
const G: usize = BLOCK_CHUNK / 4;

/// Light updates of a block of slices over texels `a..=z` of one row, as
/// [`crate::simd512::light_block`]: from `T_k` in `src`, `T_{k+s+1}` into
/// `outs[s]` over all of `a..=z`, four texels a step. Returns the samples
/// evaluated.
///
/// # Safety
/// The CPU must have AVX2 and FMA, `k.fits256()`, `k` as [`LightKernel`]
/// says, and `f` its classifier's `fine()` tables.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn light_block(
    k: &LightKernel<'_>,
    f: &Fine,
    src: &[f64],
    outs: &mut [&mut [f64]],
    a: usize,
    z: usize,
    slices: &[LightSlice],
) -> u64 {
    // SAFETY: the caller guarantees AVX2 and FMA and the kernel's and tables'
    // conditions; `src` and the rows of `outs` are loaded and stored in lanes
    // below `c1 + 1 ≤ z + 1`, inside each (asserted), and `dens` read only
    // where the first loop set a mask.
    unsafe {
        assert!(slices.len() <= MAX_BLOCK && outs.len() == slices.len());
        assert!(z < src.len() && outs.iter().all(|o| o.len() == src.len()) || a > z);
        let (step, e) = (k.step, sp(k.exponent));
        let bounds = span_bounds(slices);
        let mut n = 0u64;
        let mut dens = [[MaybeUninit::<__m256d>::uninit(); MAX_BLOCK]; G];
        let mut masks = [[0u8; MAX_BLOCK]; G];
        let mut c0 = a;
        while c0 <= z {
            let c1 = z.min(c0 + BLOCK_CHUNK - 1);
            let groups = (c1 + 1 - c0).div_ceil(4);
            // Groups in pairs, for the eight-lane sampler.
            for g in (0..groups).step_by(2) {
                let mut live = [0u8; 2];
                for (h, i, lanes) in pair_groups(c0, c1, g) {
                    masks[g + h] = [0; MAX_BLOCK];
                    // Texels stopped before the block; those stopped within it
                    // are left alone in the second stage.
                    let t = load(lanes, src.as_ptr().add(i));
                    live[h] = bits(cmp::<_CMP_GE_OQ>(expand(lanes), t, sp(k.stop)));
                }
                if live == [0, 0] {
                    continue;
                }
                let (ia, ib) = (c0 + 4 * g, c0 + 4 * g + 4);
                let (iva, ivb) = (iota(ia), iota(ib));
                let live = [expand(live[0]), expand(live[1])];
                for (j, sl) in slices.iter().enumerate() {
                    let ma = _mm256_and_pd(live[0], span_mask(iva, bounds[j]));
                    let mb = _mm256_and_pd(live[1], span_mask(ivb, bounds[j]));
                    if bits(_mm256_or_pd(ma, mb)) == 0 {
                        continue;
                    }
                    let at = |iv: __m256d| {
                        [
                            _mm256_fmadd_pd(iv, sp(step.x), sp(sl.base.x)),
                            _mm256_fmadd_pd(iv, sp(step.y), sp(sl.base.y)),
                            _mm256_fmadd_pd(iv, sp(step.z), sp(sl.base.z)),
                        ]
                    };
                    let r = k.owned_density_pair(at(iva), ma, at(ivb), mb);
                    for (h, (d, m)) in r.into_iter().enumerate() {
                        if g + h < groups {
                            n += bits(m).count_ones() as u64;
                            dens[g + h][j].write(d);
                            masks[g + h][j] = bits(may_show(f, d, m));
                        }
                    }
                }
            }
            for g in 0..groups {
                let i = c0 + 4 * g;
                let lanes = lanes_below::<4>(c1 + 1 - i) as u8;
                let mut t = load(lanes, src.as_ptr().add(i));
                for (j, out) in outs.iter_mut().enumerate() {
                    let m = masks[g][j];
                    if m != 0 {
                        let m = cmp::<_CMP_GE_OQ>(expand(m), t, sp(k.stop));
                        // SAFETY: written in the first loop wherever the mask is set.
                        let d = dens[g][j].assume_init();
                        let s = segment(f, d, m);
                        let alpha = channel(f, 3, s, d, m);
                        let opaque = cmp::<_CMP_GT_OQ>(m, alpha, sp(0.0));
                        if bits(opaque) != 0 {
                            // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ): T ← T·(1 − A)^e.
                            let upd = _mm256_mul_pd(t, transmit4(alpha, e));
                            t = _mm256_blendv_pd(t, upd, opaque);
                        }
                    }
                    store(lanes, out.as_mut_ptr().add(i), t);
                }
            }
            c0 = c1 + 1;
        }
        n
    }
}

/// Draws slice planes into an eye-buffer row, four pixels a step, each
/// pixel taking the slices in order, as [`crate::simd512::eye_block`].
/// Returns the samples evaluated.
///
/// # Safety
/// The CPU must have AVX2 and FMA, `e.k.fits256()`, `e.k` as [`LightKernel`]
/// says, `f` its classifier's `fine()` tables, at most [`MAX_BLOCK`] slices,
/// each light buffer `e.res²` texels.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn eye_block(
    e: &EyeRow<'_>,
    f: &Fine,
    px: &mut Pixels<'_>,
    slices: &[BlockSlice<'_>],
) -> u64 {
    // SAFETY: the caller guarantees AVX2 and FMA and the kernel's and tables'
    // conditions; the planes are loaded and stored in lanes below
    // `c1 + 1 ≤ x1 + 1` (`px.fits`, asserted), the light buffers (`e.res²`
    // texels, asserted) read at texel indices clamped into them in every
    // lane, NaN included, and `dens` and `ts` read only where the first loop
    // set a mask.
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
        // As in the AVX-512 kernel: everything a row needs of the sample point
        // p = eye + t·D, t = (c − eye·h)/(D·h), D = d0 + x·dx, is A + t·(B + x·C).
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
        // The light lookups by texel pairs, where a row holds two texels.
        let pairs = e.res >= 2;
        let bounds = span_bounds(slices);
        let mut dens = [[MaybeUninit::<__m256d>::uninit(); MAX_BLOCK]; G];
        let mut ts = [[MaybeUninit::<__m256d>::uninit(); MAX_BLOCK]; G];
        let mut masks = [[0u8; MAX_BLOCK]; G];
        let mut c0 = x0;
        while c0 <= x1 {
            let c1 = x1.min(c0 + BLOCK_CHUNK - 1);
            let groups = (c1 + 1 - c0).div_ceil(4);
            // Densities (and ray parameters) of every pixel and slice first.
            // Groups in pairs, for the eight-lane sampler.
            for g in (0..groups).step_by(2) {
                let mut live = [0u8; 2];
                let mut inv_dh = [sp(0.0); 2];
                let mut dv = [[sp(0.0); 3]; 2];
                for (h, i, lanes) in pair_groups(c0, c1, g) {
                    masks[g + h] = [0; MAX_BLOCK];
                    let acc = load(lanes, px.alpha.as_ptr().add(i));
                    // Pixels done before the block; those done within it are
                    // stopped in the second stage.
                    live[h] = bits(cmp::<_CMP_LT_OQ>(expand(lanes), acc, sp(e.stop)));
                    let x = iota(i + e.ray.column);
                    inv_dh[h] = _mm256_div_pd(sp(1.0), _mm256_fmadd_pd(x, sp(hx), sp(h0)));
                    dv[h] = [
                        _mm256_fmadd_pd(x, sp(vdx.x), sp(vd0.x)),
                        _mm256_fmadd_pd(x, sp(vdx.y), sp(vd0.y)),
                        _mm256_fmadd_pd(x, sp(vdx.z), sp(vd0.z)),
                    ];
                }
                if live == [0, 0] {
                    continue;
                }
                let live = [expand(live[0]), expand(live[1])];
                let cols = [iota(c0 + 4 * g), iota(c0 + 4 * g + 4)];
                for (j, sl) in slices.iter().enumerate() {
                    let mut m = [_mm256_setzero_pd(); 2];
                    let mut t = [sp(0.0); 2];
                    let mut v = [[sp(0.0); 3]; 2];
                    for h in 0..2 {
                        // (Halves past the step have no live lanes, and zero
                        // rays: t = 0, no lane.) No test of `t < ∞`: a ray
                        // along the slices would put a coordinate at ±∞ or
                        // NaN, which the ownership test rejects.
                        let span = _mm256_and_pd(live[h], span_mask(cols[h], bounds[j]));
                        t[h] = _mm256_mul_pd(sp(sl.plane), inv_dh[h]);
                        m[h] = cmp::<_CMP_GT_OQ>(span, t[h], sp(0.0));
                        v[h] = [
                            _mm256_fmadd_pd(t[h], dv[h][0], sp(v0.x)),
                            _mm256_fmadd_pd(t[h], dv[h][1], sp(v0.y)),
                            _mm256_fmadd_pd(t[h], dv[h][2], sp(v0.z)),
                        ];
                    }
                    if bits(_mm256_or_pd(m[0], m[1])) == 0 {
                        continue;
                    }
                    let r = k.owned_density_pair(v[0], m[0], v[1], m[1]);
                    for (h, (d, m)) in r.into_iter().enumerate() {
                        if g + h < groups && bits(m) != 0 {
                            n += bits(m).count_ones() as u64;
                            dens[g + h][j].write(d);
                            ts[g + h][j].write(t[h]);
                            masks[g + h][j] = bits(may_show(f, d, m));
                        }
                    }
                }
            }
            for g in 0..groups {
                if masks[g].iter().all(|&m| m == 0) {
                    continue;
                }
                let at = c0 + 4 * g;
                let lanes = lanes_below::<4>(c1 + 1 - at) as u8;
                let x = iota(at + e.ray.column);
                let exps = load(lanes, px.exps.as_ptr().add(at));
                let planes = [
                    px.red.as_mut_ptr().add(at),
                    px.green.as_mut_ptr().add(at),
                    px.blue.as_mut_ptr().add(at),
                    px.alpha.as_mut_ptr().add(at),
                ];
                // The pixels' colour and alpha stay in registers over the slices.
                let mut acc = planes.map(|p| load(lanes, p));
                for (j, sl) in slices.iter().enumerate() {
                    let m = masks[g][j];
                    if m == 0 {
                        continue;
                    }
                    // Stopped by an earlier slice of the block?
                    let m = cmp::<_CMP_LT_OQ>(expand(m), acc[3], sp(e.stop));
                    // SAFETY: written in the first loop wherever the mask is set.
                    let d = dens[g][j].assume_init();
                    let s = segment(f, d, m);
                    let a = channel(f, 3, s, d, m);
                    let m = cmp::<_CMP_GT_OQ>(m, a, sp(0.0));
                    if bits(m) == 0 {
                        continue;
                    }
                    // α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)
                    let alpha = _mm256_sub_pd(sp(1.0), transmit4(a, exps));
                    // T_k by a bilinear lookup, indices clamped to [0, R − 1].
                    let t = ts[g][j].assume_init();
                    let coord = |(a, b, c): (f64, f64, f64)| {
                        _mm256_fmadd_pd(t, _mm256_fmadd_pd(x, sp(c), sp(b)), sp(a))
                    };
                    let (s_, q) = (coord(tx), coord(ty));
                    let clamp =
                        |x: __m256d, hi: f64| _mm256_max_pd(_mm256_min_pd(x, sp(hi)), sp(0.0));
                    let q0 = _mm256_floor_pd(q);
                    let fq = _mm256_sub_pd(q, q0);
                    // Rows j·R as integer-valued f64, exact (far below 2^53).
                    let row = |q: __m256d| _mm256_mul_pd(clamp(q, r1), sp(e.res as f64));
                    let (j0, j1) = (row(q0), row(_mm256_add_pd(q0, sp(1.0))));
                    let (la, lb) = if pairs {
                        // Texel pairs (i, i + 1) with i in [0, R − 2], the
                        // fraction clamped to [0, 1] to match: s < 0 reads
                        // texel 0 and s ≥ R − 1 texel R − 1, as the clamped
                        // indices do (up to rounding). Loads, not gathers.
                        let i0 = clamp(_mm256_floor_pd(s_), r1 - 1.0);
                        let fs = clamp(_mm256_sub_pd(s_, i0), 1.0);
                        let at = |jj: __m256d| _mm256_cvttpd_epi32(_mm256_add_pd(i0, jj));
                        let (t00, t10) = texel_pairs(sl.light, at(j0));
                        let (t01, t11) = texel_pairs(sl.light, at(j1));
                        (lerp(t00, t10, fs), lerp(t01, t11, fs))
                    } else {
                        let s0 = _mm256_floor_pd(s_);
                        let fs = _mm256_sub_pd(s_, s0);
                        let (i0, i1) = (clamp(s0, r1), clamp(_mm256_add_pd(s0, sp(1.0)), r1));
                        let tex = |ii: __m256d, jj: __m256d| {
                            _mm256_mask_i32gather_pd::<8>(
                                sp(0.0),
                                sl.light.as_ptr(),
                                _mm256_cvttpd_epi32(_mm256_add_pd(ii, jj)),
                                m,
                            )
                        };
                        let (t00, t10, t01, t11) =
                            (tex(i0, j0), tex(i1, j0), tex(i0, j1), tex(i1, j1));
                        (lerp(t00, t10, fs), lerp(t01, t11, fs))
                    };
                    let tk = lerp(la, lb, fq);
                    // Contribution α'·c·(k_a + k_d·T_k), composited with *over*.
                    let wgt = _mm256_mul_pd(alpha, _mm256_fmadd_pd(sp(e.kd), tk, sp(e.ka)));
                    let tr = if e.front_to_back {
                        _mm256_sub_pd(sp(1.0), acc[3])
                    } else {
                        _mm256_sub_pd(sp(1.0), alpha)
                    };
                    for (c, dst) in acc.iter_mut().take(3).enumerate() {
                        let src = _mm256_mul_pd(wgt, channel(f, c, s, d, m));
                        let out = if e.front_to_back {
                            _mm256_fmadd_pd(tr, src, *dst)
                        } else {
                            _mm256_fmadd_pd(tr, *dst, src)
                        };
                        *dst = _mm256_blendv_pd(*dst, out, m);
                    }
                    let out = if e.front_to_back {
                        _mm256_fmadd_pd(tr, alpha, acc[3])
                    } else {
                        _mm256_fmadd_pd(tr, acc[3], alpha)
                    };
                    acc[3] = _mm256_blendv_pd(acc[3], out, m);
                }
                for (p, v) in planes.into_iter().zip(acc) {
                    store(lanes, p, v);
                }
            }
            c0 = c1 + 1;
        }
        n
    }
}

/// One row of the ceiling's samples (see `ceiling.rs`), eight at a time
/// (then four) through the block kernels' sampler: voxel indices
/// `first + i·step` clamped to the grid, `i < n` (the last `n mod 4` left
/// out); returns their sum and how many it took.
///
/// # Safety
/// The CPU must have AVX2 and FMA, `k.fits256()`, and `k` as [`LightKernel`]
/// says.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn sample_row(
    k: &LightKernel<'_>,
    first: tvr_scene::DVec3,
    step: tvr_scene::DVec3,
    n: usize,
) -> (f64, usize) {
    // SAFETY: the caller guarantees AVX2 and FMA and the kernel's conditions,
    // which the samplers need; the store is into `out`, four lanes.
    unsafe {
        let m = n as f64;
        let (lo, hi) = (sp(-0.5), sp(m - 0.5));
        let all = expand(0xf);
        let mut sum = sp(0.0);
        let mut i = 0;
        let at = |i: usize| {
            let iv = iota(i);
            let axis = |o: f64, d: f64| {
                _mm256_min_pd(_mm256_max_pd(_mm256_fmadd_pd(iv, sp(d), sp(o)), lo), hi)
            };
            [
                axis(first.x, step.x),
                axis(first.y, step.y),
                axis(first.z, step.z),
            ]
        };
        // Eight at a time, as the block kernels take them.
        while i + 7 < n {
            let [(a, _), (b, _)] = k.owned_density_pair(at(i), all, at(i + 4), all);
            sum = _mm256_add_pd(sum, _mm256_add_pd(a, b));
            i += 8;
        }
        if i + 3 < n {
            let (d, _) = k.owned_density(at(i), all);
            sum = _mm256_add_pd(sum, d);
            i += 4;
        }
        let mut out = [0.0f64; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), sum);
        (out.iter().sum(), i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::Classifier;
    use tvr_transfer::{Curve, TransferFunction};

    /// R, G, B, A of four densities by the kernels' segment and channel
    /// lookups.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, and `f` must be tables of
    /// `Classifier::fine`.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn classify4(f: &Fine, d: [f64; 4]) -> [[f64; 4]; 4] {
        // SAFETY: the caller guarantees AVX2 and FMA and the tables; the
        // loads and stores are of four-element arrays.
        unsafe {
            let dv = _mm256_loadu_pd(d.as_ptr());
            let m = expand(0xf);
            let s = segment(f, dv, m);
            std::array::from_fn(|c| {
                let mut out = [0.0; 4];
                _mm256_storeu_pd(out.as_mut_ptr(), channel(f, c, s, dv, m));
                out
            })
        }
    }

    /// Densities and lanes of [`LightKernel::owned_density_pair`] and of
    /// [`LightKernel::owned_density`] twice, at the same voxel indices.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `k.fits256()`, and `k` as
    /// [`LightKernel`] says.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn pair_and_two(
        k: &LightKernel<'_>,
        v: [[f64; 8]; 3],
        m: u8,
    ) -> ([[f64; 8]; 2], [[f64; 8]; 2]) {
        // SAFETY: the caller guarantees AVX2 and FMA and the kernel's
        // conditions; the loads and stores take four-lane halves of
        // eight-element arrays.
        unsafe {
            let half = |h: usize| v.map(|a| _mm256_loadu_pd(a.as_ptr().add(4 * h)));
            let (va, vb, ma, mb) = (half(0), half(1), expand(m & 0xf), expand(m >> 4));
            let pair = k.owned_density_pair(va, ma, vb, mb);
            let two = [k.owned_density(va, ma), k.owned_density(vb, mb)];
            let out = |r: [(__m256d, __m256d); 2]| {
                let (mut d, mut l) = ([0.0; 8], [0.0; 8]);
                for (h, (dh, lh)) in r.into_iter().enumerate() {
                    _mm256_storeu_pd(d.as_mut_ptr().add(4 * h), _mm256_and_pd(dh, lh));
                    _mm256_storeu_pd(l.as_mut_ptr().add(4 * h), _mm256_and_pd(lh, sp(1.0)));
                }
                [d, l]
            };
            (out(pair), out(two))
        }
    }

    /// The kernels' ownership test (one compare against `owned_below` per
    /// face) is the regions' rule `vlo ≤ v < vhi`, or `v ≤ vhi` where the
    /// top is closed, also exactly on the faces and a float beside them.
    #[test]
    fn ownership_is_the_regions_rule_on_and_beside_the_faces() {
        if !crate::avx2_or_skip() {
            return;
        }
        let (vlo, vhi) = ([-0.5, 2.0, 0.3], [19.5, 12.5, 14.0]);
        for closed in [[true, true, false], [false, false, true]] {
            let k = LightKernel {
                data: &[],
                bricked: &[],
                bricked16: &[],
                inv_levels: 1.0,
                dims: [1; 3],
                origin: [0; 3],
                global: [1; 3],
                empty: &[],
                bricks: [1; 3],
                brick_origin: [0; 3],
                xs: &[0.0, f64::INFINITY],
                alpha0: &[0.0],
                slope: &[0.0],
                start: &[0],
                vlo,
                vhi,
                closed,
                stop: 0.0,
                base: tvr_scene::DVec3::ZERO,
                step: tvr_scene::DVec3::ZERO,
                exponent: 0.0,
            };
            let (mut inside, mut outside) = (0, 0);
            for a in 0..3 {
                let near = |x: f64| [x.next_down(), x, x.next_up()];
                let xs: Vec<f64> = near(vlo[a]).into_iter().chain(near(vhi[a])).collect();
                for group in xs.chunks(4) {
                    let mut lanes = [[1.0f64; 4]; 3];
                    for (l, &x) in group.iter().enumerate() {
                        lanes[a][l] = x;
                    }
                    let want = |l: usize| {
                        (0..3).all(|b| {
                            let v = lanes[b][l];
                            v >= vlo[b] && (v < vhi[b] || closed[b] && v <= vhi[b])
                        })
                    };
                    // SAFETY: the CPU has AVX2 and FMA (checked above).
                    let got = unsafe {
                        let v = lanes.map(|x| _mm256_loadu_pd(x.as_ptr()));
                        bits(k.owned(v, expand(0xf)))
                    };
                    for (l, x) in group.iter().enumerate() {
                        assert_eq!(
                            got >> l & 1 == 1,
                            want(l),
                            "axis {a}, closed {closed:?}: {x}"
                        );
                        if want(l) {
                            inside += 1;
                        } else {
                            outside += 1;
                        }
                    }
                }
            }
            assert!(
                inside > 0 && outside > 0,
                "{inside} inside, {outside} outside"
            );
        }
    }

    /// The pair sampler on both bricked copies, `u16` (12-bit data) and
    /// `f32` (data that no integer range reproduces).
    #[test]
    fn the_pair_sampler_equals_two_four_lane_samples_bit_for_bit() {
        if !crate::avx2_or_skip() {
            return;
        }
        for voxels in [crate::Voxels::U16, crate::Voxels::F32] {
            pair_sampler_equals_two_four_lane_samples(voxels);
        }
    }

    fn pair_sampler_equals_two_four_lane_samples(voxels: crate::Voxels) {
        let mut next = crate::uniforms();
        let dims = [21, 13, 18];
        let levels = (voxels == crate::Voxels::U16).then_some(4095.0);
        let vol = tvr_volume::Densities {
            dims,
            data: (0..dims.iter().product())
                .map(|_| match levels {
                    Some(l) => ((next() * l).round() / l) as f32,
                    None => next() as f32,
                })
                .collect(),
        };
        let field = crate::Field::whole(&vol);
        let bricks = crate::Bricks::new(&field, levels);
        assert_eq!(
            bricks.voxels(),
            voxels,
            "the test needs the {voxels:?} copy"
        );
        let field = field.with_bricks(&bricks);
        let grid = crate::field::brick_grid(dims);
        let (bricked, bricked16, inv_levels) = field.brick_views();
        // Every third brick empty; or no flags at all (as the ceiling).
        let flags: Vec<i32> = (0..grid.iter().product())
            .map(|b| (b % 3 == 1) as i32)
            .collect();
        let mut live = std::collections::BTreeMap::new();
        // The whole grid, and a region of a larger one (as a rank holds).
        let cases = [[0; 3], [3, 2, 5]]
            .into_iter()
            .flat_map(|o| [(o, &flags[..]), (o, &[][..])]);
        for (origin, empty) in cases {
            let shift = |x: [f64; 3]| std::array::from_fn(|a| x[a] + origin[a] as f64);
            // Owned lanes stay on held voxels: a region's own box starts at
            // or past its first held voxel (the clamp below 0 is the
            // volume's edge only).
            let whole = origin == [0; 3];
            let lo = if whole {
                [-0.5, 2.0, -0.5]
            } else {
                [0.0, 2.0, 0.3]
            };
            let k = LightKernel {
                data: field.data,
                bricked,
                bricked16,
                inv_levels,
                dims,
                origin,
                global: std::array::from_fn(|a| dims[a] + origin[a] + 4 * usize::from(!whole)),
                empty,
                bricks: grid,
                brick_origin: origin,
                xs: &[0.0, f64::INFINITY],
                alpha0: &[0.0],
                slope: &[0.0],
                start: &[0],
                // A region smaller than the grid, so some lanes are not owned.
                vlo: shift(lo),
                vhi: shift([19.5, 12.5, 14.0]),
                closed: [true, true, false],
                stop: 0.0,
                base: tvr_scene::DVec3::ZERO,
                step: tvr_scene::DVec3::ZERO,
                exponent: 0.0,
            };
            for case in 0..2000 {
                // Voxel indices a little beyond the grid on every side.
                let v: [[f64; 8]; 3] = std::array::from_fn(|a| {
                    std::array::from_fn(|_| {
                        origin[a] as f64 + next() * (dims[a] as f64 + 2.0) - 1.5
                    })
                });
                let m = (next() * 256.0) as u8;
                // SAFETY: the CPU has AVX2 and FMA (checked above).
                let (pair, two) = unsafe { pair_and_two(&k, v, m) };
                for lane in 0..8 {
                    assert_eq!(
                        (pair[0][lane].to_bits(), pair[1][lane]),
                        (two[0][lane].to_bits(), two[1][lane]),
                        "{voxels:?}, case {case}, lane {lane}, origin {origin:?}, flags {}: {:?}",
                        !empty.is_empty(),
                        v.map(|a| a[lane])
                    );
                }
                *live.entry(empty.is_empty()).or_insert(0) +=
                    two[1].iter().filter(|&&l| l == 1.0).count();
            }
        }
        // Not vacuous: many lanes sampled, and the flags cleared some.
        let (with_flags, without) = (live[&false], live[&true]);
        assert!(with_flags > 2000 && without > with_flags + 1000, "{live:?}");
    }

    #[test]
    fn curves_in_registers_and_by_gathers_match_the_classifier() {
        if !crate::avx2_or_skip() {
            return;
        }
        let mut next = crate::uniforms();
        // 1 to 24 shown segments: one, two, three and four registers of
        // the in-register tables (up to 16), then the gathers; with a run
        // of zero opacity below, above or neither (the shown tables leave
        // those out).
        let mut seen = [false; 5];
        let (mut constant_red, mut varying_red) = (false, false);
        for points in 0..26usize {
            let alpha = if points == 0 {
                Curve::new(vec![(0.5, 0.3)]).unwrap()
            } else {
                let pts = (0..points)
                    .map(|i| {
                        let x = (i as f64 + 0.5 + 0.4 * next()) / points as f64;
                        let zero = points > 3
                            && match points % 3 {
                                1 => i < 2,
                                2 => i + 2 >= points,
                                _ => false,
                            };
                        (x, if zero { 0.0 } else { 0.05 + 0.95 * next() })
                    })
                    .collect();
                Curve::new(pts).unwrap()
            };
            let tf = TransferFunction {
                curves: [
                    // Constant (0.9) from 0.05 on: over the shown
                    // segments only where a zero run below reaches there.
                    // No curve has a point at 0 or 1, so densities below
                    // the first point (0.02) and above the last are
                    // clamped to them.
                    Curve::new(vec![(0.02, 0.1), (0.05, 0.9)]).unwrap(),
                    Curve::new(vec![(0.1, 0.3), (0.8, 0.7)]).unwrap(),
                    Curve::new(vec![(0.6, 0.2)]).unwrap(),
                    alpha,
                ],
            };
            let cls = Classifier::new(&tf);
            let fine = cls.fine();
            let shown = fine.shown.as_deref().unwrap();
            let segments = shown.segments;
            assert_eq!(
                in_registers(&fine).is_some(),
                segments <= 16,
                "{points} points"
            );
            seen[segments.div_ceil(4).min(5) - 1] = true;
            constant_red |= shown.constant[0].is_some();
            varying_red |= shown.constant[0].is_none();
            // Densities are at least 0; above 1 the curves are constant.
            let (lo, hi) = (fine.zero_below.max(0.0), fine.zero_above.min(1.2));
            for _ in 0..500 {
                // Densities the kernels classify, beyond the control
                // points too, some exactly at the segment starts.
                let d: [f64; 4] = std::array::from_fn(|_| {
                    let u = next();
                    let at = fine.ends[(next() * (fine.ends.len() - 1) as f64) as usize];
                    if u < 0.2 && at >= lo && at < hi {
                        at
                    } else {
                        lo + (hi - lo) * next()
                    }
                });
                // SAFETY: the CPU has AVX2 and FMA (checked above).
                let got = unsafe { classify4(&fine, d) };
                for (lane, &dl) in d.iter().enumerate() {
                    let want = cls.rgba(dl);
                    for c in 0..4 {
                        let diff = (got[c][lane] - want[c]).abs();
                        assert!(
                            diff < 1e-12,
                            "{segments} segments, d = {dl}, channel {c}: {} vs {}",
                            got[c][lane],
                            want[c]
                        );
                    }
                }
            }
        }
        assert_eq!(seen, [true; 5], "one to four registers and the gathers");
        assert!(constant_red && varying_red, "red constant and not");
    }
}
