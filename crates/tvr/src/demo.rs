//! `tvr demo`: the built-in procedural volume (needs no files) with its
//! built-in curves, rendered to a file. The volume is
//! `synthetic:128x128x128` (made in code: a Kniss-style noise cloud around
//! a dense torus).

use crate::cli::SceneFlags;
use crate::start;
use std::path::Path;
use std::time::Instant;
use tvr_composite::Comm;
use tvr_engine::output;
use tvr_error::Result;
use tvr_scene::{Scene, TransferSource};
use tvr_transfer::{Curve, TransferFunction};

/// Edge length of the demo volume in voxels.
pub const DEMO_SIZE: usize = 128;

/// Built-in curves: a bluish translucent cloud, an opaque warm torus.
pub fn demo_transfer() -> TransferFunction {
    let c = |p: &[(f64, f64)]| Curve::new(p.to_vec()).expect("valid demo curve");
    TransferFunction {
        curves: [
            c(&[(0.0, 0.55), (0.5, 0.75), (0.8, 1.0), (1.0, 1.0)]),
            c(&[(0.0, 0.7), (0.5, 0.8), (0.8, 0.55), (1.0, 0.5)]),
            c(&[(0.0, 1.0), (0.5, 0.95), (0.8, 0.25), (1.0, 0.2)]),
            c(&[
                (0.0, 0.0),
                (0.06, 0.0),
                (0.3, 0.025),
                (0.6, 0.05),
                (0.8, 0.5),
                (1.0, 0.6),
            ]),
        ],
    }
}

/// Runs `tvr demo` on every rank of `comm`; rank 0 writes.
pub fn run(output: &Path, flags: &SceneFlags, comm: &dyn Comm) -> Result<()> {
    if comm.rank() == 0 {
        output::check_writable(output)?;
    }
    let n = DEMO_SIZE;
    let mut scene = Scene::for_volume(format!("synthetic:{n}x{n}x{n}"));
    scene.transfer = TransferSource::Inline(demo_transfer());
    scene.camera.azimuth = 35.0;
    scene.camera.elevation = 25.0;
    scene.render.slices = Some(256);
    scene.render.background = [0.08, 0.08, 0.1];
    scene.apply(&flags.overrides())?;
    let (renderer, data) = start::start(&scene, comm)?;
    let t = Instant::now();
    if let (Some(img), _) = tvr_frame::frame(&scene, &data, &renderer, comm, flags.compositor) {
        output::write_image(output, &img, scene.render.background)?;
        println!(
            "wrote {} ({} x {}, {} slices, {:.2} s)",
            output.display(),
            scene.camera.width,
            scene.camera.height,
            data.slices,
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
