//! `tvr render SCENE -o OUT`: one frame to a PNG or NPY file, or
//! `--orbit N` frames around the azimuth into a folder.

use crate::cli::{load_scene, SceneFlags};
use crate::start;
use std::path::Path;
use tvr_composite::Comm;
use tvr_engine::output;
use tvr_error::{FileError, Result};

/// Runs `tvr render` on every rank of `comm`; rank 0 writes.
pub fn run(
    path: &Path,
    output: &Path,
    orbit: Option<usize>,
    flags: &SceneFlags,
    comm: &dyn Comm,
) -> Result<()> {
    let scene = load_scene(path, flags)?;
    let root = comm.rank() == 0;
    match orbit {
        None => {
            if root {
                output::check_writable(output)?;
            }
            let (renderer, data) = start::start(&scene, comm)?;
            if let (Some(img), _) =
                tvr_frame::frame(&scene, &data, &renderer, comm, flags.compositor)
            {
                output::write_image(output, &img, scene.render.background)?;
            }
            Ok(())
        }
        Some(0) => Err(FileError::usage("--orbit must be at least 1")),
        Some(n) => {
            if root && output.exists() && !output.is_dir() {
                return Err(FileError::new(
                    output,
                    "--orbit writes into a folder; this is a file",
                ));
            }
            let (renderer, data) = start::start(&scene, comm)?;
            if root {
                std::fs::create_dir_all(output).map_err(|e| FileError::io(output, &e))?;
            }
            let bar = start::progress(if root { n } else { 0 }, "orbit");
            let mut s = scene.clone();
            for i in 0..n {
                s.camera.azimuth = scene.camera.azimuth + 360.0 * i as f64 / n as f64;
                if let (Some(img), _) =
                    tvr_frame::frame(&s, &data, &renderer, comm, flags.compositor)
                {
                    let file = output.join(format!("frame_{i:04}.png"));
                    output::write_image(&file, &img, scene.render.background)?;
                }
                bar.inc(1);
            }
            bar.finish_and_clear();
            if root {
                println!("wrote {n} frames to {}", output.display());
            }
            Ok(())
        }
    }
}
