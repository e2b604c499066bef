//! The lanes interface in one lane of plain Rust: the fallback where the
//! CPU has no vector kernels, and the scalar loop every vector instance
//! is tested against (the same generic bodies).

use super::lanes::Lanes;

/// One lane, no instruction-set requirement. Its `fma` is a multiply and
/// an add (a fused one would be a libm call without FMA).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Portable;

impl Lanes for Portable {
    const W: usize = 1;
    type F = f32;
    type I = i32;
    type D = f64;
    type M = bool;

    #[inline(always)]
    fn splat(self, x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn iota(self, i: usize) -> f32 {
        i as f32
    }
    #[inline(always)]
    fn add(self, a: f32, b: f32) -> f32 {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: f32, b: f32) -> f32 {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: f32, b: f32) -> f32 {
        a * b
    }
    #[inline(always)]
    fn div(self, a: f32, b: f32) -> f32 {
        a / b
    }
    #[inline(always)]
    fn fma(self, a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
    #[inline(always)]
    fn min(self, a: f32, b: f32) -> f32 {
        if a < b {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn max(self, a: f32, b: f32) -> f32 {
        if a > b {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn floor(self, a: f32) -> f32 {
        a.floor()
    }
    #[inline(always)]
    fn lt(self, a: f32, b: f32) -> bool {
        a < b
    }
    #[inline(always)]
    fn le(self, a: f32, b: f32) -> bool {
        a <= b
    }
    #[inline(always)]
    fn gt(self, a: f32, b: f32) -> bool {
        a > b
    }
    #[inline(always)]
    fn ge(self, a: f32, b: f32) -> bool {
        a >= b
    }
    #[inline(always)]
    fn select(self, m: bool, a: f32, b: f32) -> f32 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn and(self, a: bool, b: bool) -> bool {
        a && b
    }
    #[inline(always)]
    fn any(self, m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn all(self, m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn count(self, m: bool) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn first(self, n: usize) -> bool {
        n > 0
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> i32 {
        x
    }
    #[inline(always)]
    fn add_i(self, a: i32, b: i32) -> i32 {
        a.wrapping_add(b)
    }
    #[inline(always)]
    fn sub_i(self, a: i32, b: i32) -> i32 {
        a.wrapping_sub(b)
    }
    #[inline(always)]
    fn mul_i(self, a: i32, b: i32) -> i32 {
        a.wrapping_mul(b)
    }
    #[inline(always)]
    fn and_i(self, a: i32, b: i32) -> i32 {
        a & b
    }
    #[inline(always)]
    fn or_i(self, a: i32, b: i32) -> i32 {
        a | b
    }
    #[inline(always)]
    fn shr_i<const S: i32>(self, a: i32) -> i32 {
        ((a as u32) >> S) as i32
    }
    #[inline(always)]
    fn shl_i<const S: i32>(self, a: i32) -> i32 {
        ((a as u32) << S) as i32
    }
    #[inline(always)]
    fn inc_i(self, a: i32, m: bool) -> i32 {
        a + m as i32
    }
    #[inline(always)]
    fn zero_i(self, a: i32) -> bool {
        a == 0
    }
    #[inline(always)]
    fn to_i(self, a: f32) -> i32 {
        a as i32
    }
    #[inline(always)]
    fn to_f(self, a: i32) -> f32 {
        a as f32
    }
    #[inline(always)]
    fn bits(self, a: f32) -> i32 {
        a.to_bits() as i32
    }
    #[inline(always)]
    fn of_bits(self, a: i32) -> f32 {
        f32::from_bits(a as u32)
    }
    #[inline(always)]
    fn splat_d(self, x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn iota_d(self, i: usize) -> f64 {
        i as f64
    }
    #[inline(always)]
    fn fma_d(self, a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
    #[inline(always)]
    fn mul_d(self, a: f64, b: f64) -> f64 {
        a * b
    }
    #[inline(always)]
    fn div_d(self, a: f64, b: f64) -> f64 {
        a / b
    }
    #[inline(always)]
    fn clamp_d(self, a: f64, lo: f64, hi: f64) -> f64 {
        a.max(lo).min(hi)
    }
    #[inline(always)]
    fn positive_d(self, a: f64) -> bool {
        a > 0.0
    }
    #[inline(always)]
    fn in_box_d(self, v: &[f64; 3], lo: &[f64; 3], hi: &[f64; 3]) -> bool {
        (0..3).all(|k| v[k] >= lo[k] && v[k] < hi[k])
    }
    #[inline(always)]
    fn floor_frac_d(self, a: f64) -> (i32, f32) {
        let c = if a > 0.0 { a } else { 0.0 };
        let f = c.floor();
        (f as i32, (c - f) as f32)
    }
    #[inline(always)]
    fn to_f_d(self, a: f64) -> f32 {
        a as f32
    }
    #[inline(always)]
    fn sum(self, a: f32) -> f64 {
        a as f64
    }
    #[inline(always)]
    fn lut16(self, t: &[f32; 16], i: i32) -> f32 {
        t[i as usize & 15]
    }
    #[inline(always)]
    unsafe fn load(self, p: *const f32, n: usize) -> f32 {
        if n == 0 {
            return 0.0;
        }
        // SAFETY: the caller guarantees `p` is valid for reads of `n ≥ 1`.
        unsafe { *p }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32, n: usize, v: f32) {
        if n > 0 {
            // SAFETY: the caller guarantees `p` is valid for writes of `n ≥ 1`.
            unsafe { *p = v }
        }
    }
    #[inline(always)]
    unsafe fn gather(self, t: *const f32, i: i32, m: bool) -> f32 {
        if !m {
            return 0.0;
        }
        // SAFETY: the caller guarantees `t + i` is readable where `m`.
        unsafe { *t.offset(i as isize) }
    }
    #[inline(always)]
    unsafe fn gather_i(self, t: *const i32, i: i32, m: bool) -> i32 {
        if !m {
            return 0;
        }
        // SAFETY: the caller guarantees `t + i` is readable where `m`.
        unsafe { *t.offset(i as isize) }
    }
    #[inline(always)]
    unsafe fn pairs_u8(self, t: *const u8, i: i32, m: bool) -> (f32, f32) {
        if !m {
            return (0.0, 0.0);
        }
        // SAFETY: the caller guarantees `t + i..t + i + 4` is readable
        // where `m`.
        unsafe {
            let p = t.offset(i as isize);
            (*p as f32, *p.add(1) as f32)
        }
    }
    #[inline(always)]
    unsafe fn pairs_u16(self, t: *const u16, i: i32, m: bool) -> (f32, f32) {
        if !m {
            return (0.0, 0.0);
        }
        // SAFETY: the caller guarantees `t + i..t + i + 2` is readable
        // where `m`.
        unsafe {
            let p = t.offset(i as isize);
            (*p as f32, *p.add(1) as f32)
        }
    }
    #[inline(always)]
    unsafe fn pairs_f32(self, t: *const f32, i: i32, m: bool) -> (f32, f32) {
        if !m {
            return (0.0, 0.0);
        }
        // SAFETY: the caller guarantees `t + i..t + i + 2` is readable
        // where `m`.
        unsafe { self.pairs_all(t, i) }
    }
    #[inline(always)]
    unsafe fn pairs_all(self, t: *const f32, i: i32) -> (f32, f32) {
        // SAFETY: the caller guarantees `t + i..t + i + 2` is readable.
        unsafe {
            let p = t.offset(i as isize);
            (*p, *p.add(1))
        }
    }
}
