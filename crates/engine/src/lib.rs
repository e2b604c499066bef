//! Pick the renderer and render frames, in one process or many: what every
//! rendering front end (the `tvr` binary's commands, the Python package)
//! does first — set the worker threads, pick the renderer (`--backend`),
//! check that the frame fits in memory, read this rank's share of the
//! scene's data and prepare the renderer with it — and what it does last,
//! turn a frame into the `.npy` or PNG bytes ([`output`]). The frame itself
//! is `tvr_frame::frame`; with one rank, pass `tvr_composite::LocalComm`.

pub mod output;

use tvr_composite::{Comm, Framelet};
use tvr_error::{FileError, Result};
use tvr_frame::{Held, Job, PassStats, Quantised, RankData, RegionRenderer};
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

    fn prepare(&mut self, held: &Held, voxels: Quantised) -> Result<()> {
        match self {
            Renderer::Cpu(r) => r.prepare(held, voxels),
            Renderer::Gpu(r) => r.prepare(held, voxels),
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
    let cpu = || CpuRenderer::default().with_layout(scene.render.voxel_layout);
    let r = match scene.render.backend {
        Backend::Cpu => return Ok((Renderer::Cpu(cpu()), None)),
        Backend::Gpu => gpu(Want::Any)?,
        Backend::Auto => match gpu(Want::Hardware) {
            Ok(r) => r,
            Err(e) => {
                // The reason without its advice, which is what auto did.
                let why = e.message.trim_end_matches("; use --backend cpu");
                let line =
                    format!("tvr: backend cpu (auto: {why}; --backend gpu takes a software one)");
                return Ok((Renderer::Cpu(cpu()), Some(line)));
            }
        },
    };
    let line = format!("tvr: backend {}", r.describe());
    Ok((r, Some(line)))
}

/// Bytes a frame's image buffers take a pixel at most: the CPU pass's
/// f64 planes (32), its per-pixel exponents (8), the framelet and the
/// frame (16 each).
const BYTES_A_PIXEL: u64 = 72;
/// Bytes of one light buffer a texel (f64), and how many copies a frame
/// may hold besides the ring (the pass's own, the exchanged map).
const BYTES_A_TEXEL: u64 = 8;
const LIGHT_COPIES: u64 = 4;

/// `MemAvailable` of `/proc/meminfo` in bytes, where Linux says.
fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let l = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    Some(l.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

/// Refuses a frame whose image and light buffers alone would not fit this
/// machine's available memory, naming the flags that size them (before
/// any of it, or of the volume, is allocated).
fn check_memory(scene: &Scene) -> Result<()> {
    let Some(avail) = available_memory() else {
        return Ok(());
    };
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    let (w, h) = (scene.camera.width as u64, scene.camera.height as u64);
    let r = scene.render.shadow_res as u64;
    let eye = w.saturating_mul(h).saturating_mul(BYTES_A_PIXEL);
    // The render pass's ring of light buffers is at most 64 MiB.
    let light = r
        .saturating_mul(r)
        .saturating_mul(BYTES_A_TEXEL * LIGHT_COPIES)
        + (64 << 20);
    if eye.saturating_add(light) > avail {
        return Err(FileError::usage(format!(
            "--width {w} × --height {h} and --shadow-res {r} need {:.1} GiB for the eye buffers and {:.1} GiB for the light buffers; this machine has {:.1} GiB available",
            gib(eye),
            gib(light),
            gib(avail)
        )));
    }
    Ok(())
}

/// Worker threads beyond this many a core only slow a frame down (2000
/// threads on 2 cores took 60 s for a 0.1 s frame).
const MAX_THREADS_PER_CORE: usize = 4;

/// Sets the worker-thread count once for the process, capped at
/// [`MAX_THREADS_PER_CORE`] a core with a warning.
fn set_threads(scene: &Scene) {
    if let Some(mut n) = scene.render.threads {
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        let cap = MAX_THREADS_PER_CORE * cores;
        if n > cap {
            eprintln!("tvr: warning: --threads {n} is over {MAX_THREADS_PER_CORE} a core on {cores} cores; using {cap}");
            n = cap;
        }
        // Fails only if already set, which leaves the earlier setting.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
}

/// Sets the threads, picks the renderer, reads and classifies this rank's
/// share of `scene` (collective over `comm`) and prepares the renderer
/// with it; then rank 0 says which renderer runs, on stderr.
pub fn start(scene: &Scene, comm: &dyn Comm) -> Result<(Renderer, RankData)> {
    let (renderer, data, line) = start_quietly(scene, comm)?;
    if let (0, Some(line)) = (comm.rank(), line) {
        eprintln!("{line}");
    }
    Ok((renderer, data))
}

/// [`start`], returning the line that says which renderer runs (when
/// `auto` chose, or a GPU runs) instead of printing it: for a front end
/// that reports it its own way.
pub fn start_quietly(
    scene: &Scene,
    comm: &dyn Comm,
) -> Result<(Renderer, RankData, Option<String>)> {
    check_memory(scene)?;
    // The renderer first: a GPU driver's environment is settled before
    // the worker threads start.
    let (mut renderer, line) = choose(scene)?;
    set_threads(scene);
    let data = tvr_frame::prepare(scene, comm, &mut renderer)?;
    Ok((renderer, data, line))
}
