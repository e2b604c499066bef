//! The lanes interface on AVX-512 F: sixteen `f32` lanes in a `zmm`
//! register, masks in mask registers, the `f64` positions in two
//! registers of eight.

#![cfg(target_arch = "x86_64")]

use super::lanes::Lanes;
use std::arch::x86_64::*;

/// Proof that the CPU has AVX-512 F (and AVX2, FMA): made only by
/// [`Avx512::detect`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx512(());

impl Avx512 {
    /// The token, where the CPU has AVX-512 F, AVX2 and FMA.
    pub(crate) fn detect() -> Option<Avx512> {
        (is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma"))
        .then_some(Avx512(()))
    }
}

/// Register operations: the token proves the instructions run here.
macro_rules! reg {
    ($e:expr) => {
        // SAFETY: an `Avx512` token exists only where the CPU has AVX-512 F
        // (`Avx512::detect`), and this reads and writes no memory.
        unsafe { $e }
    };
}

/// Two halves of eight lanes as one of sixteen.
#[inline(always)]
fn join_i(lo: __m256i, hi: __m256i) -> __m512i {
    reg!(_mm512_inserti64x4::<1>(_mm512_castsi256_si512(lo), hi))
}

/// Two halves of eight lanes as one of sixteen.
#[inline(always)]
fn join_f(lo: __m256, hi: __m256) -> __m512 {
    reg!(_mm512_castpd_ps(_mm512_insertf64x4::<1>(
        _mm512_castps_pd(_mm512_castps256_ps512(lo)),
        _mm256_castps_pd(hi)
    )))
}

/// The lanes below `n`.
#[inline(always)]
fn first_m(n: usize) -> __mmask16 {
    if n >= 16 {
        0xffff
    } else {
        ((1u32 << n) - 1) as __mmask16
    }
}

/// Sixteen pairs gathered as `[p0 … p7]`, `[p8 … p15]` (64-bit elements,
/// low half first) to the vectors of their first and second elements.
#[inline(always)]
fn split_pairs(a: __m512i, b: __m512i) -> (__m512, __m512) {
    reg!({
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
        let (a, b) = (_mm512_castsi512_ps(a), _mm512_castsi512_ps(b));
        (
            _mm512_permutex2var_ps(a, even, b),
            _mm512_permutex2var_ps(a, odd, b),
        )
    })
}

impl Lanes for Avx512 {
    const W: usize = 16;
    type F = __m512;
    type I = __m512i;
    type D = [__m512d; 2];
    type M = __mmask16;

