//! The frame-cancel switch stops the GPU passes between chunks of blocks.
//! Alone in its test binary: the switch is the process's.

use std::time::{Duration, Instant};
use tvr_frame::{cancel_frame, clear_cancel, Held, Job, Region, RegionRenderer, Shading};
use tvr_render_gpu::{open, Want};
use tvr_scene::{Camera, Light};
use tvr_slicing::Plan;

#[test]
fn a_cancelled_gpu_frame_returns_between_chunks() {
    let mut gpu = match open(Want::Any, None, 0) {
        Ok(g) => g,
        Err(e) => {
            assert!(
                !tvr_testdata::in_ci(),
                "CI=true, where the GPU renderer must run: {e}"
            );
            tvr_testdata::skip(&format!("needs a Vulkan adapter: {e}"));
            return;
        }
    };
    let n = 32;
    let (vol, tf) = tvr_testdata::kit::dense_scene(n);
    let held = Held {
        dims: vol.dims,
        origin: [0; 3],
        global: [n; 3],
        range: (0.0, 1.0),
    };
    let camera = Camera {
        width: 128,
        height: 128,
        ..Default::default()
    };
    let light = Light::default();
    gpu.prepare(&held, vol.into()).unwrap();
    let plan = |slices| {
        Plan::new(
            &camera,
            light.world_dir(&camera),
            [1.0; 3],
            [n; 3],
            slices,
            128,
        )
    };
    let (short, long) = (plan(512), plan(40960));
    let job = |plan| Job {
        held: &held,
        plan,
        transfer: &tf,
        shading: Shading::from(&light),
        region: Region::whole(),
    };
    let ones = vec![1.0f32; 128 * 128];
    let t = Instant::now();
    let _ = gpu.framelet(&job(&short), &ones);
    let whole = t.elapsed() * 80;
    clear_cancel();
    let t = Instant::now();
    std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(Duration::from_millis(200));
            cancel_frame();
        });
        let _ = gpu.framelet(&job(&long), &ones);
    });
    let took = t.elapsed();
    clear_cancel();
    eprintln!("cancelled after {took:?}; the whole frame takes about {whole:?}");
    assert!(took < whole / 4, "{took:?} of about {whole:?}");
}
