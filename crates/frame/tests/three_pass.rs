//! The frame against the scalar reference: one rank (the single-node
//! picture) and three threaded ranks under each decomposition and
//! compositor. The reference renders the whole volume in f64 without any
//! decomposition, so it checks the layout, the light-buffer scan and the
//! compositing together.

use tvr_composite::{Comm, Compositor, LocalComm, ThreadComm};
use tvr_frame::{render_frame, Held, Job, Layout, RegionRenderer, Shading};
use tvr_render_cpu::{reference, CpuRenderer, Options};
use tvr_scene::Decomposition;
use tvr_slicing::Plan;
use tvr_transfer::{Curve, TransferFunction};
use tvr_volume::Densities;

const N: usize = 12;

fn volume() -> Densities {
    let data = (0..N * N * N)
        .map(|v| ((v * 7919) % 101) as f32 / 100.0)
        .collect();
    Densities { dims: [N; 3], data }
}

fn transfer() -> TransferFunction {
    TransferFunction {
        curves: [
            Curve::constant(1.0),
            Curve::new(vec![(0.0, 0.2), (1.0, 0.9)]).unwrap(),
            Curve::constant(0.5),
            Curve::new(vec![(0.3, 0.0), (1.0, 0.4)]).unwrap(),
        ],
    }
}

fn plan(size: [f64; 3]) -> Plan {
    let camera = tvr_scene::Camera {
        azimuth: 40.0,
        elevation: 15.0,
        width: 24,
        height: 20,
        ..Default::default()
    };
    let l = tvr_scene::Light::default().world_dir(&camera);
    Plan::new(&camera, l, size, [N; 3], 40, 24)
}

use tvr_testdata::kit::crop;

/// The largest difference of any channel of any pixel.
fn max_abs(img: &tvr_composite::Image, want: &[[f64; 4]]) -> f64 {
    img.pixels
        .iter()
        .zip(want)
        .flat_map(|(a, b)| (0..4).map(move |c| (a[c] as f64 - b[c]).abs()))
        .fold(0.0, f64::max)
}

/// One rank's frame over `comm`, from its share of `vol` under `split`.
fn rank_frame(
    comm: &dyn Comm,
    split: Decomposition,
    vol: &Densities,
    compositor: Compositor,
    shading: Shading,
) -> (Option<tvr_composite::Image>, u64) {
    let size = [1.0, 0.8, 0.6];
    let layout = Layout::new(split, comm.size(), [N; 3], size);
    let (lo, hi) = layout.held(comm.rank());
    let voxels = crop(vol, lo, hi);
    let held = Held {
        dims: voxels.dims,
        origin: lo,
        global: [N; 3],
        range: (0.0, 1.0),
    };
    let mut renderer = CpuRenderer::new(Options::EXACT);
    renderer.prepare(&held, voxels.into()).unwrap();
    let plan = plan(size);
    let (region, light_order, eye_order) = layout.frame(comm.rank(), &plan);
    let tf = transfer();
    let job = Job {
        held: &held,
        plan: &plan,
        transfer: &tf,
        shading,
        region,
    };
    let (img, stats) = render_frame(comm, &renderer, &job, compositor, &light_order, &eye_order);
    (img, stats.samples)
}

/// The one-rank frame is the single-node picture: the scalar reference.
#[test]
fn one_rank_frame_equals_the_reference() {
    let vol = volume();
    let (img, samples) = rank_frame(
        &LocalComm,
        Decomposition::ObjDiv,
        &vol,
        Compositor::Direct,
        Shading::default(),
    );
    let img = img.expect("rank 0 gets the frame");
    let want = reference::render(
        &plan([1.0, 0.8, 0.6]),
        &vol,
        &transfer(),
        Shading::default(),
    );
    let max = max_abs(&img, &want);
    assert!(max <= 1e-5, "max abs difference {max:e}");
    assert!(
        want.iter().any(|p| p[3] > 0.1),
        "the scene must show something"
    );
    assert!(samples > 0);
}

/// Three ranks give the reference picture under every decomposition and
/// compositor: regions own their shared faces once, light crosses them
/// through the scan, and *over* runs in eye order. `objdiv` is compared
/// without shadows (`k_d = 0`): with them it differs by design in a band
/// along inner brick faces (docs/design.md, "Distribution"), which the
/// `tvr` tests measure on real data.
#[test]
fn three_ranks_equal_the_reference_under_each_split_and_compositor() {
    let vol = volume();
    let unshadowed = Shading {
        ambient: 1.0,
        diffuse: 0.0,
        scattering: 0.0,
    };
    for (split, shading) in [
        (Decomposition::HalfVecDiv, Shading::default()),
        (Decomposition::ObjDiv, unshadowed),
    ] {
        let want = reference::render(&plan([1.0, 0.8, 0.6]), &vol, &transfer(), shading);
        assert!(want.iter().any(|p| p[3] > 0.1));
        for compositor in [Compositor::Direct, Compositor::RadixK, Compositor::Reduce] {
            let vol = &vol;
            let images: Vec<_> = std::thread::scope(|s| {
                let handles: Vec<_> = ThreadComm::group(3)
                    .into_iter()
                    .map(|c| s.spawn(move || rank_frame(&c, split, vol, compositor, shading).0))
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            assert!(images[1].is_none() && images[2].is_none());
            let img = images[0].as_ref().expect("rank 0 gets the frame");
            let max = max_abs(img, &want);
            assert!(
                max <= 1e-5,
                "{split:?} {compositor:?}: max abs difference {max:e}"
            );
        }
    }
}
