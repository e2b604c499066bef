//! The light buffer: an `R × R` transmittance map on the plane through the
//! origin perpendicular to `l`, its bilinear lookup, and the optional
//! forward-scattering blur.

use tvr_scene::DVec3;
use tvr_slicing::LightFrame;

/// Transmittance per texel, `i` fastest, initialised to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct LightBuffer {
    /// Resolution `R`.
    pub res: usize,
    /// `R × R` transmittances.
    pub t: Vec<f64>,
}

impl LightBuffer {
    /// A buffer of full transmittance.
    pub fn ones(res: usize) -> LightBuffer {
        LightBuffer {
            res,
            t: vec![1.0; res * res],
        }
    }

    /// From a transmittance map in `f32` (as exchanged between ranks).
    pub fn from_f32(res: usize, map: &[f32]) -> LightBuffer {
        LightBuffer {
            res,
            t: map.iter().map(|&v| v as f64).collect(),
        }
    }

    /// As `f32`, for exchange between ranks.
    pub fn to_f32(&self) -> Vec<f32> {
        self.t.iter().map(|&v| v as f32).collect()
    }

    /// Bilinear lookup at world point `p`: at `(s, t)` from
    /// [`LightFrame::coords`], indices clamped to `[0, R − 1]`.
    #[inline(always)]
    pub fn lookup(&self, frame: &LightFrame, p: DVec3) -> f64 {
        let (s, t) = frame.coords(p);
        let last = self.res as isize - 1;
        // floor without a libm call; lookups lie within a texel of the map.
        let (si, ti) = (floor_near(s), floor_near(t));
        let (fs, ft) = (s - si as f64, t - ti as f64);
        let i0 = si.clamp(0, last) as usize;
        let i1 = (si + 1).clamp(0, last) as usize;
        let j0 = ti.clamp(0, last) as usize;
        let j1 = (ti + 1).clamp(0, last) as usize;
        let r = self.res;
        let a = self.t[i0 + r * j0] + fs * (self.t[i1 + r * j0] - self.t[i0 + r * j0]);
        let b = self.t[i0 + r * j1] + fs * (self.t[i1 + r * j1] - self.t[i0 + r * j1]);
        a + ft * (b - a)
    }

    /// Forward scattering: `T ← G_σ ∗ T`, a separable normalised Gaussian of
    /// `sigma` texels truncated at `⌈3σ⌉`, clamp-to-edge.
    pub fn blur(&mut self, sigma: f64) {
        let radius = (3.0 * sigma).ceil() as isize;
        if radius <= 0 || sigma <= 0.0 {
            return;
        }
        let w: Vec<f64> = (-radius..=radius)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let sum: f64 = w.iter().sum();
        let w: Vec<f64> = w.iter().map(|x| x / sum).collect();
        let r = self.res;
        let last = r as isize - 1;
        let mut tmp = vec![0.0; r * r];
        for j in 0..r {
            for i in 0..r {
                let mut acc = 0.0;
                for (k, wk) in w.iter().enumerate() {
                    let ii = (i as isize + k as isize - radius).clamp(0, last) as usize;
                    acc += wk * self.t[ii + r * j];
                }
                tmp[i + r * j] = acc;
            }
        }
        for j in 0..r {
            for i in 0..r {
                let mut acc = 0.0;
                for (k, wk) in w.iter().enumerate() {
                    let jj = (j as isize + k as isize - radius).clamp(0, last) as usize;
                    acc += wk * tmp[i + r * jj];
                }
                self.t[i + r * j] = acc;
            }
        }
    }
}

/// `⌊x⌋` for `x > −2²⁰` (truncation after a shift; no libm call).
#[inline(always)]
pub(crate) fn floor_near(x: f64) -> isize {
    const SHIFT: f64 = (1u64 << 20) as f64;
    (x + SHIFT) as isize - (1 << 20)
}

/// The scattering blur's width in texels: `σ = s·√(Δ/(l·h))` world units
/// over the texel size `2a/R`.
pub fn scatter_sigma(strength: f64, spacing: f64, l_dot_h: f64, frame: &LightFrame) -> f64 {
    strength * (spacing / l_dot_h).sqrt() / frame.texel_size()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_conserves_a_constant_and_spreads_a_spike() {
        let mut b = LightBuffer::ones(16);
        b.blur(1.5);
        assert!(b.t.iter().all(|&v| (v - 1.0).abs() < 1e-12));
        let mut b = LightBuffer {
            res: 16,
            t: vec![0.0; 256],
        };
        b.t[8 + 16 * 8] = 1.0;
        b.blur(1.0);
        let total: f64 = b.t.iter().sum();
        assert!((total - 1.0).abs() < 1e-12, "mass {total}");
        assert!(b.t[8 + 16 * 8] < 0.5 && b.t[9 + 16 * 8] > 0.0);
    }
}
