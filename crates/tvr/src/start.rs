//! What every rendering command does first: set the worker threads, pick
//! the renderer (`--backend`), read this rank's share of the scene's data
//! and prepare the renderer with it; and the progress bar of the commands
//! that render many frames.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use tvr_composite::{Comm, Framelet};
use tvr_error::Result;
use tvr_frame::{Held, Job, PassStats, RankData, RegionRenderer};
use tvr_render_cpu::CpuRenderer;
use tvr_render_gpu::{GpuRenderer, Want};
use tvr_scene::{Backend, Scene};

/// The renderer a command runs: the CPU's or the GPU's.
#[derive(Debug)]
pub enum Renderer {
    /// `--backend cpu`, or `auto` without a hardware GPU.
    Cpu(CpuRenderer),
    /// `--backend gpu`, or `auto` with a hardware GPU.
    Gpu(Box<GpuRenderer>),
}

impl Renderer {
    fn inner(&self) -> &dyn RegionRenderer {
        match self {
            Renderer::Cpu(r) => r,
            Renderer::Gpu(r) => r.as_ref(),
        }
    }

    /// The GPU renderer, if it is the one.
    pub fn gpu(&self) -> Option<&GpuRenderer> {
        match self {
            Renderer::Gpu(r) => Some(r),
            Renderer::Cpu(_) => None,
        }
    }

    /// `cpu`, or `gpu: <adapter> (<type>)`, for messages.
    pub fn describe(&self) -> String {
        match self {
            Renderer::Cpu(_) => "cpu".to_string(),
            Renderer::Gpu(g) => format!("gpu: {} ({})", g.adapter().name, g.adapter().device_type),
        }
    }
}

impl RegionRenderer for Renderer {
    fn name(&self) -> &str {
        self.inner().name()
    }

    fn prepare(&mut self, held: &Held) -> Result<()> {
        match self {
            Renderer::Cpu(r) => r.prepare(held),
            Renderer::Gpu(r) => r.prepare(held),
        }
    }

    fn transmittance(&self, job: &Job<'_>) -> (Vec<f32>, PassStats) {
        self.inner().transmittance(job)
    }

    fn framelet(&self, job: &Job<'_>, initial: &[f32]) -> (Framelet, PassStats) {
        self.inner().framelet(job, initial)
    }
}

/// This rank's index among the ranks of its node, as the MPI launchers
/// and SLURM give it (0 outside them).
fn local_rank() -> usize {
    [
        "OMPI_COMM_WORLD_LOCAL_RANK",
        "SLURM_LOCALID",
        "MPI_LOCALRANKID",
        "PMI_LOCAL_RANK",
    ]
    .iter()
    .find_map(|v| std::env::var(v).ok()?.parse().ok())
    .unwrap_or(0)
}

/// The renderer `scene` asks for, and the line that says which (for
/// stderr once the data are ready, so that an error in them stays the
/// only line).
fn choose(scene: &Scene) -> Result<(Renderer, Option<String>)> {
    let gpu = |want| {
        tvr_render_gpu::open(want, scene.render.gpu, local_rank())
            .map(|g| Renderer::Gpu(Box::new(g)))
    };
    let r = match scene.render.backend {
        Backend::Cpu => return Ok((Renderer::Cpu(CpuRenderer::default()), None)),
        Backend::Gpu => gpu(Want::Any)?,
        Backend::Auto => match gpu(Want::Hardware) {
            Ok(r) => r,
            Err(e) => {
                // The reason without its advice, which is what auto did.
                let why = e.message.trim_end_matches("; use --backend cpu");
                let line =
                    format!("tvr: backend cpu (auto: {why}; --backend gpu takes a software one)");
                return Ok((Renderer::Cpu(CpuRenderer::default()), Some(line)));
            }
        },
    };
    let line = format!("tvr: backend {}", r.describe());
    Ok((r, Some(line)))
}

/// Sets the worker-thread count once for the process.
fn set_threads(scene: &Scene) {
    if let Some(n) = scene.render.threads {
        // Fails only if already set, which leaves the earlier setting.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
}

/// Sets the threads, picks the renderer, reads and classifies this rank's
/// share of `scene` (collective over `comm`) and prepares the renderer
/// with it; then rank 0 says which renderer runs.
pub fn start(scene: &Scene, comm: &dyn Comm) -> Result<(Renderer, RankData)> {
    set_threads(scene);
    let (mut renderer, line) = choose(scene)?;
    let data = tvr_frame::prepare(scene, comm, &mut renderer)?;
    if let (0, Some(line)) = (comm.rank(), line) {
        eprintln!("{line}");
    }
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
