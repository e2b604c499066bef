//! Which part of the volume and of the slices each rank renders: the whole
//! volume (one rank), a brick of the `objdiv` grid, or a slab of slices of
//! `halfvecdiv` balanced by work; and the light and eye orders of a frame.

use crate::bricks::{balanced_ranges, brick_grid, eye_order, light_order, Brick};
use crate::Region;
use tvr_scene::Decomposition;
use tvr_slicing::{box_slice_polygon, polygon_area, Plan};

/// How the ranks share a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// A grid of bricks, one per rank (`objdiv`).
    Bricks([usize; 3]),
    /// Contiguous slabs of slices, the whole volume on every rank
    /// (`halfvecdiv`).
    Slabs,
}

/// The decomposition of a volume over `ranks` ranks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// How.
    pub split: Split,
    /// Over how many ranks.
    pub ranks: usize,
    /// Voxels of the whole volume.
    pub dims: [usize; 3],
}

/// Bytes of whole volumes, at 4 bytes a voxel (float data's densities, the
/// most a rank holds a voxel before its renderer's own form), above which a
/// whole copy per rank is refused by `auto` (a quarter of this machine
/// kind's 24 GiB, shared by the ranks).
const AUTO_MEMORY_BUDGET: f64 = 6.0 * (1u64 << 30) as f64;

/// The decomposition `auto` picks, by this cost model: `halfvecdiv` costs a
/// whole volume per rank but keeps every slice's rows long and never
/// approximates shadows; `objdiv` costs `1/N` of it. So `objdiv` is taken
/// when `N` whole copies would not fit the memory budget, when the volume is
/// large (over 64 M voxels: each rank's bricks then stay in cache better and
/// reading is split), or from 8 ranks on (slabs then get too thin for the
/// per-slice overheads, as the seed found); `halfvecdiv` otherwise.
pub fn auto_decomposition(ranks: usize, dims: [usize; 3]) -> Decomposition {
    let voxels = dims.iter().map(|&d| d as f64).product::<f64>();
    if ranks >= 8 || voxels > 64e6 || 4.0 * voxels * ranks as f64 > AUTO_MEMORY_BUDGET {
        Decomposition::ObjDiv
    } else {
        Decomposition::HalfVecDiv
    }
}

impl Layout {
    /// The layout for `decomposition` (`auto` resolved by
    /// [`auto_decomposition`]) over `ranks` ranks.
    pub fn new(
        decomposition: Decomposition,
        ranks: usize,
        dims: [usize; 3],
        size: [f64; 3],
    ) -> Layout {
        let d = match decomposition {
            Decomposition::Auto => auto_decomposition(ranks, dims),
            d => d,
        };
        let split = match d {
            Decomposition::HalfVecDiv => Split::Slabs,
            _ => Split::Bricks(brick_grid(ranks, size)),
        };
        Layout { split, ranks, dims }
    }

    /// The voxels `rank` holds, `[lo, hi)`: its brick and ghost voxels, or
    /// the whole volume.
    pub fn held(&self, rank: usize) -> ([usize; 3], [usize; 3]) {
        match self.split {
            Split::Bricks(grid) => Brick::of_rank(rank, grid, self.dims).held_voxels(),
            Split::Slabs => ([0; 3], self.dims),
        }
    }

    /// The voxels `rank` owns (for the statistics every rank agrees on),
    /// `[lo, hi)`; with slabs, rank 0 owns them all.
    pub fn owned(&self, rank: usize) -> ([usize; 3], [usize; 3]) {
        match self.split {
            Split::Bricks(grid) => Brick::of_rank(rank, grid, self.dims).owned_voxels(),
            Split::Slabs if rank == 0 => ([0; 3], self.dims),
            Split::Slabs => ([0; 3], [0; 3]),
        }
    }

    /// This rank's region of a frame, and the ranks in light order and in
    /// eye order (front first).
    pub fn frame(&self, rank: usize, plan: &Plan) -> (Region, Vec<usize>, Vec<usize>) {
        match self.split {
            Split::Bricks(grid) => {
                let (lo, hi, hi_closed) = Brick::of_rank(rank, grid, self.dims).owned_u();
                let region = Region {
                    lo,
                    hi,
                    hi_closed,
                    slices: (0, usize::MAX),
                };
                (
                    region,
                    light_order(grid, plan.l),
                    eye_order(grid, self.dims, plan.size, plan.eye),
                )
            }
            Split::Slabs => {
                // Work of a slice: the area of its polygon (its pixels and
                // light texels grow with it).
                let half = 0.5 * plan.size;
                let weights: Vec<f64> = (0..plan.slices)
                    .map(|k| {
                        polygon_area(
                            &box_slice_polygon(-half, half, plan.h, plan.plane(k)),
                            plan.h,
                        )
                    })
                    .collect();
                let ranges = balanced_ranges(&weights, self.ranks);
                let region = Region {
                    slices: ranges[rank],
                    ..Region::whole()
                };
                // Slab 0 holds the slices nearest the light; the eye meets
                // them first when it composites front to back.
                let along: Vec<usize> = (0..self.ranks).collect();
                let eye = if plan.front_to_back {
                    along.clone()
                } else {
                    along.iter().rev().copied().collect()
                };
                (region, along, eye)
            }
        }
    }
}