    #[inline(always)]
    fn splat(self, x: f32) -> __m512 {
        reg!(_mm512_set1_ps(x))
    }
    #[inline(always)]
    fn iota(self, i: usize) -> __m512 {
        reg!(_mm512_add_ps(
            _mm512_set1_ps(i as f32),
            _mm512_setr_ps(0., 1., 2., 3., 4., 5., 6., 7., 8., 9., 10., 11., 12., 13., 14., 15.)
        ))
    }
    #[inline(always)]
    fn add(self, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_add_ps(a, b))
    }
    #[inline(always)]
    fn sub(self, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_sub_ps(a, b))
    }
    #[inline(always)]
    fn mul(self, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_mul_ps(a, b))
    }
    #[inline(always)]
    fn div(self, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_div_ps(a, b))
    }
    #[inline(always)]
    fn fma(self, a: __m512, b: __m512, c: __m512) -> __m512 {
        reg!(_mm512_fmadd_ps(a, b, c))
    }
    #[inline(always)]
    fn min(self, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_min_ps(a, b))
    }
    #[inline(always)]
    fn max(self, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_max_ps(a, b))
    }
    #[inline(always)]
    fn floor(self, a: __m512) -> __m512 {
        reg!(_mm512_roundscale_ps::<
            { _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC },
        >(a))
    }
    #[inline(always)]
    fn lt(self, a: __m512, b: __m512) -> __mmask16 {
        reg!(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b))
    }
    #[inline(always)]
    fn le(self, a: __m512, b: __m512) -> __mmask16 {
        reg!(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b))
    }
    #[inline(always)]
    fn gt(self, a: __m512, b: __m512) -> __mmask16 {
        reg!(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b))
    }
    #[inline(always)]
    fn ge(self, a: __m512, b: __m512) -> __mmask16 {
        reg!(_mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b))
    }
    #[inline(always)]
    fn select(self, m: __mmask16, a: __m512, b: __m512) -> __m512 {
        reg!(_mm512_mask_blend_ps(m, b, a))
    }
    #[inline(always)]
    fn and(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    fn any(self, m: __mmask16) -> bool {
        m != 0
    }
    #[inline(always)]
    fn all(self, m: __mmask16) -> bool {
        m == 0xffff
    }
    #[inline(always)]
    fn count(self, m: __mmask16) -> u32 {
        m.count_ones()
    }
    #[inline(always)]
    fn first(self, n: usize) -> __mmask16 {
        first_m(n)
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m512i {
        reg!(_mm512_set1_epi32(x))
    }
    #[inline(always)]
    fn add_i(self, a: __m512i, b: __m512i) -> __m512i {
        reg!(_mm512_add_epi32(a, b))
    }
    #[inline(always)]
    fn sub_i(self, a: __m512i, b: __m512i) -> __m512i {
        reg!(_mm512_sub_epi32(a, b))
    }
    #[inline(always)]
    fn mul_i(self, a: __m512i, b: __m512i) -> __m512i {
        reg!(_mm512_mullo_epi32(a, b))
    }
    #[inline(always)]
    fn and_i(self, a: __m512i, b: __m512i) -> __m512i {
        reg!(_mm512_and_si512(a, b))
    }
    #[inline(always)]
    fn or_i(self, a: __m512i, b: __m512i) -> __m512i {
        reg!(_mm512_or_si512(a, b))
    }
    #[inline(always)]
    fn shr_i<const S: i32>(self, a: __m512i) -> __m512i {
        reg!(_mm512_srl_epi32(a, _mm_cvtsi32_si128(S)))
    }
    #[inline(always)]
    fn shl_i<const S: i32>(self, a: __m512i) -> __m512i {
        reg!(_mm512_sll_epi32(a, _mm_cvtsi32_si128(S)))
    }
    #[inline(always)]
    fn inc_i(self, a: __m512i, m: __mmask16) -> __m512i {
        reg!(_mm512_mask_add_epi32(a, m, a, _mm512_set1_epi32(1)))
    }
    #[inline(always)]
    fn zero_i(self, a: __m512i) -> __mmask16 {
        reg!(_mm512_cmpeq_epi32_mask(a, _mm512_setzero_si512()))
    }
    #[inline(always)]
    fn to_i(self, a: __m512) -> __m512i {
        reg!(_mm512_cvttps_epi32(a))
    }
    #[inline(always)]
    fn to_f(self, a: __m512i) -> __m512 {
        reg!(_mm512_cvtepi32_ps(a))
    }
    #[inline(always)]
    fn bits(self, a: __m512) -> __m512i {
        reg!(_mm512_castps_si512(a))
    }
    #[inline(always)]
    fn of_bits(self, a: __m512i) -> __m512 {
        reg!(_mm512_castsi512_ps(a))
    }
    #[inline(always)]
    fn splat_d(self, x: f64) -> [__m512d; 2] {
        reg!([_mm512_set1_pd(x); 2])
    }
    #[inline(always)]
    fn iota_d(self, i: usize) -> [__m512d; 2] {
        reg!({
            let b = _mm512_set1_pd(i as f64);
            [
                _mm512_add_pd(b, _mm512_setr_pd(0., 1., 2., 3., 4., 5., 6., 7.)),
                _mm512_add_pd(b, _mm512_setr_pd(8., 9., 10., 11., 12., 13., 14., 15.)),
            ]
        })
    }
    #[inline(always)]
    fn fma_d(self, a: [__m512d; 2], b: [__m512d; 2], c: [__m512d; 2]) -> [__m512d; 2] {
        reg!([
            _mm512_fmadd_pd(a[0], b[0], c[0]),
            _mm512_fmadd_pd(a[1], b[1], c[1])
        ])
    }
    #[inline(always)]
    fn mul_d(self, a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
        reg!([_mm512_mul_pd(a[0], b[0]), _mm512_mul_pd(a[1], b[1])])
    }
    #[inline(always)]
    fn div_d(self, a: [__m512d; 2], b: [__m512d; 2]) -> [__m512d; 2] {
        reg!([_mm512_div_pd(a[0], b[0]), _mm512_div_pd(a[1], b[1])])
    }
    #[inline(always)]
    fn clamp_d(self, a: [__m512d; 2], lo: f64, hi: f64) -> [__m512d; 2] {
        reg!({
            let (lo, hi) = (_mm512_set1_pd(lo), _mm512_set1_pd(hi));
            [
                _mm512_min_pd(_mm512_max_pd(a[0], lo), hi),
                _mm512_min_pd(_mm512_max_pd(a[1], lo), hi),
            ]
        })
    }
    #[inline(always)]
    fn positive_d(self, a: [__m512d; 2]) -> __mmask16 {
        reg!({
            let z = _mm512_setzero_pd();
            let lo = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(a[0], z) as u16;
            let hi = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(a[1], z) as u16;
            lo | hi << 8
        })
    }
    #[inline(always)]
    fn in_box_d(self, v: &[[__m512d; 2]; 3], lo: &[f64; 3], hi: &[f64; 3]) -> __mmask16 {
        reg!({
            let mut m = [0xffu8; 2];
            for (h, mh) in m.iter_mut().enumerate() {
                for a in 0..3 {
                    *mh =
                        _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(*mh, v[a][h], _mm512_set1_pd(lo[a]));
                    *mh =
                        _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(*mh, v[a][h], _mm512_set1_pd(hi[a]));
                }
            }
            m[0] as u16 | (m[1] as u16) << 8
        })
    }
    #[inline(always)]
    fn floor_frac_d(self, a: [__m512d; 2]) -> (__m512i, __m512) {
        reg!({
            let z = _mm512_setzero_pd();
            let (c0, c1) = (_mm512_max_pd(a[0], z), _mm512_max_pd(a[1], z));
            const FLOOR: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;
            let (f0, f1) = (
                _mm512_roundscale_pd::<FLOOR>(c0),
                _mm512_roundscale_pd::<FLOOR>(c1),
            );
            let i = join_i(_mm512_cvttpd_epi32(f0), _mm512_cvttpd_epi32(f1));
            let fr = join_f(
                _mm512_cvtpd_ps(_mm512_sub_pd(c0, f0)),
                _mm512_cvtpd_ps(_mm512_sub_pd(c1, f1)),
            );
            (i, fr)
        })
    }
    #[inline(always)]
    fn to_f_d(self, a: [__m512d; 2]) -> __m512 {
        reg!(join_f(_mm512_cvtpd_ps(a[0]), _mm512_cvtpd_ps(a[1])))
    }
    #[inline(always)]
    fn sum(self, a: __m512) -> f64 {
        let mut out = [0.0f32; 16];
        // SAFETY: the token proves AVX-512 F; the store writes `out`'s 16
        // lanes.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), a) };
        out.iter().map(|&x| x as f64).sum()
    }
    #[inline(always)]
    fn lut16(self, t: &[f32; 16], i: __m512i) -> __m512 {
        // SAFETY: the token proves AVX-512 F; the load reads `t`'s 16
        // entries.
        unsafe { _mm512_permutexvar_ps(i, _mm512_loadu_ps(t.as_ptr())) }
    }
    #[inline(always)]
    unsafe fn load(self, p: *const f32, n: usize) -> __m512 {
        // SAFETY: the token proves AVX-512 F; the caller guarantees
        // `p..p + n` readable, and the masked load reads no other lane.
        unsafe { _mm512_maskz_loadu_ps(first_m(n), p) }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32, n: usize, v: __m512) {
        // SAFETY: the token proves AVX-512 F; the caller guarantees
        // `p..p + n` writable, and the masked store writes no other lane.
        unsafe { _mm512_mask_storeu_ps(p, first_m(n), v) }
    }
    #[inline(always)]
    unsafe fn gather(self, t: *const f32, i: __m512i, m: __mmask16) -> __m512 {
        // SAFETY: the token proves AVX-512 F; the caller guarantees `t + i`
        // readable in the lanes of `m`, the only lanes the gather reads.
        unsafe { _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), m, i, t) }
    }
    #[inline(always)]
    unsafe fn gather_i(self, t: *const i32, i: __m512i, m: __mmask16) -> __m512i {
        // SAFETY: as `gather`.
        unsafe { _mm512_mask_i32gather_epi32::<4>(_mm512_setzero_si512(), m, i, t) }
    }
    #[inline(always)]
    unsafe fn pairs_u8(self, t: *const u8, i: __m512i, m: __mmask16) -> (__m512, __m512) {
        // SAFETY: the token proves AVX-512 F; the caller guarantees four
        // bytes at `t + i` readable in the lanes of `m`, the only lanes
        // gathered (as one 32-bit element at a byte address).
        unsafe {
            let q = _mm512_mask_i32gather_epi32::<1>(_mm512_setzero_si512(), m, i, t as *const i32);
            let byte = _mm512_set1_epi32(0xff);
            let lo = _mm512_cvtepi32_ps(_mm512_and_si512(q, byte));
            let hi = _mm512_and_si512(_mm512_srli_epi32::<8>(q), byte);
            (lo, _mm512_cvtepi32_ps(hi))
        }
    }
    #[inline(always)]
    unsafe fn pairs_u16(self, t: *const u16, i: __m512i, m: __mmask16) -> (__m512, __m512) {
        // SAFETY: the token proves AVX-512 F; the caller guarantees both
        // `u16` at `t + i` readable in the lanes of `m`, the only lanes
        // gathered (as one 32-bit element).
        unsafe {
            let q = _mm512_mask_i32gather_epi32::<2>(_mm512_setzero_si512(), m, i, t as *const i32);
            let lo = _mm512_cvtepi32_ps(_mm512_and_si512(q, _mm512_set1_epi32(0xffff)));
            (lo, _mm512_cvtepi32_ps(_mm512_srli_epi32::<16>(q)))
        }
    }
    #[inline(always)]
    unsafe fn pairs_f32(self, t: *const f32, i: __m512i, m: __mmask16) -> (__m512, __m512) {
        // SAFETY: the token proves AVX-512 F; the caller guarantees both
        // `f32` at `t + i` readable in the lanes of `m`, the only lanes
        // gathered (as one 64-bit element, eight lanes a gather).
        unsafe {
            let z = _mm512_setzero_si512();
            let p = t as *const i64;
            let a = _mm512_mask_i32gather_epi64::<4>(z, m as u8, _mm512_castsi512_si256(i), p);
            let hi = _mm512_extracti64x4_epi64::<1>(i);
            let b = _mm512_mask_i32gather_epi64::<4>(z, (m >> 8) as u8, hi, p);
            split_pairs(a, b)
        }
    }
    #[inline(always)]
    unsafe fn pairs_all(self, t: *const f32, i: __m512i) -> (__m512, __m512) {
        // SAFETY: the caller guarantees every lane's pair readable.
        unsafe { self.pairs_f32(t, i, 0xffff) }
    }
}
