//! What a pass may skip and which kernels it may run: the options of
//! both passes, and the termination thresholds every renderer shares.

pub use crate::kernels::Simd;

/// Work the passes may skip. Skipping empty space is exact (a sample in a
/// brick whose densities all have zero opacity contributes nothing);
/// termination changes the picture by less than its thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Skip samples in bricks of zero opacity (needs a [`crate::MinMax`]
    /// in the field).
    pub skip_empty: bool,
    /// Stop eye pixels whose remaining transmittance times the brightest
    /// possible sample, `(1 − A)·(k_a + k_d)`, is below [`EYE_EPSILON`]
    /// (front-to-back order only), and light texels whose transmittance is
    /// below [`LIGHT_EPSILON`]/`k_d` (without scattering).
    pub terminate: bool,
    /// The widest vector kernels the passes may use, each only where the
    /// CPU has it (the same arithmetic; narrower only to compare them).
    pub simd: Simd,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            skip_empty: true,
            terminate: true,
            simd: Simd::Avx512,
        }
    }
}

impl Options {
    /// Every sample evaluated: the order of work of the scalar reference.
    pub const EXACT: Options = Options {
        skip_empty: false,
        terminate: false,
        simd: Simd::Avx512,
    };
}

// Where early termination stops, alike for every renderer.
pub use tvr_frame::{EYE_EPSILON, LIGHT_EPSILON};

// A pass's counters are the frame's own (samples, eye and light).
pub use tvr_frame::PassStats;
