//! The frame-cancel switch (tvr-frame's, which the viewer sets for newer
//! input) stops the CPU passes between blocks of slices. Alone in its test
//! binary: the switch is the process's.

use std::time::{Duration, Instant};
use tvr_frame::{cancel_frame, clear_cancel, Held, Job, Region, RegionRenderer, Shading};
use tvr_render_cpu::{CpuRenderer, Options};
use tvr_scene::{Camera, Light};
use tvr_slicing::Plan;

#[test]
fn a_cancelled_frame_returns_between_blocks() {
    let n = 64;
    let (vol, tf) = tvr_testdata::kit::dense_scene(n);
    let held = Held {
        dims: vol.dims,
        origin: [0; 3],
        global: [n; 3],
        range: (0.0, 1.0),
    };
    let camera = Camera {
        width: 512,
        height: 512,
        ..Default::default()
    };
    let light = Light::default();
    // Many slices: seconds of work for this machine.
    let plan = Plan::new(
        &camera,
        light.world_dir(&camera),
        [1.0; 3],
        [n; 3],
        20000,
        256,
    );
    let job = Job {
        held: &held,
        plan: &plan,
        transfer: &tf,
        shading: Shading::from(&light),
        region: Region::whole(),
    };
    let mut r = CpuRenderer::new(Options::EXACT);
    r.prepare(&held, vol.into()).unwrap();
    let ones = vec![1.0f32; 256 * 256];
    // The whole frame's time, measured on a short one: 1/50 of the slices.
    let short = Plan::new(
        &camera,
        light.world_dir(&camera),
        [1.0; 3],
        [n; 3],
        400,
        256,
    );
    let t = Instant::now();
    let _ = r.framelet(
        &Job {
            plan: &short,
            ..job
        },
        &ones,
    );
    let whole = t.elapsed() * 50;
    clear_cancel();
    let t = Instant::now();
    std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(Duration::from_millis(100));
            cancel_frame();
        });
        let _ = r.framelet(&job, &ones);
    });
    let took = t.elapsed();
    clear_cancel();
    eprintln!("cancelled after {took:?}; the whole frame takes about {whole:?}");
    assert!(took < whole / 4, "{took:?} of about {whole:?}");
    assert!(took < Duration::from_secs(2), "{took:?}");
}
