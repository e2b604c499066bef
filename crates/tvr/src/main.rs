//! `tvr`, the translucentvr command line: render, info, bench, demo. A thin
//! binary: each command parses its flags, loads a scene and hands frames to
//! the distributed frame (one rank here).

mod demo;
mod output;
mod ranks;
mod serve;

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ranks::World;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use tvr_composite::{Comm, Compositor};
use tvr_error::{FileError, Result};
use tvr_scene::{DVec3, Decomposition, LightDir, Overrides, Scene, TransferSource, MAX_ELEVATION};

#[derive(Parser)]
#[command(
    name = "tvr",
    version,
    about = "translucentvr: volumes with volumetric shadows and translucency by half-angle slicing"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to a PNG or NPY file (or an orbit of frames).
    Render {
        /// A seed 9-line config, a TOML scene, or a volume file.
        scene: PathBuf,
        /// Output file (.png or .npy); with --orbit, a folder.
        #[arg(short, long)]
        output: PathBuf,
        /// Write N frames around the azimuth into the output folder.
        #[arg(long, value_name = "N")]
        orbit: Option<usize>,
        #[command(flatten)]
        flags: SceneFlags,
    },
    /// Print a volume's dims, voxel type, spacing, stored min/max/mean and histogram.
    Info {
        /// A volume file.
        volume: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Time N frames orbiting the volume; print the median frame rate.
    Bench {
        /// A seed 9-line config, a TOML scene, or a volume file.
        scene: PathBuf,
        /// Number of frames.
        #[arg(long, default_value_t = 20)]
        frames: usize,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Also measure this machine's trilinear-sampling ceiling (in cache
        /// and from memory) and quote the renderer as a fraction of it.
        #[arg(long)]
        ceiling: bool,
        #[command(flatten)]
        flags: SceneFlags,
    },
    /// Serve the interactive viewer to a web browser; prints its URL.
    Serve {
        /// A seed 9-line config, a TOML scene, or a volume file.
        scene: PathBuf,
        /// Port to listen on (0: any free port).
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1")]
        bind: std::net::IpAddr,
        #[command(flatten)]
        flags: SceneFlags,
    },
    /// Render the built-in procedural volume (needs no files).
    Demo {
        /// Output file (.png or .npy).
        #[arg(short, long, default_value = "demo.png")]
        output: PathBuf,
        #[command(flatten)]
        flags: SceneFlags,
    },
}

