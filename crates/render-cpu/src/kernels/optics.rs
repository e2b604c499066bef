//! The optical model of `docs/design.md`, one formula a function, in `W`
//! lanes of `f32` ([`Lanes`]). Each kernel evaluates these and nothing
//! else of the model.
//!
//! Precision (the design's bound: 1e-3 max abs a channel, 1e-5 mean abs,
//! against the `f64` reference): everything here is `f32`. Only the
//! sample *positions* are `f64` (`Lanes::D`, in the kernels' first
//! stage): an `f32` voxel index near `n` is off by up to `ulp(n)/2`
//! (`8e-6` voxels at 256), which a density gradient of about one a voxel
//! and a curve of slope 5000 turn into up to 4e-2 of opacity. Measured
//! (positions in `f32`, test
//! `a_steep_curve_on_a_large_noisy_volume_stays_within_the_bound`'s
//! scene at 64², 300 slices): 7.5e-2 max abs, 2.0e-5 mean abs, past the
//! bound, against 1.1e-4 and 1.0e-6 with `f64` positions (the random
//! scenes' small volumes passed either way: 8.0e-5). The position's floor
//! and fraction are taken in `f64` and the fraction rounded to `f32` once
//! (`3e-8` voxels).

use super::lanes::Lanes;

/// `a + f·(b − a)`.
#[inline(always)]
pub(crate) fn lerp<L: Lanes>(l: L, a: L::F, b: L::F, f: L::F) -> L::F {
    l.fma(f, l.sub(b, a), a)
}

/// Trilinear interpolation of the eight voxels around a sample, given as
/// pairs along `x` (`c[r] = (v(x, r), v(x + 1, r))` for the rows
/// `r = (y, z), (y + 1, z), (y, z + 1), (y + 1, z + 1)`), at fractions
/// `(fx, fy, fz)`:
/// `d = lerp(lerp(c₀₀, c₁₀, fy), lerp(c₀₁, c₁₁, fy), fz)`,
/// `c_r = lerp(v(x, r), v(x + 1, r), fx)`.
#[inline(always)]
pub(crate) fn trilinear<L: Lanes>(l: L, c: [(L::F, L::F); 4], f: [L::F; 3]) -> L::F {
    let c00 = lerp(l, c[0].0, c[0].1, f[0]);
    let c10 = lerp(l, c[1].0, c[1].1, f[0]);
    let c01 = lerp(l, c[2].0, c[2].1, f[0]);
    let c11 = lerp(l, c[3].0, c[3].1, f[0]);
    lerp(l, lerp(l, c00, c10, f[1]), lerp(l, c01, c11, f[1]), f[2])
}

/// A transfer curve on its segment: `c(d) = c_s + m_s·(d − x_s)`, the
/// value `c_s` at the segment's start `x_s` and its slope `m_s` (a
/// difference from the start, not a line through 0: with `m_s` in the
/// thousands `c_s − m_s·x_s` would cancel to a few `f32` steps).
#[inline(always)]
pub(crate) fn curve<L: Lanes>(l: L, d: L::F, x: L::F, c: L::F, m: L::F) -> L::F {
    l.fma(m, l.sub(d, x), c)
}

/// Largest opacity and exponent [`transmit`]'s short series takes.
const SMALL_A: f32 = 1.0 / 64.0;
const SMALL_E: f32 = 2.0;

/// The transmittance of one opacity-corrected sample,
/// `(1 − A)^e = 2^(e·log₂(1 − A))` (0 where `1 − A ≤ 0`), with
/// `e = Δ/δ` the sample spacing in voxel spacings: for the eye
/// `e = Δ_slice/|dir·h|/δ`, for the light `e = Δ_slice/(l·h)/δ`.
///
/// Where every lane has `A ≤ 1/64` and `e ≤ 2`, `e^y` with
/// `y = e·ln(1 − A) = −e·A·(1 + A/2 + A²/3 + A³/4 + A⁴/5)` by its series
/// to `y⁴` (relative error below 3e-10); else `log₂` and `2^y` by short
/// polynomials ([`log2`], [`exp2`]): relative error below 1e-7.
#[inline(always)]
pub(crate) fn transmit<L: Lanes>(l: L, a: L::F, e: L::F) -> L::F {
    let small = l.and(l.le(a, l.splat(SMALL_A)), l.le(e, l.splat(SMALL_E)));
    if l.all(small) {
        let mut s = l.splat(1.0 / 5.0);
        for c in [1.0 / 4.0, 1.0 / 3.0, 1.0 / 2.0, 1.0] {
            s = l.fma(s, a, l.splat(c));
        }
        // y = −e·A·s
        let y = l.sub(l.splat(0.0), l.mul(e, l.mul(a, s)));
        let mut p = l.splat(1.0 / 24.0);
        for c in [1.0 / 6.0, 1.0 / 2.0, 1.0, 1.0] {
            p = l.fma(p, y, l.splat(c));
        }
        return p;
    }
    let x = l.sub(l.splat(1.0), a);
    let positive = l.gt(x, l.splat(0.0));
    let x = l.select(positive, x, l.splat(1.0));
    let t = exp2(l, l.mul(e, log2_one_minus(l, a, x)));
    l.select(positive, t, l.splat(0.0))
}

