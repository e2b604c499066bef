//! The distributed frame of translucentvr: the seed's three passes, written
//! once against [`tvr_composite::Comm`]. A single-process run is this code
//! with one rank and [`tvr_composite::LocalComm`]; the MPI communicator
//! plugs into the same calls.
//!
//! 1. Pass 1: each rank's light transmittance of its region; an exclusive
//!    scan with multiplication along the light order gives every rank its
//!    initial light buffer.
//! 2. Pass 2: each rank renders its region from that buffer into a framelet.
//! 3. Pass 3: framelets composited with *over* in eye order; rank 0 gets the
//!    frame.

mod layout;
#[cfg(feature = "mpi")]
mod mpi_comm;
pub use layout::{auto_decomposition, Layout, Split};
#[cfg(feature = "mpi")]
pub use mpi_comm::MpiComm;
use std::time::Instant;
use tvr_composite::{composite, exscan_multiply, Comm, Compositor, Image};
use tvr_render_cpu::{light_pass, render_pass, Field, LightBuffer, Options, Region, Shading};
use tvr_slicing::Plan;
use tvr_transfer::TransferFunction;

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

/// One rank's share of a frame.
#[derive(Debug, Clone, Copy)]
pub struct Part<'a> {
    /// The densities this rank holds.
    pub field: Field<'a>,
    /// The texture coordinates it owns.
    pub region: Region,
    /// What the passes may skip.
    pub options: Options,
    /// How pass 3 composites.
    pub compositor: Compositor,
}

/// Renders one frame on every rank of `comm`; rank 0 gets the image.
/// `light_order` and `eye_order` list the ranks front first along the light
/// and along the eye.
pub fn render_frame(
    comm: &dyn Comm,
    plan: &Plan,
    tf: &TransferFunction,
    shading: Shading,
    part: Part<'_>,
    light_order: &[usize],
    eye_order: &[usize],
) -> (Option<Image>, FrameStats) {
    let mut stats = FrameStats::default();
    let t0 = Instant::now();
    let res = plan.light.res;
    // Pass 1: the last rank along the light feeds nobody, so it skips the
    // light-only pass (with one rank, nobody computes it).
    let is_last = light_order.last() == Some(&comm.rank());
    let mut map = if is_last {
        vec![1.0f32; res * res]
    } else {
        let (light, s) = light_pass(plan, part.field, tf, &part.region, shading, part.options);
        stats.samples += s.samples;
        light.to_f32()
    };
    comm.take_bytes_sent();
    exscan_multiply(comm, &mut map, light_order);
    let initial = LightBuffer::from_f32(res, &map);
    stats.pass1_ms = t0.elapsed().as_secs_f64() * 1e3;

    let t1 = Instant::now();
    let (framelet, s) = render_pass(
        plan,
        part.field,
        tf,
        &part.region,
        shading,
        initial,
        part.options,
    );
    stats.samples += s.samples;
    stats.pass2_ms = t1.elapsed().as_secs_f64() * 1e3;

    let t2 = Instant::now();
    let image = composite(
        comm,
        part.compositor,
        framelet,
        eye_order,
        plan.camera.width,
        plan.camera.height,
    );
    stats.pass3_ms = t2.elapsed().as_secs_f64() * 1e3;
    stats.bytes_sent = comm.take_bytes_sent();
    (image, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tvr_composite::LocalComm;
    use tvr_render_cpu::reference;
    use tvr_slicing::Plan;
    use tvr_transfer::Curve;

    /// The one-rank frame is the single-node picture: the scalar reference.
    #[test]
    fn one_rank_frame_equals_the_reference() {
        let n = 12usize;
        let data: Vec<f32> = (0..n * n * n)
            .map(|v| ((v * 7919) % 101) as f32 / 100.0)
            .collect();
        let vol = tvr_volume::Densities { dims: [n; 3], data };
        let tf = TransferFunction {
            curves: [
                Curve::constant(1.0),
                Curve::new(vec![(0.0, 0.2), (1.0, 0.9)]).unwrap(),
                Curve::constant(0.5),
                Curve::new(vec![(0.3, 0.0), (1.0, 0.4)]).unwrap(),
            ],
        };
        let camera = tvr_scene::Camera {
            azimuth: 40.0,
            elevation: 15.0,
            width: 24,
            height: 20,
            ..Default::default()
        };
        let l = tvr_scene::Light::default().world_dir(&camera);
        let plan = Plan::new(&camera, l, [1.0, 0.8, 0.6], [n; 3], 40, 24);
        let part = Part {
            field: Field::whole(&vol),
            region: Region::whole(),
            options: Options::EXACT,
            compositor: Compositor::Direct,
        };
        let (img, stats) =
            render_frame(&LocalComm, &plan, &tf, Shading::default(), part, &[0], &[0]);
        let img = img.expect("rank 0 gets the frame");
        let want = reference::render(&plan, &vol, &tf, Shading::default());
        let max = img
            .pixels
            .iter()
            .zip(&want)
            .flat_map(|(a, b)| (0..4).map(move |c| (a[c] as f64 - b[c]).abs()))
            .fold(0.0, f64::max);
        assert!(max <= 1e-5, "max abs difference {max:e}");
        assert!(
            want.iter().any(|p| p[3] > 0.1),
            "the scene must show something"
        );
        assert!(stats.samples > 0);
    }
}
