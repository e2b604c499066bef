//! The CPU renderer as the frame sees it: [`CpuRenderer`] implements
//! [`RegionRenderer`] over [`light_pass`] and [`render_pass`], keeping what
//! it derives from a rank's densities (the skipping grid and the bricked
//! copy the vector kernels sample) from frame to frame.

use crate::{light_pass, render_pass, Bricks, Field, LightBuffer, MinMax, Options, Voxels};
use tvr_composite::Framelet;
use tvr_error::Result;
use tvr_frame::{Held, Job, PassStats, RegionRenderer};
use tvr_volume::Quantised;

/// The CPU half-angle renderer of one region, multi-threaded, with the
/// vector kernels this CPU runs.
#[derive(Debug)]
pub struct CpuRenderer {
    options: Options,
    prepared: Option<(MinMax, Bricks)>,
}

impl CpuRenderer {
    /// A renderer that skips and terminates as `options` allow
    /// ([`Options::default`] in production, [`Options::EXACT`] to compare
    /// with the reference sample for sample).
    pub fn new(options: Options) -> CpuRenderer {
        CpuRenderer {
            options,
            prepared: None,
        }
    }

    /// The voxel type of the bricked copy the kernels sample, once
    /// prepared (what `tvr bench --ceiling` measures).
    pub fn voxels(&self) -> Option<Voxels> {
        self.prepared.as_ref().map(|(_, b)| b.voxels())
    }

    /// The field of `held` with what [`RegionRenderer::prepare`] derived:
    /// the bricked copy is its only copy of the densities.
    fn field<'a>(&'a self, held: &'a Held) -> Field<'a> {
        let (minmax, bricks) = self
            .prepared
            .as_ref()
            .expect("CpuRenderer::prepare runs before any pass");
        Field {
            data: &[],
            dims: held.dims,
            origin: held.origin,
            global: held.global,
            minmax: None,
            bricks: None,
        }
        .with_minmax(minmax)
        .with_bricks(bricks)
    }
}

impl Default for CpuRenderer {
    fn default() -> Self {
        CpuRenderer::new(Options::default())
    }
}

impl RegionRenderer for CpuRenderer {
    fn name(&self) -> &str {
        "cpu"
    }

    fn prepare(&mut self, held: &Held, voxels: Quantised) -> Result<()> {
        // The bricked copy takes the held densities (numerators stay
        // numerators: u8 for 8-bit data, u16 for 16-bit; f32 densities get
        // u16 bricks where every one is a multiple of 1/width), then the
        // skipping grid is read from it.
        self.prepared = None; // the old volume's copy goes first
        let bricks = Bricks::from_quantised(voxels, Some(held.range.1 - held.range.0));
        let field = Field {
            data: &[],
            dims: held.dims,
            origin: held.origin,
            global: held.global,
            minmax: None,
            bricks: Some(&bricks),
        };
        let minmax = MinMax::new(&field);
        self.prepared = Some((minmax, bricks));
        Ok(())
    }

    fn transmittance(&self, job: &Job<'_>) -> (Vec<f32>, PassStats) {
        let (light, s) = light_pass(
            job.plan,
            self.field(job.held),
            job.transfer,
            &job.region,
            job.shading,
            self.options,
        );
        (light.to_f32(), s)
    }

    fn framelet(&self, job: &Job<'_>, initial: &[f32]) -> (Framelet, PassStats) {
        let (framelet, s) = render_pass(
            job.plan,
            self.field(job.held),
            job.transfer,
            &job.region,
            job.shading,
            LightBuffer::from_f32(job.plan.light.res, initial),
            self.options,
        );
        (framelet, s)
    }
}