/// The eye sample's opacity and colour weight,
/// `α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)`.
#[inline(always)]
pub(crate) fn sample_alpha<L: Lanes>(l: L, a: L::F, e: L::F) -> L::F {
    l.sub(l.splat(1.0), transmit(l, a, e))
}

/// The light update of one texel: `T_{k+1} = T_k·(1 − α'_light)`
/// `= T_k·(1 − A)^(Δ/(l·h)/δ)`.
#[inline(always)]
pub(crate) fn attenuate<L: Lanes>(l: L, t: L::F, a: L::F, e: L::F) -> L::F {
    l.mul(t, transmit(l, a, e))
}

/// The weight of a sample's colour: `α'·(k_a + k_d·T_k)`, so that it
/// contributes `α'·c·(k_a + k_d·T_k)`.
#[inline(always)]
pub(crate) fn shade<L: Lanes>(l: L, alpha: L::F, tk: L::F, ka: L::F, kd: L::F) -> L::F {
    l.mul(alpha, l.fma(kd, tk, ka))
}

/// Premultiplied *over* of a sample (`src` colour, `alpha`) with the
/// pixel `dst` (RGBA), in the eye order, in the lanes of `m`:
/// front to back `C ← C + (1 − A)·src`, `A ← A + (1 − A)·α'`;
/// back to front `C ← src + (1 − α')·C`, `A ← α' + (1 − α')·A`.
#[inline(always)]
pub(crate) fn over<L: Lanes>(
    l: L,
    front_to_back: bool,
    dst: &mut [L::F; 4],
    src: [L::F; 3],
    alpha: L::F,
    m: L::M,
) {
    let one = l.splat(1.0);
    if front_to_back {
        let tr = l.sub(one, dst[3]);
        for c in 0..3 {
            dst[c] = l.select(m, l.fma(tr, src[c], dst[c]), dst[c]);
        }
        dst[3] = l.select(m, l.fma(tr, alpha, dst[3]), dst[3]);
    } else {
        let tr = l.sub(one, alpha);
        for c in 0..3 {
            dst[c] = l.select(m, l.fma(tr, dst[c], src[c]), dst[c]);
        }
        dst[3] = l.select(m, l.fma(tr, dst[3], alpha), dst[3]);
    }
}

/// `T_k` at light-buffer coordinates `(s, t)` (texel centres at
/// integers): bilinear, indices clamped to `[0, R − 1]`,
/// `T = lerp(lerp(T₀₀, T₁₀, f_s), lerp(T₀₁, T₁₁, f_s), f_t)`. Rows of two
/// or more texels are read by pairs `(i, i + 1)`, `i ∈ [0, R − 2]`, the
/// fraction clamped to `[0, 1]` to match; a NaN coordinate reads a valid
/// texel.
///
/// # Safety
/// `light` must hold `res²` texels, `1 ≤ res ≤ 4096` (indices exact in
/// `f32`).
#[inline(always)]
pub(crate) unsafe fn bilinear<L: Lanes>(l: L, light: &[f32], res: usize, s: L::F, t: L::F) -> L::F {
    if res < 2 {
        return l.splat(light[0]);
    }
    let last = l.splat(res as f32 - 1.0);
    let t0 = l.floor(t);
    let ft = l.sub(t, t0);
    let r = l.splat(res as f32);
    let j0 = l.mul(clamp(l, t0, last), r);
    let j1 = l.mul(clamp(l, l.add(t0, l.splat(1.0)), last), r);
    let i0 = clamp(l, l.floor(s), l.splat(res as f32 - 2.0));
    let fs = clamp(l, l.sub(s, i0), l.splat(1.0));
    // SAFETY: the indices are clamped into the buffer's `res²` texels in
    // every lane (`i0 + 1 ≤ R − 1`), exact in `f32` (the caller's `res`).
    let ((t00, t10), (t01, t11)) = unsafe {
        (
            l.pairs_all(light.as_ptr(), l.to_i(l.add(i0, j0))),
            l.pairs_all(light.as_ptr(), l.to_i(l.add(i0, j1))),
        )
    };
    lerp(l, lerp(l, t00, t10, fs), lerp(l, t01, t11, fs), ft)
}