/// `n` comma-separated finite numbers, or a message saying what was found.
fn numbers(s: &str, n: usize, what: &str) -> std::result::Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{p}` is not a finite number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    if v.len() != n {
        return Err(format!("expected {n} numbers {what}, found `{s}`"));
    }
    Ok(v)
}

fn vec3(s: &str) -> std::result::Result<[f64; 3], String> {
    let v = numbers(s, 3, "x,y,z")?;
    Ok([v[0], v[1], v[2]])
}

fn pair(s: &str) -> std::result::Result<(f64, f64), String> {
    let v = numbers(s, 2, "lo,hi")?;
    Ok((v[0], v[1]))
}

fn decomposition(s: &str) -> std::result::Result<Decomposition, String> {
    Decomposition::parse(s)
}

/// The settings every rendering command takes; they override the scene file.
#[derive(Args, Clone)]
struct SceneFlags {
    /// Image width in pixels [default: 512].
    #[arg(long)]
    width: Option<usize>,
    /// Image height in pixels [default: 512].
    #[arg(long)]
    height: Option<usize>,
    /// Camera azimuth in degrees; 0 looks down −z [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    azimuth: Option<f64>,
    /// Camera elevation in degrees, within ±89.9 [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    elevation: Option<f64>,
    /// Camera distance from the volume's centre [default: 2.5].
    #[arg(long)]
    distance: Option<f64>,
    /// Vertical field of view in degrees [default: 30].
    #[arg(long)]
    fov: Option<f64>,
    /// Number of slices [default: ⌈1.5·max dim⌉, or the config's].
    #[arg(long)]
    slices: Option<usize>,
    /// Light-buffer (shadow-map) resolution [default: 512, or the config's].
    #[arg(long = "shadow-res")]
    shadow_res: Option<usize>,
    /// Direction toward the light in camera coordinates [default: -0.4,0.6,1].
    #[arg(long = "light-camera", value_parser = vec3, value_name = "X,Y,Z", allow_hyphen_values = true, conflicts_with = "light_world")]
    light_camera: Option<[f64; 3]>,
    /// Direction toward the light in world coordinates.
    #[arg(long = "light-world", value_parser = vec3, value_name = "X,Y,Z", allow_hyphen_values = true)]
    light_world: Option<[f64; 3]>,
    /// k_a, the unshadowed part of each sample's colour [default: 0].
    #[arg(long)]
    ambient: Option<f64>,
    /// k_d, the shadowed part [default: 1].
    #[arg(long)]
    diffuse: Option<f64>,
    /// Background colour [default: 0,0,0].
    #[arg(long, value_parser = vec3, value_name = "R,G,B")]
    background: Option<[f64; 3]>,
    /// Forward-scattering strength s (0: off) [default: 0].
    #[arg(long)]
    scattering: Option<f64>,
    /// Normalisation range in stored units [default: 0..255 for 8-bit, else the data's min..max].
    #[arg(long, value_parser = pair, value_name = "LO,HI", allow_hyphen_values = true)]
    range: Option<(f64, f64)>,
    /// Worker threads (0: all cores) [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// objdiv, halfvecdiv or auto (for distributed runs) [default: the config's, else objdiv].
    #[arg(long, value_parser = decomposition)]
    decomposition: Option<Decomposition>,
    /// Pass-3 compositing over ranks: direct, radixk or reduce.
    #[arg(long, value_parser = Compositor::parse, default_value = "direct")]
    compositor: Compositor,
}

impl SceneFlags {
    fn overrides(&self) -> Overrides {
        let mut elevation = self.elevation;
        if let Some(e) = elevation {
            if e.abs() > MAX_ELEVATION {
                let c = e.clamp(-MAX_ELEVATION, MAX_ELEVATION);
                eprintln!("tvr: warning: --elevation {e} is beyond ±{MAX_ELEVATION}°; using {c}");
                elevation = Some(c);
            }
        }
        Overrides {
            width: self.width,
            height: self.height,
            azimuth: self.azimuth,
            elevation,
            distance: self.distance,
            fov: self.fov,
            slices: self.slices,
            shadow_res: self.shadow_res,
            light: match (self.light_camera, self.light_world) {
                (Some(v), _) => Some(LightDir::Camera(DVec3::from(v))),
                (None, Some(v)) => Some(LightDir::World(DVec3::from(v))),
                _ => None,
            },
            ambient: self.ambient,
            diffuse: self.diffuse,
            background: self.background,
            scattering: self.scattering,
            range: self.range,
            threads: self.threads,
            decomposition: self.decomposition,
        }
    }
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    let world = World::new();
    let comm = world.comm();
    match run(cli.command, comm) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if comm.size() > 1 => {
            // One rank's failure ends the whole job, naming the rank.
            eprintln!("tvr: rank {} of {}: error: {e}", comm.rank(), comm.size());
            world.fail()
        }
        Err(e) => {
            eprintln!("tvr: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cmd: Command, comm: &dyn Comm) -> Result<()> {
    match cmd {
        Command::Render {
            scene,
            output,
            orbit,
            flags,
        } => cmd_render(&scene, &output, orbit, &flags, comm),
        Command::Info { volume, json } if comm.rank() == 0 => cmd_info(&volume, json),
        Command::Info { .. } => Ok(()),
        Command::Bench {
            scene,
            frames,
            json,
            ceiling,
            flags,
        } => cmd_bench(&scene, frames, json, ceiling, &flags, comm),
        Command::Demo { output, flags } => cmd_demo(&output, &flags, comm),
        Command::Serve {
            scene,
            port,
            bind,
            flags,
        } => serve::run(&scene, &flags, port, bind, comm),
    }
}

/// Loads a scene file and applies the flags.
fn load_scene(path: &Path, flags: &SceneFlags) -> Result<Scene> {
    let mut scene = Scene::load(path)?;
    scene.apply(&flags.overrides())?;
    Ok(scene)
}

/// The CPU's model name (`/proc/cpuinfo`), or `unknown`.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// Every frame allocates and frees the same few large buffers (the eye
/// buffer, the ring of light buffers, the image, spans). Above glibc's mmap
/// threshold each is mapped when allocated and unmapped when freed, so
/// every frame faults its pages in and clears them again: 16 000 page
/// faults a CT-head frame, and 0.84–0.92 of the time once they went. And
/// setting any of these thresholds turns off glibc's own raising of the
/// mmap threshold, so both are set: buffers up to 16 MiB (a 512² eye
/// buffer is 8 MiB) come from the heap, and freed memory stays there for
/// the next frame. Larger buffers (a volume's densities and bricks) are
/// still mapped: with a 1 GiB threshold a 1-rank Visible Human frame
/// peaked at 582 MB instead of 465 MB, and at 32 MiB the 4-rank `objdiv`
/// frame's peak per rank rose from 0.35 to 0.41 of one rank's, past the
/// test's 0.4.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only tunes the allocator's thresholds, before any
    // thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 16 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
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

fn progress(len: usize, what: &str) -> ProgressBar {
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

fn cmd_render(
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
            set_threads(&scene);
            let data = ranks::prepare(&scene, comm)?;
            if let (Some(img), _) = ranks::frame(&scene, &data, comm, flags.compositor) {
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
            set_threads(&scene);
            let data = ranks::prepare(&scene, comm)?;
            if root {
                std::fs::create_dir_all(output).map_err(|e| FileError::io(output, &e))?;
            }
            let bar = progress(if root { n } else { 0 }, "orbit");
            let mut s = scene.clone();
            for i in 0..n {
                s.camera.azimuth = scene.camera.azimuth + 360.0 * i as f64 / n as f64;
                if let (Some(img), _) = ranks::frame(&s, &data, comm, flags.compositor) {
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

fn cmd_info(path: &Path, json: bool) -> Result<()> {
    if path.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    let v = tvr_volume::read_volume(path)?;
    let st = v.stats()?;
    let hist = v.histogram(64)?;
    if json {
        let j = serde_json::json!({
            "path": path.display().to_string(),
            "dims": v.dims,
            "voxel_type": v.voxel_type().name(),
            "spacing": v.spacing,
            "extent": v.extent,
            "min": st.min,
            "max": st.max,
            "mean": st.mean,
            "histogram": { "bins": hist.len(), "lo": st.min, "hi": st.max, "counts": hist },
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&j).expect("JSON of plain values")
        );
        return Ok(());
    }
    println!("{}", path.display());
    println!("  dims       {} x {} x {}", v.dims[0], v.dims[1], v.dims[2]);
    println!("  voxel type {}", v.voxel_type().name());
    println!(
        "  spacing    {} {} {}",
        v.spacing[0], v.spacing[1], v.spacing[2]
    );
    println!("  min        {}", st.min);
    println!("  max        {}", st.max);
    println!("  mean       {:.6}", st.mean);
    println!("  histogram  (16 bins over min..max, log scale)");
    let coarse: Vec<u64> = hist.chunks(4).map(|c| c.iter().sum()).collect();
    let top = coarse
        .iter()
        .map(|&c| ((c + 1) as f64).ln())
        .fold(0.0, f64::max);
    let width = st.max - st.min;
    for (b, &c) in coarse.iter().enumerate() {
        let lo = st.min + width * b as f64 / coarse.len() as f64;
        let bar = if top > 0.0 {
            (((c + 1) as f64).ln() / top * 40.0) as usize
        } else {
            0
        };
        println!("  {lo:>12.4} {c:>10} {}", "#".repeat(bar));
    }
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// This machine's trilinear-sampling ceiling, as `tvr bench --ceiling`
/// quotes it: samples a second in cache and from memory, the same per
/// thread, and the frame rate a frame's samples at the faster rate allow,
/// from the voxel type the scene's bricked copy holds.
struct Ceiling {
    voxels: tvr_render_cpu::Voxels,
    cache: f64,
    mem: f64,
    per_thread: (f64, f64),
    fps: f64,
}

fn cmd_bench(
    path: &Path,
    frames: usize,
    json: bool,
    ceiling: bool,
    flags: &SceneFlags,
    comm: &dyn Comm,
) -> Result<()> {
    if frames == 0 {
        return Err(FileError::usage("--frames must be at least 1"));
    }
    let scene = load_scene(path, flags)?;
    set_threads(&scene);
    let data = ranks::prepare(&scene, comm)?;
    let root = comm.rank() == 0;
    // Per frame: the frame time on this rank, then its pass times, bytes
    // sent and samples; rank 0 gathers them.
    let mut mine: Vec<f64> = Vec::with_capacity(frames * 6);
    let bar = progress(if root { frames } else { 0 }, "bench");
    let mut s = scene.clone();
    for i in 0..frames {
        s.camera.azimuth = scene.camera.azimuth + 360.0 * i as f64 / frames as f64;
        let t = Instant::now();
        let (_, st) = ranks::frame(&s, &data, comm, flags.compositor);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        mine.extend([
            ms,
            st.pass1_ms,
            st.pass2_ms,
            st.pass3_ms,
            st.bytes_sent as f64,
            st.samples as f64,
        ]);
        bar.inc(1);
    }
    bar.finish_and_clear();
    mine.push(ranks::peak_memory_kib().unwrap_or(0) as f64);
    let Some(all) = comm.gather(&mine) else {
        return Ok(());
    };
    // A frame takes as long as its slowest rank; samples add up.
    let per = |f: usize, c: usize| all.iter().map(|r| r[f * 6 + c]).fold(0.0, f64::max);
    let mut ms: Vec<f64> = (0..frames).map(|f| per(f, 0)).collect();
    let mut passes = [1, 2, 3].map(|c| (0..frames).map(|f| per(f, c)).collect::<Vec<f64>>());
    let mut bytes: Vec<f64> = (0..frames).map(|f| per(f, 4)).collect();
    let samples: f64 = all
        .iter()
        .map(|r| (0..frames).map(|f| r[f * 6 + 5]).sum::<f64>())
        .sum();
    let peak_kib: Vec<f64> = all.iter().map(|r| r[frames * 6]).collect();
    let total_s: f64 = ms.iter().sum::<f64>() / 1e3;
    let (lo, hi) = (
        ms.iter().cloned().fold(f64::INFINITY, f64::min),
        ms.iter().cloned().fold(0.0, f64::max),
    );
    let med = median(&mut ms);
    let sps = samples / total_s;
    let per_frame = samples / frames as f64;
    let threads = rayon::current_num_threads();
    let [p1, p2, p3] = passes.each_mut().map(|p| median(p));
    let bytes_med = median(&mut bytes);
    let decomposition = match data.layout.split {
        tvr_mpi::Split::Bricks(g) => format!("objdiv {}x{}x{}", g[0], g[1], g[2]),
        tvr_mpi::Split::Slabs => "halfvecdiv".to_string(),
    };
    // Ceiling: a 64³ grid (0.7 MiB as bricked 16-bit voxels, twice that as
    // `f32`: in cache) and a 400³ one (182 or 364 MiB: from memory), all
    // threads, the median of 5 runs each, of the voxel type the scene's
    // passes read (the ranks' copies are alike: one type and one range for
    // the whole volume).
    let ceil = ceiling.then(|| {
        let voxels = data.bricks.voxels();
        let rate = |n: usize, per: usize| {
            let mut v: Vec<f64> = (0..5)
                .map(|_| tvr_render_cpu::trilinear_rate(n, per, voxels))
                .collect();
            median(&mut v)
        };
        let (cache, mem) = (rate(64, 4_000_000), rate(400, 4_000_000));
        Ceiling {
            voxels,
            cache,
            mem,
            // The figure is per core: the ceiling runs one thread a
            // core unless `--threads` says otherwise, as the frames do.
            per_thread: (cache / threads as f64, mem / threads as f64),
            // The bound this sets: no frame of these samples is faster.
            fps: cache.max(mem) / per_frame,
        }
    });
    // Which row loops ran, and on what: figures compare only within one CPU.
    let kernels = format!("{:?}", tvr_render_cpu::Simd::Avx512.available()).to_lowercase();
    let cpu = cpu_model();
    if json {
        let mut j = serde_json::json!({
            "scene": path.display().to_string(),
            "dims": data.full_dims,
            "fps": 1e3 / med,
            "ms_per_frame": med,
            "ms_min": lo,
            "ms_max": hi,
            "samples_per_second": sps,
            "samples_per_frame": per_frame,
            "width": scene.camera.width,
            "height": scene.camera.height,
            "slices": data.slices,
            "shadow_res": scene.render.shadow_res,
            "ranks": comm.size(),
            "threads": threads,
            "frames": frames,
            "decomposition": decomposition,
            "compositor": format!("{:?}", flags.compositor).to_lowercase(),
            "pass1_ms": p1,
            "pass2_ms": p2,
            "pass3_ms": p3,
            "bytes_sent_per_frame": bytes_med,
            "peak_memory_kib_per_rank": peak_kib,
            "kernels": kernels,
            "cpu": cpu,
        });
        if let Some(c) = &ceil {
            j["ceiling_in_cache_samples_per_second"] = serde_json::json!(c.cache);
            j["ceiling_in_memory_samples_per_second"] = serde_json::json!(c.mem);
            j["ceiling_in_cache_samples_per_second_per_thread"] = serde_json::json!(c.per_thread.0);
            j["ceiling_in_memory_samples_per_second_per_thread"] =
                serde_json::json!(c.per_thread.1);
            j["fraction_of_ceiling_in_cache"] = serde_json::json!(sps / c.cache);
            j["fraction_of_ceiling_in_memory"] = serde_json::json!(sps / c.mem);
            j["ceiling_fps"] = serde_json::json!(c.fps);
            j["ceiling_voxels"] = serde_json::json!(c.voxels.name());
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&j).expect("JSON of plain values")
        );
    } else {
        println!(
            "{}: {} x {}, {} slices, {}² light buffer, {} rank(s) ({decomposition}), {threads} threads, {frames} frames",
            path.display(),
            scene.camera.width,
            scene.camera.height,
            data.slices,
            scene.render.shadow_res,
            comm.size(),
        );
        println!("  {kernels} kernels on {cpu}");
        println!(
            "  median {med:.1} ms/frame ({:.2} fps), min {lo:.1}, max {hi:.1}",
            1e3 / med
        );
        println!(
            "  {:.1} M samples/s, {:.2} M samples a frame",
            sps / 1e6,
            per_frame / 1e6
        );
        println!("  passes (median ms, slowest rank): 1 light {p1:.1}, 2 render {p2:.1}, 3 composite {p3:.1}");
        println!("  bytes sent per frame (most by one rank): {bytes_med:.0}");
        println!("  peak memory per rank (KiB): {peak_kib:?}");
        if let Some(c) = &ceil {
            println!(
                "  ceiling (trilinear, {} voxels, {threads} threads): {:.1} M/s in cache ({:.1} a thread), \
                 {:.1} M/s from memory ({:.1} a thread); renderer at {:.0} % / {:.0} % of it",
                c.voxels.name(),
                c.cache / 1e6,
                c.per_thread.0 / 1e6,
                c.mem / 1e6,
                c.per_thread.1 / 1e6,
                100.0 * sps / c.cache,
                100.0 * sps / c.mem
            );
            println!(
                "  at the ceiling's rate a frame's samples alone take {:.1} ms ({:.2} fps)",
                1e3 / c.fps,
                c.fps
            );
        }
    }
    Ok(())
}

fn cmd_demo(output: &Path, flags: &SceneFlags, comm: &dyn Comm) -> Result<()> {
    if comm.rank() == 0 {
        output::check_writable(output)?;
    }
    let n = demo::DEMO_SIZE;
    let mut scene = Scene::for_volume(format!("synthetic:{n}x{n}x{n}"));
    scene.transfer = TransferSource::Inline(demo::demo_transfer());
    scene.camera.azimuth = 35.0;
    scene.camera.elevation = 25.0;
    scene.render.slices = Some(256);
    scene.render.background = [0.08, 0.08, 0.1];
    scene.apply(&flags.overrides())?;
    set_threads(&scene);
    let data = ranks::prepare(&scene, comm)?;
    let t = Instant::now();
    if let (Some(img), _) = ranks::frame(&scene, &data, comm, flags.compositor) {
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
