//! What every rendering command does first: set the worker threads, read
//! this rank's share of the scene's data and prepare the renderer with it;
//! and the progress bar of the commands that render many frames.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use tvr_composite::Comm;
use tvr_error::Result;
use tvr_frame::RankData;
use tvr_render_cpu::CpuRenderer;
use tvr_scene::Scene;

/// Sets the worker-thread count once for the process.
fn set_threads(scene: &Scene) {
    if let Some(n) = scene.render.threads {
        // Fails only if already set, which leaves the earlier setting.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
}

/// Sets the threads, reads and classifies this rank's share of `scene`
/// (collective over `comm`) and prepares the renderer with it.
pub fn start(scene: &Scene, comm: &dyn Comm) -> Result<(CpuRenderer, RankData)> {
    set_threads(scene);
    let mut renderer = CpuRenderer::default();
    let data = tvr_frame::prepare(scene, comm, &mut renderer)?;
    Ok((renderer, data))
}

/// A progress bar on a terminal (hidden in logs and pipes).
pub fn progress(len: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    if std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {elapsed}") {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(what.to_string());
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar
}
