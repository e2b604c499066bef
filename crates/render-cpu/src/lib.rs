//! The CPU half-angle renderer of translucentvr, for one region of the
//! volume (the whole volume, a brick or a slab of slices):
//!
//! - pass 1, [`light_pass`]: the light transmittance of the region alone on
//!   the global light-buffer frame;
//! - pass 2, [`render_pass`]: the region rendered from an initial light
//!   buffer into a framelet, in blocks of up to eight slices: the eye pass
//!   draws a block in one visit of each row while, beside it, the light
//!   updates write the next block's light buffers (a ring of them);
//! - [`reference`]: a plain scalar implementation in double precision of
//!   the same picture, for the tests.
//!
//! The optical model is DESIGN.md's, equation by equation; the production
//! passes differ from the reference only in the order of the work (threads,
//! per-slice clipping to the slice polygon, rays per row, blocks of slices, a merged
//! classification table, skipping samples of zero opacity, vector kernels
//! reading a bricked copy of the voxels) and in float rounding.

mod ceiling;
mod classify;
mod field;
mod light;
mod passes;
pub mod reference;
mod simd;
mod simd256;
mod simd512;
mod spans;

pub use ceiling::trilinear_rate;
pub use classify::Classifier;
pub use field::{Bricks, Field, MinMax, Voxels, APRON, BRICK};
pub use light::{scatter_sigma, LightBuffer};
pub use passes::{
    light_pass, render_pass, screen_rect, Options, PassStats, Simd, EYE_EPSILON, LIGHT_EPSILON,
};
use tvr_scene::DVec3;

/// The shading constants of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    /// `k_a`: unshadowed part of each sample's colour.
    pub ambient: f64,
    /// `k_d`: shadowed part, times the light buffer's transmittance.
    pub diffuse: f64,
    /// Forward-scattering strength `s` (0: off).
    pub scattering: f64,
}

impl Default for Shading {
    fn default() -> Self {
        Shading {
            ambient: 0.0,
            diffuse: 1.0,
            scattering: 0.0,
        }
    }
}

impl From<&tvr_scene::Light> for Shading {
    fn from(l: &tvr_scene::Light) -> Self {
        Shading {
            ambient: l.ambient,
            diffuse: l.diffuse,
            scattering: l.scattering,
        }
    }
}

/// The part of the volume a rank renders, as the texture coordinates it
/// owns: `u ∈ [lo, hi)` per axis, closed at `hi` where `hi_closed`, so a
/// sample on a face shared by two regions is drawn exactly once (the passes
/// test it in voxel units, `u·n − ½`, one expression on every rank).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Lowest owned texture coordinate per axis.
    pub lo: [f64; 3],
    /// Highest texture coordinate per axis.
    pub hi: [f64; 3],
    /// Whether `hi` itself is owned (the last brick along an axis).
    pub hi_closed: [bool; 3],
    /// The slices `[k0, k1)` it draws (a slab of `halfvecdiv`; all for the
    /// whole volume and for bricks).
    pub slices: (usize, usize),
}

impl Region {
    /// The whole volume, `u ∈ [0, 1]³`.
    pub fn whole() -> Region {
        Region {
            lo: [0.0; 3],
            hi: [1.0; 3],
            hi_closed: [true; 3],
            slices: (0, usize::MAX),
        }
    }

    /// The slices of a plan with `n` slices this region draws.
    pub fn slice_range(&self, n: usize) -> std::ops::Range<usize> {
        self.slices.0.min(n)..self.slices.1.min(n)
    }

    /// The region's box in world space, for a volume of size `s`:
    /// `p = (u − ½)·s`.
    pub fn world_box(&self, size: DVec3) -> (DVec3, DVec3) {
        (
            (DVec3::from(self.lo) - DVec3::splat(0.5)) * size,
            (DVec3::from(self.hi) - DVec3::splat(0.5)) * size,
        )
    }
}

/// Uniform numbers in `[0, 1)` from a xorshift generator, for the unit
/// tests' random scenes (deterministic, no dependency).
#[cfg(test)]
pub(crate) fn uniforms() -> impl FnMut() -> f64 {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Whether this CPU runs the AVX2 + FMA kernels; says so on stderr when
/// not, for the unit tests that then skip.
#[cfg(all(test, target_arch = "x86_64"))]
pub(crate) fn avx2_or_skip() -> bool {
    let has = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
    if !has {
        eprintln!("skipped: this CPU has no AVX2 and FMA");
    }
    has
}
