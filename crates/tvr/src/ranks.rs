//! The ranks of a run: the MPI world when `mpirun`/`srun` started this
//! process, else one in-process rank; each rank's share of a scene's data
//! (its brick with ghost voxels, or the whole volume), classified alike on
//! every rank; and one frame over them.

use tvr_composite::{Comm, Compositor, Image, LocalComm};
use tvr_error::Result;
use tvr_mpi::{render_frame, FrameStats, Layout, Part};
use tvr_render_cpu::{Bricks, Field, MinMax, Options, Shading};
use tvr_scene::{density_histogram, Scene};
use tvr_slicing::Plan;
use tvr_transfer::TransferFunction;
use tvr_volume::{read_header, read_volume_box, Densities, ReadOptions, Samples};

/// The communicator of this run.
pub enum World {
    /// One process, no MPI.
    Local(LocalComm),
    /// MPI ranks.
    Mpi(tvr_mpi::MpiComm),
}

impl World {
    /// MPI when a launcher started us (OpenMPI, PMIx or PMI variables),
    /// else one local rank.
    pub fn new() -> World {
        let launched = ["OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"]
            .iter()
            .any(|v| std::env::var_os(v).is_some());
        if launched {
            if let Some(c) = tvr_mpi::MpiComm::init() {
                return World::Mpi(c);
            }
        }
        World::Local(LocalComm)
    }

    /// As the trait object the frame code takes.
    pub fn comm(&self) -> &dyn Comm {
        match self {
            World::Local(c) => c,
            World::Mpi(c) => c,
        }
    }

    /// Ends the whole job after an error on this rank.
    pub fn fail(&self) -> ! {
        match self {
            World::Local(_) => std::process::exit(1),
            World::Mpi(c) => c.abort(1),
        }
    }
}

/// One rank's share of a scene's data.
pub struct RankData {
    /// How the ranks share the volume.
    pub layout: Layout,
    /// The held densities (brick and ghosts, or all).
    pub densities: Densities,
    /// Global index of the first held voxel.
    pub origin: [usize; 3],
    /// Voxels of the whole volume.
    pub full_dims: [usize; 3],
    /// Physical size of the whole volume, `max = 1`.
    pub size: [f64; 3],
    /// The transfer function, alike on every rank.
    pub transfer: TransferFunction,
    /// The slice count in force.
    pub slices: usize,
    /// Min/max over bricks of the held densities, for skipping.
    pub minmax: MinMax,
    /// The held densities brick by brick, for the AVX-512 sampler.
    pub bricks: Bricks,
}

/// Densities of voxels `[lo, hi)` of a grid.
fn crop(d: &Densities, lo: [usize; 3], hi: [usize; 3]) -> Densities {
    let [nx, ny, _] = d.dims;
    let dims = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let mut data = Vec::with_capacity(dims.iter().product());
    for k in lo[2]..hi[2] {
        for j in lo[1]..hi[1] {
            let row = nx * (j + ny * k);
            data.extend_from_slice(&d.data[row + lo[0]..row + hi[0]]);
        }
    }
    Densities { dims, data }
}

/// Reads and classifies this rank's share of `scene`: only its held voxels
/// (brick and ghosts) are read. Statistics every rank must agree on (the
/// normalisation range, the automatic curves' histogram) are taken over
/// owned voxels and combined over all ranks.
pub fn prepare(scene: &Scene, comm: &dyn Comm) -> Result<RankData> {
    let header = read_header(&scene.volume)?;
    let full_dims = header.dims;
    let m = header.extent.iter().cloned().fold(0.0f64, f64::max);
    let size = if m > 0.0 {
        header.extent.map(|e| e / m)
    } else {
        [1.0; 3]
    };
    let layout = Layout::new(scene.render.decomposition, comm.size(), full_dims, size);
    let rank = comm.rank();
    let (hlo, hhi) = layout.held(rank);
    // With `flipped`, held z-range [a, b) of the mirrored volume is
    // [n − b, n − a) of the file.
    let nz = full_dims[2];
    let (mut flo, mut fhi) = (hlo, hhi);
    if scene.flipped {
        (flo[2], fhi[2]) = (nz - hhi[2], nz - hlo[2]);
    }
    let sub = read_volume_box(&scene.volume, flo, fhi, &ReadOptions::default())?;
    let mut held = sub.volume;
    if scene.flipped {
        held.flip_z();
    }
    held.stats()?; // a NaN or infinite voxel is an error naming the file
                   // Owned voxels, in the held box's own indices.
    let (olo, ohi) = layout.owned(rank);
    let (olo, ohi) = (
        std::array::from_fn::<usize, 3, _>(|a| olo[a].max(hlo[a]) - hlo[a]),
        std::array::from_fn::<usize, 3, _>(|a| ohi[a].max(hlo[a]) - hlo[a]),
    );
    let range = match (scene.range, &held.samples) {
        (Some(r), _) => r,
        (None, Samples::U8(_)) => (0.0, 255.0),
        (None, s) => {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let [nx, ny, _] = held.dims;
            for k in olo[2]..ohi[2] {
                for j in olo[1]..ohi[1] {
                    for i in olo[0]..ohi[0] {
                        let v = s.get(i + nx * (j + ny * k));
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
            }
            comm.all_min_max(lo, hi)
        }
    };
    let densities = held.densities(Some(range))?;
    drop(held);
    let transfer = scene.transfer_function(|| {
        let mut hist = density_histogram(&crop(&densities, olo, ohi).data);
        comm.all_sum(&mut hist);
        hist
    })?;
    let field = Field {
        data: &densities.data,
        dims: densities.dims,
        origin: hlo,
        global: full_dims,
        minmax: None,
        bricks: None,
    };
    let minmax = MinMax::new(&field);
    // Integer data normalised over an integer range get u16 bricks
    // (`Bricks::new` checks that every density is a multiple of 1/width).
    let bricks = Bricks::new(&field, Some(range.1 - range.0));
    Ok(RankData {
        layout,
        densities,
        origin: hlo,
        full_dims,
        size,
        transfer,
        slices: scene.slice_count(full_dims),
        minmax,
        bricks,
    })
}

/// One frame of `scene` over all ranks; rank 0 gets the image.
pub fn frame(
    scene: &Scene,
    data: &RankData,
    comm: &dyn Comm,
    compositor: Compositor,
) -> (Option<Image>, FrameStats) {
    let plan = Plan::new(
        &scene.camera,
        scene.light.world_dir(&scene.camera),
        data.size,
        data.full_dims,
        data.slices,
        scene.render.shadow_res,
    );
    let (region, light_order, eye_order) = data.layout.frame(comm.rank(), &plan);
    let field = Field {
        data: &data.densities.data,
        dims: data.densities.dims,
        origin: data.origin,
        global: data.full_dims,
        minmax: Some(&data.minmax),
        bricks: Some(&data.bricks),
    };
    let part = Part {
        field,
        region,
        options: Options::default(),
        compositor,
    };
    render_frame(
        comm,
        &plan,
        &data.transfer,
        Shading::from(&scene.light),
        part,
        &light_order,
        &eye_order,
    )
}

/// This process's peak resident memory (`VmHWM`) in KiB, where Linux says.
pub fn peak_memory_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
