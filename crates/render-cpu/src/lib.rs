//! The CPU half-angle renderer of translucentvr, for one region of the
//! volume (the whole volume, a brick or a slab of slices), plugged into
//! the frame as [`CpuRenderer`] (a `tvr_frame::RegionRenderer`):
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
//! The optical model is `docs/design.md`'s, equation by equation; the production
//! passes differ from the reference only in the order of the work (threads,
//! per-slice clipping to the slice polygon, rays per row, blocks of slices, a merged
//! classification table, skipping samples of zero opacity, vector kernels
//! reading a bricked copy of the voxels) and in float rounding (the
//! kernels compute in `f32`, within the design's precision bound).
//!
//! The modules, as the data flows (each uses only those above it):
//! `field`, `classify`, `light` (the light buffer, its lookup and blur),
//! `spans` — `kernels/` (the lanes trait, its portable, AVX2 and AVX-512
//! instances, the backend chosen once; `optics`, one function a formula of
//! the optical model) — `options` (what a pass may skip, which kernels) —
//! `context` (what both passes share over a region) — `screen` (rays,
//! per-pixel exponents, eye spans) — `plain` (the `f64` row loops) —
//! `ring` (pass 2's light buffers) — `light_pass`, `render_pass` —
//! `renderer` (the `RegionRenderer`); `reference` stands apart, the
//! oracle, and `ceiling` measures the sampler.

mod ceiling;
mod classify;
mod context;
mod field;
mod kernels;
mod light;
mod light_pass;
mod options;
mod plain;
pub mod reference;
mod render_pass;
mod renderer;
mod ring;
mod screen;
mod spans;

pub use ceiling::trilinear_rate;
pub use classify::Classifier;
pub use field::{rows_pad, Bricks, Field, MinMax, Voxels, APRON, BRICK};
pub use light::{scatter_sigma, LightBuffer};
pub use light_pass::light_pass;
pub use options::{Options, PassStats, Simd, EYE_EPSILON, LIGHT_EPSILON};
pub use render_pass::render_pass;
pub use renderer::{CpuRenderer, VoxelLayout};
pub use tvr_frame::{Region, Shading};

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
