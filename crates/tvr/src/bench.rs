//! `tvr bench SCENE`: N frames orbiting the volume, timed on every rank;
//! rank 0 prints the median frame time, samples per second, the passes'
//! times, bytes sent and peak memory, and with `--ceiling` this machine's
//! trilinear-sampling ceiling.

use crate::cli::{load_scene, SceneFlags};
use crate::start;
use std::path::Path;
use std::time::Instant;
use tvr_composite::Comm;
use tvr_error::{FileError, Result};
use tvr_frame::RegionRenderer;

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
    /// The voxel type (CPU) or texture format (GPU) sampled.
    voxels: String,
    cache: f64,
    mem: f64,
    per_thread: (f64, f64),
    fps: f64,
}

/// Runs `tvr bench` on every rank of `comm`; rank 0 prints.
pub fn run(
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
    let t0 = Instant::now();
    let (renderer, data) = start::start(&scene, comm)?;
    // Set-up (reading, densities, bricks, curves), the slowest rank's.
    let setup_ms = {
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        tvr_frame::all_min_max(comm, ms, ms).1
    };
    let root = comm.rank() == 0;
    // Per frame: the frame time on this rank, then its pass times, bytes
    // sent and samples; rank 0 gathers them.
    let mut mine: Vec<f64> = Vec::with_capacity(frames * 6);
    let bar = start::progress(if root { frames } else { 0 }, "bench");
    let mut s = scene.clone();
    // Rank 0's GPU pass times (timestamp queries), where it has them.
    let mut gpu_ms: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for i in 0..frames {
        s.camera.azimuth = scene.camera.azimuth + 360.0 * i as f64 / frames as f64;
        let t = Instant::now();
        let (_, st) = tvr_frame::frame(&s, &data, &renderer, comm, flags.compositor);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        mine.extend([
            ms,
            st.pass1_ms,
            st.pass2_ms,
            st.pass3_ms,
            st.bytes_sent as f64,
            st.samples as f64,
        ]);
        if let Some(g) = renderer.gpu() {
            for (v, t) in gpu_ms.iter_mut().zip(g.take_gpu_ms()) {
                v.extend(t);
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    mine.push(peak_memory_kib().unwrap_or(0) as f64);
    let all = tvr_frame::all_gather_f64(comm, &mine);
    if !root {
        return Ok(());
    }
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
        tvr_frame::Split::Bricks(g) => format!("objdiv {}x{}x{}", g[0], g[1], g[2]),
        tvr_frame::Split::Slabs => "halfvecdiv".to_string(),
    };
    // Ceiling: a 64³ grid (0.7 MiB as bricked 16-bit voxels, twice that as
    // `f32`: in cache) and a 400³ one (182 or 364 MiB: from memory), all
    // threads, the median of 5 runs each, of the voxel type the scene's
    // passes read (the ranks' copies are alike: one type and one range for
    // the whole volume).
    let ceil = ceiling.then(|| {
        let (voxels, cache, mem, per_thread) = match &renderer {
            start::Renderer::Cpu(r) => {
                let voxels = r.voxels().expect("the renderer was prepared by start");
                let rate = |n: usize, per: usize| {
                    let mut v: Vec<f64> = (0..5)
                        .map(|_| tvr_render_cpu::trilinear_rate(n, per, voxels))
                        .collect();
                    median(&mut v)
                };
                let (cache, mem) = (rate(64, 4_000_000), rate(400, 4_000_000));
                // The figure is per core: the ceiling runs one
                // thread a core unless `--threads` says otherwise, as the
                // frames do.
                let per = (cache / threads as f64, mem / threads as f64);
                (voxels.name().to_string(), cache, mem, per)
            }
            // The GPU's own sampler on the same texture format.
            start::Renderer::Gpu(g) => {
                let (cache, mem) = (g.trilinear_rate(64), g.trilinear_rate(400));
                let format = g
                    .volume_format()
                    .expect("the renderer was prepared by start");
                (format!("{format:?}"), cache, mem, (cache, mem))
            }
        };
        Ceiling {
            voxels,
            cache,
            mem,
            per_thread,
            // The bound this sets: no frame of these samples is faster.
            fps: cache.max(mem) / per_frame,
        }
    });
    // Which row loops ran, and on what: figures compare only within one CPU.
    // The kernels' instruction set and lane type (`avx512-f32`, `avx2-f32`,
    // `portable-f32`).
    let kernels = tvr_render_cpu::Simd::Avx512.available().name();
    let cpu = cpu_model();
    if json {
        let mut j = serde_json::json!({
            "scene": path.display().to_string(),
            "dims": data.held.global,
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
            "setup_ms": setup_ms,
            "kernels": kernels,
            "cpu": cpu,
            "backend": renderer.name(),
            "gpu_ms": (!gpu_ms[1].is_empty()).then(|| {
                let [mut a, mut b] = gpu_ms.clone();
                serde_json::json!({
                    "pass1": if a.is_empty() { None } else { Some(median(&mut a)) },
                    "pass2": median(&mut b),
                })
            }),
            "adapter": renderer.gpu().map(|g| {
                let a = g.adapter();
                serde_json::json!({"name": a.name, "driver": a.driver, "device_type": a.device_type})
            }),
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
            j["ceiling_voxels"] = serde_json::json!(c.voxels);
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
        match renderer.gpu() {
            Some(g) => println!(
                "  gpu backend on {} ({}, {})",
                g.adapter().name,
                g.adapter().device_type,
                g.adapter().driver
            ),
            None => println!("  cpu backend: {kernels} kernels on {cpu}"),
        }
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
        println!("  set-up (read, densities, bricks, curves; slowest rank): {setup_ms:.0} ms");
        if let Some(c) = &ceil {
            if renderer.gpu().is_some() {
                println!(
                    "  ceiling (the GPU's trilinear sampler, {} texture): {:.1} M/s in cache, \
                     {:.1} M/s from memory; renderer at {:.0} % / {:.0} % of it",
                    c.voxels,
                    c.cache / 1e6,
                    c.mem / 1e6,
                    100.0 * sps / c.cache,
                    100.0 * sps / c.mem
                );
            } else {
                println!(
                    "  ceiling (trilinear, {} voxels, {threads} threads): {:.1} M/s in cache ({:.1} a thread), \
                     {:.1} M/s from memory ({:.1} a thread); renderer at {:.0} % / {:.0} % of it",
                    c.voxels,
                    c.cache / 1e6,
                    c.per_thread.0 / 1e6,
                    c.mem / 1e6,
                    c.per_thread.1 / 1e6,
                    100.0 * sps / c.cache,
                    100.0 * sps / c.mem
                );
            }
            println!(
                "  at the ceiling's rate a frame's samples alone take {:.1} ms ({:.2} fps)",
                1e3 / c.fps,
                c.fps
            );
        }
    }
    Ok(())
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

/// This process's peak resident memory (`VmHWM`) in KiB, where Linux says.
fn peak_memory_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
