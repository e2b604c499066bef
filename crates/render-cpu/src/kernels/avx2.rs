//! The lanes interface on AVX2 + FMA: eight `f32` lanes in a `ymm`
//! register, masks as vector lanes (all bits set), the `f64` positions in
//! two registers of four.

#![cfg(target_arch = "x86_64")]

use super::lanes::Lanes;
use std::arch::x86_64::*;

/// Proof that the CPU has AVX2 and FMA: made only by [`Avx2::detect`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx2(());

impl Avx2 {
    /// The token, where the CPU has AVX2 and FMA.
    pub(crate) fn detect() -> Option<Avx2> {
        (is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")).then_some(Avx2(()))
    }
}

/// Register operations: the token proves the instructions run here.
macro_rules! reg {
    ($e:expr) => {
        // SAFETY: an `Avx2` token exists only where the CPU has AVX2 and
        // FMA (`Avx2::detect`), and this reads and writes no memory.
        unsafe { $e }
    };
}

/// Two masks of four `f64` lanes as one of eight `f32` lanes (2 shuffles).
#[inline(always)]
fn pack(a: __m256d, b: __m256d) -> __m256 {
    reg!({
        let s = _mm256_shuffle_ps::<0b10_00_10_00>(_mm256_castpd_ps(a), _mm256_castpd_ps(b));
        _mm256_castpd_ps(_mm256_permute4x64_pd::<0xD8>(_mm256_castps_pd(s)))
    })
}

/// The lanes below `n` as an integer mask.
#[inline(always)]
fn first_i(n: usize) -> __m256i {
    reg!(_mm256_cmpgt_epi32(
        _mm256_set1_epi32(n.min(8) as i32),
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)
    ))
}

/// Lanes `(lo, hi)` of eight pairs held as `[l0 h0 l1 h1 | l4 h4 l5 h5]`
/// and `[l2 h2 l3 h3 | l6 h6 l7 h7]`.
#[inline(always)]
fn split_pairs(a: __m256, b: __m256) -> (__m256, __m256) {
    reg!((
        _mm256_shuffle_ps::<0b10_00_10_00>(a, b),
        _mm256_shuffle_ps::<0b11_01_11_01>(a, b)
    ))
}

/// Four `f32` pairs at `t + idx` (lanes of `m`, 32-bit mask lanes) as
/// 64-bit elements.
///
/// # Safety
/// The CPU must have AVX2; both `f32` at `t + idx` readable in the lanes
/// of `m`.
#[inline(always)]
unsafe fn gather_pairs4(t: *const f32, idx: __m128i, m: __m128i) -> __m256i {
    // SAFETY: the caller guarantees AVX2 and the reads of the lanes of `m`,
    // the only lanes gathered.
    unsafe {
        _mm256_mask_i32gather_epi64::<4>(
            _mm256_setzero_si256(),
            t as *const i64,
            idx,
            _mm256_cvtepi32_epi64(m),
        )
    }
}

/// The pairs at `t + a` and `t + b` as `[a0 a1 b0 b1]`.
///
/// # Safety
/// The CPU must have AVX2; both pairs readable.
#[inline(always)]
unsafe fn load_two(t: *const f32, a: i32, b: i32) -> __m128i {
    // SAFETY: the caller guarantees AVX2 and both pairs readable; the
    // loads are unaligned 64-bit reads.
    unsafe {
        let at = |o: i32| t.offset(o as isize) as *const __m128i;
        _mm_unpacklo_epi64(_mm_loadl_epi64(at(a)), _mm_loadl_epi64(at(b)))
    }
}

impl Lanes for Avx2 {
    const W: usize = 8;
    type F = __m256;
    type I = __m256i;
    type D = [__m256d; 2];
    type M = __m256;

