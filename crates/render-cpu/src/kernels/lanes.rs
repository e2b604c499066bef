//! The small vector interface the kernels are written against: `W` lanes
//! of `f32` (`F`), `i32` (`I`) and `f64` (`D`, for the sample positions
//! only, see [`crate::kernels::optics`]) with a lane mask (`M`).
//!
//! An instance is a zero-sized token ([`super::Portable`],
//! [`super::avx2::Avx2`], [`super::avx512::Avx512`]) that can only be made
//! where the CPU runs its instructions, so the register operations are
//! safe to call; the memory operations are `unsafe` (they check no
//! bounds). The generic bodies are `#[inline(always)]` and instantiated
//! inside `#[target_feature]` entry points, where the intrinsics inline.

/// `W` lanes of `f32`, `i32` and `f64` and their masks.
pub(crate) trait Lanes: Copy {
    /// Lanes per vector.
    const W: usize;
    /// `W` × `f32`.
    type F: Copy;
    /// `W` × `i32`.
    type I: Copy;
    /// `W` × `f64`.
    type D: Copy;
    /// A mask of `W` lanes.
    type M: Copy;

    /// `x` in every lane.
    fn splat(self, x: f32) -> Self::F;
    /// `i + lane` (exact below 2²⁴).
    fn iota(self, i: usize) -> Self::F;
    /// `a + b`.
    fn add(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a − b`.
    fn sub(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a · b`.
    fn mul(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a / b`.
    fn div(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a · b + c` (fused where the instruction set has it).
    fn fma(self, a: Self::F, b: Self::F, c: Self::F) -> Self::F;
    /// `min(a, b)`, `b` where `a` is NaN.
    fn min(self, a: Self::F, b: Self::F) -> Self::F;
    /// `max(a, b)`, `b` where `a` is NaN.
    fn max(self, a: Self::F, b: Self::F) -> Self::F;
    /// `⌊a⌋`.
    fn floor(self, a: Self::F) -> Self::F;
    /// Lanes where `a < b`.
    fn lt(self, a: Self::F, b: Self::F) -> Self::M;
    /// Lanes where `a ≤ b`.
    fn le(self, a: Self::F, b: Self::F) -> Self::M;
    /// Lanes where `a > b`.
    fn gt(self, a: Self::F, b: Self::F) -> Self::M;
    /// Lanes where `a ≥ b`.
    fn ge(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a` in the lanes of `m`, `b` in the others.
    fn select(self, m: Self::M, a: Self::F, b: Self::F) -> Self::F;

    /// Lanes of both.
    fn and(self, a: Self::M, b: Self::M) -> Self::M;
    /// Whether any lane is set.
    fn any(self, m: Self::M) -> bool;
    /// Whether every lane is set.
    fn all(self, m: Self::M) -> bool;
    /// How many lanes are set.
    fn count(self, m: Self::M) -> u32;
    /// The lanes below `n`.
    fn first(self, n: usize) -> Self::M;

    /// `x` in every lane.
    fn splat_i(self, x: i32) -> Self::I;
    /// `a + b`.
    fn add_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a − b`.
    fn sub_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a · b` (low 32 bits).
    fn mul_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a & b`.
    fn and_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a | b`.
    fn or_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a >> S` (logical).
    fn shr_i<const S: i32>(self, a: Self::I) -> Self::I;
    /// `a << S`.
    fn shl_i<const S: i32>(self, a: Self::I) -> Self::I;
    /// `a + 1` in the lanes of `m`.
    fn inc_i(self, a: Self::I, m: Self::M) -> Self::I;
    /// Lanes where `a == 0`.
    fn zero_i(self, a: Self::I) -> Self::M;
    /// `a` truncated toward zero (in range).
    fn to_i(self, a: Self::F) -> Self::I;
    /// `a` as `f32`.
    fn to_f(self, a: Self::I) -> Self::F;
    /// The bits of `a`.
    fn bits(self, a: Self::F) -> Self::I;
    /// `a`'s bits as `f32`.
    fn of_bits(self, a: Self::I) -> Self::F;

    /// `x` in every lane.
    fn splat_d(self, x: f64) -> Self::D;
    /// `i + lane` in `f64`.
    fn iota_d(self, i: usize) -> Self::D;
    /// `a · b + c`.
    fn fma_d(self, a: Self::D, b: Self::D, c: Self::D) -> Self::D;
    /// `a · b`.
    fn mul_d(self, a: Self::D, b: Self::D) -> Self::D;
    /// `a / b`.
    fn div_d(self, a: Self::D, b: Self::D) -> Self::D;
    /// `min(max(a, lo), hi)`.
    fn clamp_d(self, a: Self::D, lo: f64, hi: f64) -> Self::D;
    /// Lanes where `a > 0`.
    fn positive_d(self, a: Self::D) -> Self::M;
    /// Lanes where `lo[k] ≤ v[k] < hi[k]` on all three axes.
    fn in_box_d(self, v: &[Self::D; 3], lo: &[f64; 3], hi: &[f64; 3]) -> Self::M;
    /// `c = max(a, 0)` as `⌊c⌋` in `i32` and its fraction `c − ⌊c⌋` in
    /// `f32` (exact, then rounded once).
    fn floor_frac_d(self, a: Self::D) -> (Self::I, Self::F);
    /// `a` rounded to `f32`.
    fn to_f_d(self, a: Self::D) -> Self::F;
    /// The sum of the lanes.
    fn sum(self, a: Self::F) -> f64;

    /// Entry `i` (`0..16` in every lane) of a 16-entry table, by
    /// permutes in registers.
    fn lut16(self, t: &[f32; 16], i: Self::I) -> Self::F;

    /// Lanes `0..n` at `p`, 0 in the others (not read).
    ///
    /// # Safety
    /// `p..p + n` must be valid for reads, `n ≤ W`.
    unsafe fn load(self, p: *const f32, n: usize) -> Self::F;
    /// Lanes `0..n` of `v` to `p` (the others not written).
    ///
    /// # Safety
    /// `p..p + n` must be valid for writes, `n ≤ W`.
    unsafe fn store(self, p: *mut f32, n: usize, v: Self::F);
    /// `t[i]` in the lanes of `m`, 0 in the others (not read).
    ///
    /// # Safety
    /// `t + i` must be valid for reads in every lane of `m`.
    unsafe fn gather(self, t: *const f32, i: Self::I, m: Self::M) -> Self::F;
    /// `t[i]` in the lanes of `m`, 0 in the others (not read).
    ///
    /// # Safety
    /// `t + i` must be valid for reads in every lane of `m`.
    unsafe fn gather_i(self, t: *const i32, i: Self::I, m: Self::M) -> Self::I;
    /// `(t[i], t[i + 1])` of `u8` in the lanes of `m`, as `f32` (0 in
    /// the others, not read): one 32-bit read at `t + i`.
    ///
    /// # Safety
    /// `t + i..t + i + 4` must be valid for reads in every lane of `m`.
    unsafe fn pairs_u8(self, t: *const u8, i: Self::I, m: Self::M) -> (Self::F, Self::F);
    /// `(t[i], t[i + 1])` of `u16` in the lanes of `m`, as `f32` (0 in
    /// the others, not read).
    ///
    /// # Safety
    /// `t + i..t + i + 2` must be valid for reads in every lane of `m`.
    unsafe fn pairs_u16(self, t: *const u16, i: Self::I, m: Self::M) -> (Self::F, Self::F);
    /// `(t[i], t[i + 1])` in the lanes of `m` (0 in the others, not read).
    ///
    /// # Safety
    /// `t + i..t + i + 2` must be valid for reads in every lane of `m`.
    unsafe fn pairs_f32(self, t: *const f32, i: Self::I, m: Self::M) -> (Self::F, Self::F);
    /// `(t[i], t[i + 1])` in every lane, by loads (for the light lookups,
    /// whose indices are clamped into the buffer in every lane).
    ///
    /// # Safety
    /// `t + i..t + i + 2` must be valid for reads in every lane.
    unsafe fn pairs_all(self, t: *const f32, i: Self::I) -> (Self::F, Self::F);
}
