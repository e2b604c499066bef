//! The seed's three passes, written once against [`RegionRenderer`] and
//! [`Comm`]:
//!
//! 1. each rank's light transmittance of its region; an exclusive scan with
//!    multiplication along the light order gives every rank its initial
//!    light buffer (light reaches a region only through those before it);
//! 2. each rank renders its region from that buffer into a framelet;
//! 3. the framelets are composited with *over* in eye order; rank 0 gets
//!    the frame.

use crate::{Job, RankData, RegionRenderer, Shading};
use std::time::Instant;
use tvr_composite::{composite, exscan_multiply, Comm, Compositor, Image};
use tvr_scene::Scene;
use tvr_slicing::Plan;

/// Per-frame counters of one rank, as IceT keeps them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameStats {
    /// Bytes this rank sent during the frame.
    pub bytes_sent: u64,
    /// Milliseconds in pass 1 (light-only pass and the scan).
    pub pass1_ms: f64,
    /// Milliseconds in pass 2 (rendering the region).
    pub pass2_ms: f64,
    /// Milliseconds in pass 3 (compositing).
    pub pass3_ms: f64,
    /// Volume samples evaluated (after skipping).
    pub samples: u64,
}

/// Renders one frame of `job`'s region on every rank of `comm`; rank 0
/// gets the image. `light_order` and `eye_order` list the ranks front
/// first along the light and along the eye. Collective.
pub fn render_frame(
    comm: &dyn Comm,
    renderer: &dyn RegionRenderer,
    job: &Job<'_>,
    compositor: Compositor,
    light_order: &[usize],
    eye_order: &[usize],
) -> (Option<Image>, FrameStats) {
    let mut stats = FrameStats::default();
    let t0 = Instant::now();
    let res = job.plan.light.res;
    // Pass 1: the last rank along the light feeds nobody, so it skips the
    // light-only pass (with one rank, nobody computes it).
    let is_last = light_order.last() == Some(&comm.rank());
    let mut map = if is_last {
        vec![1.0f32; res * res]
    } else {
        let (map, s) = renderer.transmittance(job);
        stats.samples += s.samples;
        map
    };
    comm.take_bytes_sent();
    exscan_multiply(comm, &mut map, light_order);
    stats.pass1_ms = t0.elapsed().as_secs_f64() * 1e3;

    let t1 = Instant::now();
    let (framelet, s) = renderer.framelet(job, &map);
    stats.samples += s.samples;
    stats.pass2_ms = t1.elapsed().as_secs_f64() * 1e3;

    let t2 = Instant::now();
    let image = composite(
        comm,
        compositor,
        framelet,
        eye_order,
        job.plan.camera.width,
        job.plan.camera.height,
    );
    stats.pass3_ms = t2.elapsed().as_secs_f64() * 1e3;
    stats.bytes_sent = comm.take_bytes_sent();
    (image, stats)
}

/// One frame of `scene` (its camera, light and settings) over the ranks
/// of `comm`, from the share [`crate::prepare`] gave this rank; rank 0
/// gets the image. Collective.
pub fn frame(
    scene: &Scene,
    data: &RankData,
    renderer: &dyn RegionRenderer,
    comm: &dyn Comm,
    compositor: Compositor,
) -> (Option<Image>, FrameStats) {
    let plan = Plan::new(
        &scene.camera,
        scene.light.world_dir(&scene.camera),
        data.size,
        data.held.global,
        data.slices,
        scene.render.shadow_res,
    );
    let (region, light_order, eye_order) = data.layout.frame(comm.rank(), &plan);
    let job = Job {
        held: &data.held,
        plan: &plan,
        transfer: &data.transfer,
        shading: Shading::from(&scene.light),
        region,
    };
    render_frame(comm, renderer, &job, compositor, &light_order, &eye_order)
}