    #[inline(always)]
    fn splat(self, x: f32) -> __m256 {
        reg!(_mm256_set1_ps(x))
    }
    #[inline(always)]
    fn iota(self, i: usize) -> __m256 {
        reg!(_mm256_add_ps(
            _mm256_set1_ps(i as f32),
            _mm256_setr_ps(0., 1., 2., 3., 4., 5., 6., 7.)
        ))
    }
    #[inline(always)]
    fn add(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_add_ps(a, b))
    }
    #[inline(always)]
    fn sub(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_sub_ps(a, b))
    }
    #[inline(always)]
    fn mul(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_mul_ps(a, b))
    }
    #[inline(always)]
    fn div(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_div_ps(a, b))
    }
    #[inline(always)]
    fn fma(self, a: __m256, b: __m256, c: __m256) -> __m256 {
        reg!(_mm256_fmadd_ps(a, b, c))
    }
    #[inline(always)]
    fn min(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_min_ps(a, b))
    }
    #[inline(always)]
    fn max(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_max_ps(a, b))
    }
    #[inline(always)]
    fn floor(self, a: __m256) -> __m256 {
        reg!(_mm256_floor_ps(a))
    }
    #[inline(always)]
    fn lt(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_cmp_ps::<_CMP_LT_OQ>(a, b))
    }
    #[inline(always)]
    fn le(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_cmp_ps::<_CMP_LE_OQ>(a, b))
    }
    #[inline(always)]
    fn gt(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b))
    }
    #[inline(always)]
    fn ge(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_cmp_ps::<_CMP_GE_OQ>(a, b))
    }
    #[inline(always)]
    fn select(self, m: __m256, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_blendv_ps(b, a, m))
    }
    #[inline(always)]
    fn and(self, a: __m256, b: __m256) -> __m256 {
        reg!(_mm256_and_ps(a, b))
    }
    #[inline(always)]
    fn any(self, m: __m256) -> bool {
        reg!(_mm256_movemask_ps(m)) != 0
    }
    #[inline(always)]
    fn all(self, m: __m256) -> bool {
        reg!(_mm256_movemask_ps(m)) == 0xff
    }
    #[inline(always)]
    fn count(self, m: __m256) -> u32 {
        reg!(_mm256_movemask_ps(m)).count_ones()
    }
    #[inline(always)]
    fn first(self, n: usize) -> __m256 {
        reg!(_mm256_castsi256_ps(first_i(n)))
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m256i {
        reg!(_mm256_set1_epi32(x))
    }
    #[inline(always)]
    fn add_i(self, a: __m256i, b: __m256i) -> __m256i {
        reg!(_mm256_add_epi32(a, b))
    }
    #[inline(always)]
    fn sub_i(self, a: __m256i, b: __m256i) -> __m256i {
        reg!(_mm256_sub_epi32(a, b))
    }
    #[inline(always)]
    fn mul_i(self, a: __m256i, b: __m256i) -> __m256i {
        reg!(_mm256_mullo_epi32(a, b))
    }
    #[inline(always)]
    fn and_i(self, a: __m256i, b: __m256i) -> __m256i {
        reg!(_mm256_and_si256(a, b))
    }
    #[inline(always)]
    fn or_i(self, a: __m256i, b: __m256i) -> __m256i {
        reg!(_mm256_or_si256(a, b))
    }
    #[inline(always)]
    fn shr_i<const S: i32>(self, a: __m256i) -> __m256i {
        reg!(_mm256_srli_epi32::<S>(a))
    }
    #[inline(always)]
    fn shl_i<const S: i32>(self, a: __m256i) -> __m256i {
        reg!(_mm256_slli_epi32::<S>(a))
    }
    #[inline(always)]
    fn inc_i(self, a: __m256i, m: __m256) -> __m256i {
        // Set lanes are −1: subtracting them adds one.
        reg!(_mm256_sub_epi32(a, _mm256_castps_si256(m)))
    }
    #[inline(always)]
    fn zero_i(self, a: __m256i) -> __m256 {
        reg!(_mm256_castsi256_ps(_mm256_cmpeq_epi32(
            a,
            _mm256_setzero_si256()
        )))
    }
    #[inline(always)]
    fn to_i(self, a: __m256) -> __m256i {
        reg!(_mm256_cvttps_epi32(a))
    }
    #[inline(always)]
    fn to_f(self, a: __m256i) -> __m256 {
        reg!(_mm256_cvtepi32_ps(a))
    }
    #[inline(always)]
    fn bits(self, a: __m256) -> __m256i {
        reg!(_mm256_castps_si256(a))
    }
    #[inline(always)]
    fn of_bits(self, a: __m256i) -> __m256 {
        reg!(_mm256_castsi256_ps(a))
    }
    #[inline(always)]
    fn splat_d(self, x: f64) -> [__m256d; 2] {
        reg!([_mm256_set1_pd(x); 2])
    }
    #[inline(always)]
    fn iota_d(self, i: usize) -> [__m256d; 2] {
        reg!({
            let b = _mm256_set1_pd(i as f64);
            [
                _mm256_add_pd(b, _mm256_setr_pd(0., 1., 2., 3.)),
                _mm256_add_pd(b, _mm256_setr_pd(4., 5., 6., 7.)),
            ]
        })
    }
    #[inline(always)]
    fn fma_d(self, a: [__m256d; 2], b: [__m256d; 2], c: [__m256d; 2]) -> [__m256d; 2] {
        reg!([
            _mm256_fmadd_pd(a[0], b[0], c[0]),
            _mm256_fmadd_pd(a[1], b[1], c[1])
        ])
    }
    #[inline(always)]
    fn mul_d(self, a: [__m256d; 2], b: [__m256d; 2]) -> [__m256d; 2] {
        reg!([_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])])
    }
    #[inline(always)]
    fn div_d(self, a: [__m256d; 2], b: [__m256d; 2]) -> [__m256d; 2] {
        reg!([_mm256_div_pd(a[0], b[0]), _mm256_div_pd(a[1], b[1])])
    }
    #[inline(always)]
    fn clamp_d(self, a: [__m256d; 2], lo: f64, hi: f64) -> [__m256d; 2] {
        reg!({
            let (lo, hi) = (_mm256_set1_pd(lo), _mm256_set1_pd(hi));
            [
                _mm256_min_pd(_mm256_max_pd(a[0], lo), hi),
                _mm256_min_pd(_mm256_max_pd(a[1], lo), hi),
            ]
        })
    }
    #[inline(always)]
    fn positive_d(self, a: [__m256d; 2]) -> __m256 {
        reg!({
            let z = _mm256_setzero_pd();
            pack(
                _mm256_cmp_pd::<_CMP_GT_OQ>(a[0], z),
                _mm256_cmp_pd::<_CMP_GT_OQ>(a[1], z),
            )
        })
    }
    #[inline(always)]
    fn in_box_d(self, v: &[[__m256d; 2]; 3], lo: &[f64; 3], hi: &[f64; 3]) -> __m256 {
        reg!({
            let mut m = [_mm256_castsi256_pd(_mm256_set1_epi32(-1)); 2];
            for (h, mh) in m.iter_mut().enumerate() {
                for a in 0..3 {
                    let ge = _mm256_cmp_pd::<_CMP_GE_OQ>(v[a][h], _mm256_set1_pd(lo[a]));
                    let lt = _mm256_cmp_pd::<_CMP_LT_OQ>(v[a][h], _mm256_set1_pd(hi[a]));
                    *mh = _mm256_and_pd(*mh, _mm256_and_pd(ge, lt));
                }
            }
            pack(m[0], m[1])
        })
    }
    #[inline(always)]
    fn floor_frac_d(self, a: [__m256d; 2]) -> (__m256i, __m256) {
        reg!({
            let z = _mm256_setzero_pd();
            let (c0, c1) = (_mm256_max_pd(a[0], z), _mm256_max_pd(a[1], z));
            let (f0, f1) = (_mm256_floor_pd(c0), _mm256_floor_pd(c1));
            let i = _mm256_set_m128i(_mm256_cvttpd_epi32(f1), _mm256_cvttpd_epi32(f0));
            let fr = _mm256_set_m128(
                _mm256_cvtpd_ps(_mm256_sub_pd(c1, f1)),
                _mm256_cvtpd_ps(_mm256_sub_pd(c0, f0)),
            );
            (i, fr)
        })
    }
    #[inline(always)]
    fn to_f_d(self, a: [__m256d; 2]) -> __m256 {
        reg!(_mm256_set_m128(
            _mm256_cvtpd_ps(a[1]),
            _mm256_cvtpd_ps(a[0])
        ))
    }
    #[inline(always)]
    fn sum(self, a: __m256) -> f64 {
        let mut out = [0.0f32; 8];
        // SAFETY: the token proves AVX2; the store writes `out`'s 8 lanes.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), a) };
        out.iter().map(|&x| x as f64).sum()
    }
    #[inline(always)]
    fn lut16(self, t: &[f32; 16], i: __m256i) -> __m256 {
        // SAFETY: the token proves AVX2; the loads read `t[0..8]` and
        // `t[8..16]`.
        unsafe {
            let lo = _mm256_permutevar8x32_ps(_mm256_loadu_ps(t.as_ptr()), i);
            let hi = _mm256_permutevar8x32_ps(_mm256_loadu_ps(t.as_ptr().add(8)), i);
            // Bit 3 of the index into the sign bit, for the blend.
            _mm256_blendv_ps(lo, hi, _mm256_castsi256_ps(_mm256_slli_epi32::<28>(i)))
        }
    }
    #[inline(always)]
    unsafe fn load(self, p: *const f32, n: usize) -> __m256 {
        // SAFETY: the token proves AVX2; the caller guarantees `p..p + n`
        // readable, and the masked load reads no other lane.
        unsafe {
            if n >= 8 {
                _mm256_loadu_ps(p)
            } else {
                _mm256_maskload_ps(p, first_i(n))
            }
        }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32, n: usize, v: __m256) {
        // SAFETY: the token proves AVX2; the caller guarantees `p..p + n`
        // writable, and the masked store writes no other lane.
        unsafe {
            if n >= 8 {
                _mm256_storeu_ps(p, v)
            } else {
                _mm256_maskstore_ps(p, first_i(n), v)
            }
        }
    }
    #[inline(always)]
    unsafe fn gather(self, t: *const f32, i: __m256i, m: __m256) -> __m256 {
        // SAFETY: the token proves AVX2; the caller guarantees `t + i`
        // readable in the lanes of `m`, the only lanes the gather reads.
        unsafe { _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), t, i, m) }
    }
    #[inline(always)]
    unsafe fn gather_i(self, t: *const i32, i: __m256i, m: __m256) -> __m256i {
        // SAFETY: as `gather`.
        unsafe {
            _mm256_mask_i32gather_epi32::<4>(_mm256_setzero_si256(), t, i, _mm256_castps_si256(m))
        }
    }
    #[inline(always)]
    unsafe fn pairs_u8(self, t: *const u8, i: __m256i, m: __m256) -> (__m256, __m256) {
        // SAFETY: the token proves AVX2; the caller guarantees four bytes
        // at `t + i` readable in the lanes of `m`, the only lanes gathered
        // (as one 32-bit element at a byte address).
        unsafe {
            let q = _mm256_mask_i32gather_epi32::<1>(
                _mm256_setzero_si256(),
                t as *const i32,
                i,
                _mm256_castps_si256(m),
            );
            let byte = _mm256_set1_epi32(0xff);
            let lo = _mm256_cvtepi32_ps(_mm256_and_si256(q, byte));
            let hi = _mm256_and_si256(_mm256_srli_epi32::<8>(q), byte);
            (lo, _mm256_cvtepi32_ps(hi))
        }
    }
    #[inline(always)]
    unsafe fn pairs_u16(self, t: *const u16, i: __m256i, m: __m256) -> (__m256, __m256) {
        // SAFETY: the token proves AVX2; the caller guarantees both `u16` at
        // `t + i` readable in the lanes of `m`, the only lanes gathered (as
        // one 32-bit element).
        unsafe {
            let q = _mm256_mask_i32gather_epi32::<2>(
                _mm256_setzero_si256(),
                t as *const i32,
                i,
                _mm256_castps_si256(m),
            );
            let lo = _mm256_cvtepi32_ps(_mm256_and_si256(q, _mm256_set1_epi32(0xffff)));
            (lo, _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(q)))
        }
    }
    #[inline(always)]
    unsafe fn pairs_f32(self, t: *const f32, i: __m256i, m: __m256) -> (__m256, __m256) {
        // SAFETY: the token proves AVX2; the caller guarantees both `f32` at
        // `t + i` readable in the lanes of `m`, the only lanes gathered (as
        // one 64-bit element, four lanes a gather).
        unsafe {
            let mi = _mm256_castps_si256(m);
            // [l0 h0 l1 h1 | l2 h2 l3 h3] and [l4 h4 l5 h5 | l6 h6 l7 h7].
            let a = gather_pairs4(t, _mm256_castsi256_si128(i), _mm256_castsi256_si128(mi));
            let b = gather_pairs4(
                t,
                _mm256_extracti128_si256::<1>(i),
                _mm256_extracti128_si256::<1>(mi),
            );
            // Reorder to [l0 h0 l1 h1 | l4 h4 l5 h5], [l2 h2 l3 h3 | l6 h6 l7 h7].
            let a2 = _mm256_permute2x128_si256::<0x20>(a, b);
            let b2 = _mm256_permute2x128_si256::<0x31>(a, b);
            split_pairs(_mm256_castsi256_ps(a2), _mm256_castsi256_ps(b2))
        }
    }
    #[inline(always)]
    unsafe fn pairs_all(self, t: *const f32, i: __m256i) -> (__m256, __m256) {
        // SAFETY: the token proves AVX2; the caller guarantees both `f32` at
        // `t + i` readable in every lane: eight 64-bit loads (each about
        // half a gather's time on Zen 3).
        unsafe {
            let mut ix = [0i32; 8];
            _mm256_storeu_si256(ix.as_mut_ptr() as *mut __m256i, i);
            let a = _mm256_set_m128i(load_two(t, ix[4], ix[5]), load_two(t, ix[0], ix[1]));
            let b = _mm256_set_m128i(load_two(t, ix[6], ix[7]), load_two(t, ix[2], ix[3]));
            split_pairs(_mm256_castsi256_ps(a), _mm256_castsi256_ps(b))
        }
    }
}