/// `x` clamped to `[0, hi]`; `min` first, which gives its second
/// operand, the bound, for a NaN.
#[inline(always)]
fn clamp<L: Lanes>(l: L, x: L::F, hi: L::F) -> L::F {
    l.max(l.min(x, hi), l.splat(0.0))
}

/// `log₂ x` for `x = 1 − A`, finite and positive: `x = m·2^k`,
/// `m ∈ [√½, √2)`, `ln m = 2·atanh(z)`, `z = (m − 1)/(m + 1)`,
/// `|z| < 0.172`, by `2z·Σ z^{2i}/(2i + 1)` to `z⁹` (relative error below
/// 3e-9). Where `A < 1 − √½` (`k = 0`), `z = −A/(2 − A)` from `A` itself:
/// `m − 1` from the rounded `1 − A` would lose `A`'s low bits (a relative
/// error of 1e-5 in the logarithm at `A = 0.003`).
#[inline(always)]
fn log2_one_minus<L: Lanes>(l: L, a: L::F, x: L::F) -> L::F {
    let bits = l.bits(x);
    let k = l.sub_i(l.shr_i::<23>(bits), l.splat_i(127));
    let m = l.of_bits(l.or_i(
        l.and_i(bits, l.splat_i(0x007f_ffff)),
        l.splat_i(0x3f80_0000),
    ));
    let big = l.gt(m, l.splat(std::f32::consts::SQRT_2));
    let m = l.select(big, l.mul(m, l.splat(0.5)), m);
    let k = l.to_f(l.inc_i(k, big));
    let one = l.splat(1.0);
    let near = l.lt(a, l.splat(1.0 - std::f32::consts::FRAC_1_SQRT_2));
    let num = l.select(near, l.sub(l.splat(0.0), a), l.sub(m, one));
    let den = l.select(near, l.sub(l.splat(2.0), a), l.add(m, one));
    let k = l.select(near, l.splat(0.0), k);
    let z = l.div(num, den);
    let z2 = l.mul(z, z);
    let mut s = l.splat(2.0 / 9.0);
    for c in [2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0, 2.0] {
        s = l.fma(s, z2, l.splat(c));
    }
    l.fma(l.mul(z, s), l.splat(std::f32::consts::LOG2_E), k)
}

/// `2^y` for `y ≤ 0` (0 below −126): `y = n + f`, `n` the nearest
/// integer, `2^f = e^t`, `t = f·ln 2`, `|t| ≤ 0.347`, by its Taylor series
/// to `t⁷` (relative error below 1e-8), times `2^n` by the exponent bits.
#[inline(always)]
fn exp2<L: Lanes>(l: L, y: L::F) -> L::F {
    let under = l.lt(y, l.splat(-126.0));
    let y = l.max(y, l.splat(-126.0));
    // Round to nearest: adding 1.5·2²³ pushes the fraction out.
    const MAGIC: f32 = 12_582_912.0;
    let shifted = l.add(y, l.splat(MAGIC));
    let n = l.sub(shifted, l.splat(MAGIC));
    let t = l.mul(l.sub(y, n), l.splat(std::f32::consts::LN_2));
    let mut p = l.splat(1.0 / 5040.0);
    for c in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = l.fma(p, t, l.splat(c));
    }
    // n + 127 ≥ 1: a normal power of two.
    let ni = l.sub_i(l.bits(shifted), l.bits(l.splat(MAGIC)));
    let scale = l.of_bits(l.shl_i::<23>(l.add_i(ni, l.splat_i(127))));
    l.select(under, l.splat(0.0), l.mul(p, scale))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::Portable;

    /// The `f32` transmittance against `f64`'s `powf`, over opacities and
    /// exponents the passes use.
    #[test]
    fn transmit_is_within_f32_rounding_of_pow() {
        let mut next = crate::uniforms();
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let a = match i % 4 {
                0 => next() / 64.0,
                1 => next(),
                2 => 1.0 - next() * 1e-3,
                _ => next() * 0.1,
            };
            let e = if i % 3 == 0 {
                next() * 2.0
            } else {
                next() * 25.0
            };
            let (a32, e32) = (a as f32, e as f32);
            let got = transmit(Portable, a32, e32) as f64;
            let want = (1.0 - a32 as f64).powf(e32 as f64);
            let err = (got - want).abs();
            worst = worst.max(err);
            assert!(err <= 4e-7, "A = {a}, e = {e}: {got} vs {want}");
        }
        assert_eq!(transmit(Portable, 1.0, 3.0), 0.0);
        eprintln!("transmit: worst abs error {worst:e}");
    }
}
