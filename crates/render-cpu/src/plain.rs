//! The plain row loops in `f64`, sample by sample as the reference takes
//! them: the passes' fallback where the kernels cannot run (a field past
//! their 32-bit indices), and the loops the kernels are tested against.

use crate::context::Ctx;
use crate::kernels::Pixels;
use crate::light::LightBuffer;
use crate::screen::RayRow;
use tvr_scene::DVec3;

impl<'a> Ctx<'a> {
    #[inline(always)]
    pub(crate) fn light_row_body(
        &self,
        row: &mut [f32],
        x0: usize,
        x1: usize,
        base: DVec3,
        step_i: DVec3,
        exponent: f64,
    ) -> u64 {
        let mut n = 0;
        for (i, t) in row.iter_mut().enumerate().take(x1 + 1).skip(x0) {
            if (*t as f64) < self.light_stop {
                continue;
            }
            let v = base + i as f64 * step_i;
            if !self.owns_voxel(v) {
                continue;
            }
            let Some(d) = self.density_voxel(v) else {
                continue;
            };
            n += 1;
            let a = self.cls.alpha(d);
            if a > 0.0 {
                // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ)
                *t = (*t as f64 * transmit(a, exponent)) as f32;
            }
        }
        n
    }

    /// One row of the eye pass by the plain loops (`f64`), pixels
    /// `x0..=x1` of `px` (rays by `ray`), drawing slice plane `c` with
    /// light buffer `light`; returns the samples evaluated.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn eye_row_body(
        &self,
        px: &mut Pixels<'_>,
        ray: RayRow,
        x0: usize,
        x1: usize,
        c: f64,
        eye_h: f64,
        light: &LightBuffer,
    ) -> u64 {
        let plan = self.plan;
        let (ka, kd) = (self.shading.ambient, self.shading.diffuse);
        let mut n = 0;
        for xi in x0..=x1 {
            let dst_a = px.alpha[xi] as f64;
            if dst_a >= self.eye_stop {
                continue;
            }
            // The unnormalised ray D meets plane x·h = c at eye + t·D,
            // t = (c − eye·h)/(D·h).
            let dir = ray.d0 + (xi + ray.column) as f64 * ray.dx;
            let t = (c - eye_h) / dir.dot(plan.h);
            if !(t > 0.0 && t < f64::INFINITY) {
                continue;
            }
            let p = plan.eye + t * dir;
            let v = p * self.scale + self.offset;
            if !self.owns_voxel(v) {
                continue;
            }
            let Some(d) = self.density_voxel(v) else {
                continue;
            };
            n += 1;
            let col = self.cls.rgba(d);
            let a = col[3];
            if a <= 0.0 {
                continue;
            }
            // α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)
            let alpha = 1.0 - transmit(a, px.exps[xi] as f64);
            // Contribution α'·c·(k_a + k_d·T_k), composited with *over*.
            let wgt = alpha * (ka + kd * light.lookup(&plan.light, p));
            let tr = if plan.front_to_back {
                1.0 - dst_a
            } else {
                1.0 - alpha
            };
            let planes = [&mut px.red[xi], &mut px.green[xi], &mut px.blue[xi]];
            for (ch, dst) in planes.into_iter().enumerate() {
                let (src, d) = (wgt * col[ch], *dst as f64);
                *dst = if plan.front_to_back {
                    d + tr * src
                } else {
                    src + tr * d
                } as f32;
            }
            px.alpha[xi] = if plan.front_to_back {
                dst_a + tr * alpha
            } else {
                alpha + tr * dst_a
            } as f32;
        }
        n
    }
}

/// `(1 − A)^e`, the transmittance of one opacity-corrected sample, as
/// `2^(e·log2(1 − A))` with short polynomials (relative error below 1e-9
/// for `A ∈ [0, 1)` and `e ≤ 25`, far inside the 1e-5 budget against the
/// reference, at a fraction of libm's `pow`). Small opacities (`A ≤ 1/64`,
/// `e ≤ 2`: soft tissue, say) take a shorter way, `e^y` with
/// `y = e·ln(1 − A)`, both by their Taylor series ([`LN_SMALL`],
/// [`EXP_SMALL`]; relative error below 1e-14).
#[inline(always)]
pub(crate) fn transmit(a: f64, e: f64) -> f64 {
    if a <= SMALL_A && e <= SMALL_E {
        // y = e·ln(1 − A) = −e·A·Σ Aᵏ/(k + 1)
        let s = LN_SMALL[1..].iter().fold(LN_SMALL[0], |s, &c| s * a + c);
        let y = -(e * (a * s));
        return EXP_SMALL[1..].iter().fold(EXP_SMALL[0], |p, &c| p * y + c);
    }
    let x = 1.0 - a;
    if x <= 0.0 {
        return 0.0;
    }
    exp2(e * log2(x))
}

