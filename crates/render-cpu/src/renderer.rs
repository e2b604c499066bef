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
    layout: VoxelLayout,
    prepared: Option<(MinMax, Bricks)>,
}

pub use tvr_scene::VoxelLayout;

/// `VoxelLayout::Auto` keeps numerators in rows where their bricks would
/// need more than 2 bytes a voxel plus this (docs/design.md's bound: 2
/// bytes a voxel + 200 MB for the whole process): 16-bit data of more than
/// about 123 M voxels. 8-bit data always fit in bricks; float data (no
/// bound) keep bricks. Bricks are faster (measured on Zen 3: rows take
/// 1.04–1.19 of the bricks' frame time on the CT and Visible Human heads).
pub const ROWS_ABOVE: usize = 100 << 20;

/// Whether `layout` keeps `voxels` in rows.
pub fn keeps_rows(layout: VoxelLayout, voxels: &Quantised) -> bool {
    match layout {
        VoxelLayout::Bricks => false,
        VoxelLayout::Rows => true,
        VoxelLayout::Auto => {
            matches!(voxels, Quantised::U16 { .. }) && bricks_too_big(voxels.dims())
        }
    }
}

/// Whether `u16` bricks of a grid of `dims` would take more than 2 bytes
/// a voxel plus [`ROWS_ABOVE`].
fn bricks_too_big(dims: [usize; 3]) -> bool {
    let cells: usize = crate::field::brick_grid(dims).iter().product();
    let voxels: usize = dims.iter().product();
    cells * crate::APRON.pow(3) * 2 > 2 * voxels + ROWS_ABOVE
}

impl CpuRenderer {
    /// A renderer that skips and terminates as `options` allow
    /// ([`Options::default`] in production, [`Options::EXACT`] to compare
    /// with the reference sample for sample).
    pub fn new(options: Options) -> CpuRenderer {
        CpuRenderer {
            options,
            layout: VoxelLayout::Auto,
            prepared: None,
        }
    }

    /// The same renderer keeping the voxels as `layout` says (before
    /// [`RegionRenderer::prepare`]).
    pub fn with_layout(self, layout: VoxelLayout) -> CpuRenderer {
        CpuRenderer { layout, ..self }
    }

    /// Whether the prepared voxels are kept in rows (else bricks).
    pub fn rows(&self) -> Option<bool> {
        self.prepared.as_ref().map(|(_, b)| b.rows)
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
        held_field(held, bricks).with_minmax(minmax)
    }
}

/// The field of the box `held` whose only copy of the densities is
/// `bricks`.
fn held_field<'a>(held: &Held, bricks: &'a Bricks) -> Field<'a> {
    Field {
        data: &[],
        dims: held.dims,
        origin: held.origin,
        global: held.global,
        minmax: None,
        bricks: Some(bricks),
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
        // u16 bricks where every one is a multiple of 1/width), in bricks
        // or in rows (`VoxelLayout`), then the skipping grid is read from it.
        self.prepared = None; // the old volume's copy goes first
        let levels = Some(held.range.1 - held.range.0);
        let bricks = if keeps_rows(self.layout, &voxels) {
            Bricks::rows_of(voxels, levels)
        } else {
            Bricks::from_quantised(voxels, levels)
        };
        let minmax = MinMax::new(&held_field(held, &bricks));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// 16-bit data keep bricks up to about 123 M voxels (the Visible Human
    /// head, 61 M, and the CT head stay bricked) and rows above (a 16-bit
    /// Visible Human male, 512 × 512 × 1877); 8-bit and float data keep
    /// bricks.
    #[test]
    fn auto_keeps_rows_only_where_bricks_break_the_bound() {
        assert!(!bricks_too_big([512, 512, 234]));
        assert!(!bricks_too_big([256, 256, 113]));
        assert!(!bricks_too_big([512, 512, 440]));
        assert!(bricks_too_big([512, 512, 480]));
        assert!(bricks_too_big([512, 512, 1877]));
        let tiny = |q| keeps_rows(VoxelLayout::Auto, &q);
        let dims = [2, 2, 2];
        assert!(!tiny(Quantised::U16 {
            dims,
            q: vec![0; 8],
            levels: 9.0
        }));
        assert!(keeps_rows(
            VoxelLayout::Rows,
            &Quantised::U8 {
                dims,
                q: vec![0; 8],
                levels: 9.0
            }
        ));
        assert!(!keeps_rows(
            VoxelLayout::Bricks,
            &Quantised::U16 {
                dims,
                q: vec![0; 8],
                levels: 9.0
            }
        ));
    }
}
