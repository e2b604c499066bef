//! One rank's share of a scene's data: only its held voxels are read (its
//! brick and ghosts, or the whole volume), `flipped` applied, and the
//! statistics every rank must agree on (the normalisation range, the
//! automatic curves' histogram) taken over the voxels it owns and combined
//! over all ranks, so every rank classifies alike. This is the one load
//! path: the binary and the tests read and classify through [`prepare`].

use crate::agree::{all_min_max, all_sum};
use crate::{Held, Layout, RegionRenderer};
use tvr_composite::Comm;
use tvr_error::Result;
use tvr_scene::Scene;
use tvr_transfer::TransferFunction;
use tvr_volume::Samples;

/// One rank's share of a scene's data, prepared for its renderer.
#[derive(Debug, Clone)]
pub struct RankData {
    /// How the ranks share the volume.
    pub layout: Layout,
    /// The box of voxels this rank holds (its densities are the
    /// renderer's now).
    pub held: Held,
    /// Physical size of the whole volume, `max = 1`.
    pub size: [f64; 3],
    /// The transfer function, alike on every rank.
    pub transfer: TransferFunction,
    /// The slice count in force.
    pub slices: usize,
    /// The 256-bin density histogram of the whole volume (each rank's
    /// owned voxels, summed over the ranks), alike on every rank.
    pub histogram: Vec<u64>,
}

/// A box `[lo, hi)` of voxels.
type VoxelBox = ([usize; 3], [usize; 3]);

/// Each row of voxels `[lo, hi)` of a grid of `dims`, as a range of
/// indices into its data (`i` fastest).
fn rows(dims: [usize; 3], (lo, hi): VoxelBox) -> impl Iterator<Item = std::ops::Range<usize>> {
    let [nx, ny, _] = dims;
    (lo[2]..hi[2]).flat_map(move |k| {
        (lo[1]..hi[1]).map(move |j| {
            let row = nx * (j + ny * k);
            row + lo[0]..row + hi[0]
        })
    })
}

/// Reads and classifies this rank's share of `scene` over the ranks of
/// `comm`, and prepares `renderer` with it. Collective.
///
/// Memory: the held voxels are read once, turned into densities in place
/// ([`tvr_volume::Volume::quantise`]: one byte a voxel for 8-bit data, two
/// for 16-bit) and handed to the renderer, which keeps them as it samples
/// them; the statistics (range, histogram) are taken from them on all
/// cores, without a copy.
pub fn prepare(
    scene: &Scene,
    comm: &dyn Comm,
    renderer: &mut dyn RegionRenderer,
) -> Result<RankData> {
    let header = scene.read_header()?;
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
    // On a mirrored axis (`flipped`, a mirrored file's left–right axis),
    // held range [a, b) of the mirrored volume is [n − b, n − a) of the file.
    let mirror = scene.mirror();
    let (mut flo, mut fhi) = (hlo, hhi);
    for a in (0..3).filter(|&a| mirror[a]) {
        (flo[a], fhi[a]) = (full_dims[a] - hhi[a], full_dims[a] - hlo[a]);
    }
    // Borrowed for a whole volume in memory: copied once, below, into the
    // densities the renderer keeps.
    let mut held = scene.voxels(flo, fhi)?;
    for a in (0..3).filter(|&a| mirror[a]) {
        held.to_mut().flip(a);
    }
    held.check_finite()?; // a NaN or infinite voxel is an error naming the file
    let dims = held.dims;
    // Owned voxels, in the held box's own indices.
    let (olo, ohi) = layout.owned(rank);
    let owned: VoxelBox = (
        std::array::from_fn(|a| olo[a].max(hlo[a]) - hlo[a]),
        std::array::from_fn(|a| ohi[a].max(hlo[a]) - hlo[a]),
    );
    let owned_rows: Vec<_> = rows(dims, owned).collect();
    let range = match (scene.range, &held.samples) {
        (Some(r), _) => r,
        (None, Samples::U8(_)) => (0.0, 255.0),
        (None, s) => {
            let (lo, hi) = s.min_max_in(&owned_rows);
            all_min_max(comm, lo, hi)
        }
    };
    let voxels = held.into_owned().quantise(range)?;
    let mut histogram = voxels.histogram(&owned_rows);
    all_sum(comm, &mut histogram);
    let transfer = scene.transfer_function(|| histogram.clone())?;
    let held = Held {
        dims,
        origin: hlo,
        global: full_dims,
        range,
    };
    renderer.prepare(&held, voxels)?;
    Ok(RankData {
        layout,
        held,
        size,
        transfer,
        slices: scene.slice_count(full_dims),
        histogram,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_of_a_box_cover_exactly_its_voxels() {
        let dims = [5, 4, 3];
        let b = ([1, 1, 0], [4, 3, 2]);
        let got: Vec<usize> = rows(dims, b).flatten().collect();
        let mut want = Vec::new();
        for k in 0..2 {
            for j in 1..3 {
                for i in 1..4 {
                    want.push(i + 5 * (j + 4 * k));
                }
            }
        }
        assert_eq!(got, want);
    }
}
