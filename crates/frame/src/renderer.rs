//! The one place a renderer plugs in: [`RegionRenderer`], and what it is
//! given (a rank's [`Held`] densities once, then a [`Job`] per pass).

use tvr_composite::Framelet;
use tvr_error::Result;
use tvr_scene::DVec3;
use tvr_slicing::Plan;
use tvr_transfer::TransferFunction;
use tvr_volume::Quantised;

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
/// sample on a face shared by two regions is drawn exactly once (renderers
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

/// The box of voxels one rank holds: its brick with one ghost voxel on
/// each inner face, or the whole volume. Its densities are handed to the
/// renderer once, by value ([`RegionRenderer::prepare`]), and kept there
/// in whatever form its passes sample: the one copy in memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// Held voxels along x, y, z.
    pub dims: [usize; 3],
    /// Global index of the first held voxel.
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub global: [usize; 3],
    /// The normalisation range in stored units, `d = (v − lo)/(hi − lo)`:
    /// with integer data over an integer range, every density is a
    /// multiple of `1/(hi − lo)`, which the held densities then store
    /// exactly as integer numerators ([`Quantised`]).
    pub range: (f64, f64),
}

/// One pass of one rank's region in one frame.
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    /// The box this rank holds (what [`RegionRenderer::prepare`] saw).
    pub held: &'a Held,
    /// The frame's slicing plan (the same on every rank).
    pub plan: &'a Plan,
    /// The transfer function (the same on every rank).
    pub transfer: &'a TransferFunction,
    /// `k_a`, `k_d`, scattering.
    pub shading: Shading,
    /// What this rank draws.
    pub region: Region,
}

/// Early ray termination: a pixel stops once all it could still gain,
/// `(1 − A)·(k_a + k_d)`, is below this (per channel; front to back only).
pub const EYE_EPSILON: f64 = 4e-6;
/// A light texel stops once its transmittance (times `k_d`) is below this
/// (without scattering); what it could still lose changes a pixel by at
/// most as much.
pub const LIGHT_EPSILON: f64 = 4e-6;

/// The process's switch for abandoning the frame in progress: the viewer
/// sets it when a newer view arrives, the renderers look at it between
/// blocks of slices and return at once (what they return is then thrown
/// away), and it is cleared before each frame. One switch, since a
/// process renders one frame at a time.
static CANCEL_FRAME: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Asks the frame in progress to stop (see [`frame_cancelled`]).
pub fn cancel_frame() {
    CANCEL_FRAME.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Whether the frame in progress is to be abandoned.
pub fn frame_cancelled() -> bool {
    CANCEL_FRAME.load(std::sync::atomic::Ordering::Relaxed)
}

/// Clears the switch, before a frame that is to be finished.
pub fn clear_cancel() {
    CANCEL_FRAME.store(false, std::sync::atomic::Ordering::Relaxed);
}

/// What a pass did, for the benchmark.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PassStats {
    /// Volume samples evaluated (after any skipping).
    pub samples: u64,
}

/// A renderer of one region by half-angle slicing: what the three-pass
/// frame asks of it. The CPU renderer (`tvr-render-cpu`) implements it,
/// and so will the GPU renderer; the frame, `render`, `bench`, `serve` and
/// `demo` do not care which runs. Both passes follow `docs/design.md` to
/// the letter (slices, light buffer, opacity correction, ownership of
/// shared faces), within its precision bounds.
pub trait RegionRenderer {
    /// A short name for messages (`cpu`, `gpu`).
    fn name(&self) -> &str;

    /// Prepares what the passes need from this rank's held densities
    /// `voxels` (of the box `held`), before any pass and again whenever the
    /// volume changes. The renderer takes them: it keeps them in the form
    /// its passes sample (bricks, a texture) and the frame keeps none, so
    /// the volume is in memory once. The frame keeps `held` and hands it
    /// back in every [`Job`].
    fn prepare(&mut self, held: &Held, voxels: Quantised) -> Result<()>;

    /// Pass 1: the light transmittance of the region alone on the plan's
    /// light-buffer frame, starting from all ones: `R × R` texels, `i`
    /// fastest.
    fn transmittance(&self, job: &Job<'_>) -> (Vec<f32>, PassStats);

    /// Pass 2: the region rendered from the initial light buffer `initial`
    /// (`R × R`, `i` fastest) into a framelet: premultiplied RGBA over the
    /// screen rectangle the region covers.
    fn framelet(&self, job: &Job<'_>, initial: &[f32]) -> (Framelet, PassStats);
}