/// `log2(x)` for finite `x > 0`: `x = m·2^k`, `m ∈ [√½, √2)`, and
/// `ln m = 2·atanh(z)`, `z = (m − 1)/(m + 1)`, `|z| < 0.172`, by its series
/// to `z¹¹`.
#[inline(always)]
fn log2(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut k = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        k += 1;
    }
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let s = LOG_SERIES[1..]
        .iter()
        .fold(LOG_SERIES[0], |s, &c| s * z2 + c);
    k as f64 + z * s * std::f64::consts::LOG2_E
}

/// The largest opacity, and exponent, that [`transmit`]'s short series
/// takes: there `|y| ≤ 2·ln(64/63) < 1/31`, so the series below, cut at
/// the seventh term, are off by less than `(1/64)⁷/8` and `(1/31)⁷/7!`.
pub(crate) const SMALL_A: f64 = 1.0 / 64.0;
/// See [`SMALL_A`].
pub(crate) const SMALL_E: f64 = 2.0;

/// `−ln(1 − A)/A = Σ Aᵏ/(k + 1)`, highest power first, to `A⁶`.
pub(crate) const LN_SMALL: [f64; 7] = [
    1.0 / 7.0,
    1.0 / 6.0,
    1.0 / 5.0,
    1.0 / 4.0,
    1.0 / 3.0,
    1.0 / 2.0,
    1.0,
];

/// `e^y = Σ yⁱ/i!`, highest power first, to `y⁶`: [`EXP_SERIES`]'s last
/// seven terms.
pub(crate) const EXP_SMALL: [f64; 7] = {
    let (mut c, mut i) = ([0.0; 7], 0);
    while i < 7 {
        c[i] = EXP_SERIES[EXP_SERIES.len() - 7 + i];
        i += 1;
    }
    c
};

/// `2·atanh(z)/z = Σ 2z^{2i}/(2i + 1)`, highest power first, to `z¹⁰`
/// (what `log2` and the AVX-512 kernels evaluate by Horner's rule, the AVX2
/// ones by Estrin's scheme).
pub(crate) const LOG_SERIES: [f64; 6] =
    [2.0 / 11.0, 2.0 / 9.0, 2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0, 2.0];

/// `e^t = Σ tⁱ/i!`, highest power first, to `t⁹` (what `exp2` and the
/// AVX-512 kernels evaluate by Horner's rule, the AVX2 ones by Estrin's
/// scheme).
pub(crate) const EXP_SERIES: [f64; 10] = [
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// `2^y` for `y ≤ 0` (0 below −1022): `y = n + f`, `n` the nearest
/// integer, `|f| ≤ ½`, `2^f = e^t`, `t = f·ln 2`, by its Taylor series to
/// `t⁹`.
#[inline(always)]
fn exp2(y: f64) -> f64 {
    if y < -1022.0 {
        return 0.0;
    }
    // Round to nearest without a libm call: adding 1.5·2^52 pushes the
    // fraction out of the mantissa.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let n = (y + MAGIC) - MAGIC;
    let t = (y - n) * std::f64::consts::LN_2;
    let p = EXP_SERIES[1..]
        .iter()
        .fold(EXP_SERIES[0], |p, &c| p * t + c);
    p * f64::from_bits(((n as i64 + 1023) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transmit_matches_pow() {
        let mut worst = 0.0f64;
        for i in 0..2000 {
            let a = i as f64 / 2000.0;
            for e in [0.01, 0.3, 1.0, 1.7, 4.0, 25.0] {
                let want = (1.0 - a).powf(e);
                let got = transmit(a, e);
                worst = worst.max((got - want).abs() / want.max(1e-300));
            }
        }
        assert!(worst < 1e-9, "worst relative error {worst:e}");
        assert_eq!(transmit(1.0, 2.0), 0.0);
        // The short series, up to its bounds and just past them.
        let mut small = 0.0f64;
        for i in 0..=400 {
            for e in [0.01, 0.5, 1.0, 1.37, SMALL_E, SMALL_E * 1.001] {
                let a = SMALL_A * (i as f64 / 400.0) * 1.001;
                let want = (1.0 - a).powf(e);
                small = small.max((transmit(a, e) - want).abs() / want);
            }
        }
        assert!(
            small < 1e-14,
            "worst relative error, small opacities {small:e}"
        );
    }
}
