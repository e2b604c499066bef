//! The geometry of splitting a frame over ranks (`docs/design.md`,
//! "Distribution"): the brick grid of `objdiv`, the cut of the slices into
//! balanced slabs for `halfvecdiv`, and the orders in which bricks meet the
//! light and the eye.

use tvr_scene::DVec3;

/// The cut of an axis of `n` voxels into `p` parts: `a_b = ⌊b·n/p⌋`.
pub fn cut(b: usize, n: usize, p: usize) -> usize {
    b * n / p
}

/// The brick grid for `ranks` ranks over `dims` voxels of physical size
/// `size`: the prime factors of `ranks`, largest first, each to the axis
/// with the largest physical extent per brick (ties to the lowest axis).
pub fn brick_grid(ranks: usize, size: [f64; 3]) -> [usize; 3] {
    let mut grid = [1usize; 3];
    let mut factors = Vec::new();
    let (mut n, mut f) = (ranks.max(1), 2);
    while n > 1 {
        while n % f == 0 {
            factors.push(f);
            n /= f;
        }
        f += 1;
    }
    factors.sort_unstable_by(|a, b| b.cmp(a));
    for f in factors {
        let mut best = 0;
        for a in 1..3 {
            if size[a] / grid[a] as f64 > size[best] / grid[best] as f64 {
                best = a;
            }
        }
        grid[best] *= f;
    }
    grid
}

/// One rank's brick of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Brick {
    /// Its cell in the grid.
    pub cell: [usize; 3],
    /// The grid.
    pub grid: [usize; 3],
    /// Voxels of the whole volume.
    pub dims: [usize; 3],
}

impl Brick {
    /// The brick of `rank` (cells numbered x fastest).
    pub fn of_rank(rank: usize, grid: [usize; 3], dims: [usize; 3]) -> Brick {
        let cell = [
            rank % grid[0],
            (rank / grid[0]) % grid[1],
            rank / (grid[0] * grid[1]),
        ];
        Brick { cell, grid, dims }
    }

    /// The voxels it owns, `[a_b, a_{b+1})` per axis.
    pub fn owned_voxels(&self) -> ([usize; 3], [usize; 3]) {
        let lo = std::array::from_fn(|a| cut(self.cell[a], self.dims[a], self.grid[a]));
        let hi = std::array::from_fn(|a| cut(self.cell[a] + 1, self.dims[a], self.grid[a]));
        (lo, hi)
    }

    /// The voxels it holds for interpolation, `a_b − 1 … a_{b+1}` clamped,
    /// as `[lo, hi)`.
    pub fn held_voxels(&self) -> ([usize; 3], [usize; 3]) {
        let (lo, hi) = self.owned_voxels();
        (
            lo.map(|v| v.saturating_sub(1)),
            std::array::from_fn(|a| (hi[a] + 1).min(self.dims[a])),
        )
    }

    /// The texture coordinates it owns: `u ∈ [a_b/n, a_{b+1}/n)`, closed at
    /// 1 for the last brick along an axis.
    pub fn owned_u(&self) -> ([f64; 3], [f64; 3], [bool; 3]) {
        let (lo, hi) = self.owned_voxels();
        (
            std::array::from_fn(|a| lo[a] as f64 / self.dims[a] as f64),
            std::array::from_fn(|a| hi[a] as f64 / self.dims[a] as f64),
            std::array::from_fn(|a| self.cell[a] + 1 == self.grid[a]),
        )
    }
}

/// The ranks of a brick grid in the order the light meets them, front
/// first: along each axis the cells nearer the light come first (the light
/// travels along `−l`), ordered lexicographically, which respects every
/// light ray's order through a grid.
pub fn light_order(grid: [usize; 3], l: DVec3) -> Vec<usize> {
    let mut ranks: Vec<usize> = (0..grid.iter().product()).collect();
    let key = |r: usize| {
        let c = Brick::of_rank(r, grid, [1; 3]).cell;
        std::array::from_fn::<isize, 3, _>(|a| {
            // Toward the light is +l: the cell with the largest index along
            // an axis with l_a > 0 comes first.
            if l[a] > 0.0 {
                -(c[a] as isize)
            } else {
                c[a] as isize
            }
        })
    };
    ranks.sort_by_key(|&r| {
        let k = key(r);
        (k[2], k[1], k[0])
    });
    ranks
}

/// The ranks of a brick grid in the order the eye sees them, front first.
/// Along each axis the slab of cells holding the eye's coordinate comes
/// first and the others follow by distance from it; the product of these
/// three orders is a visibility order for a point viewer, and a sort by the
/// sum of the per-axis positions is one of its linear extensions.
pub fn eye_order(grid: [usize; 3], dims: [usize; 3], size: DVec3, eye: DVec3) -> Vec<usize> {
    // The eye's continuous cell coordinate along each axis.
    let pos: [f64; 3] = std::array::from_fn(|a| {
        let u = eye[a] / size[a] + 0.5; // texture coordinate of the eye
        let x = u * dims[a] as f64;
        // The cell whose voxel range holds x (cells are cut at ⌊b·n/p⌋).
        let mut c = 0.0;
        for b in 0..grid[a] {
            let (lo, hi) = (
                cut(b, dims[a], grid[a]) as f64,
                cut(b + 1, dims[a], grid[a]) as f64,
            );
            if x >= hi {
                c = b as f64 + 1.0;
            } else if x >= lo {
                c = b as f64 + (x - lo) / (hi - lo);
            }
        }
        c
    });
    let rank_key = |r: usize| -> f64 {
        let cell = Brick::of_rank(r, grid, dims).cell;
        (0..3)
            .map(|a| {
                // Distance of the cell from the eye's slab, in cells: 0 for
                // the cell holding the eye coordinate.
                let mid = cell[a] as f64 + 0.5;
                ((mid - pos[a]).abs() - 0.5).max(0.0).ceil()
            })
            .sum()
    };
    let mut ranks: Vec<usize> = (0..grid.iter().product()).collect();
    ranks.sort_by(|&a, &b| rank_key(a).total_cmp(&rank_key(b)).then(a.cmp(&b)));
    ranks
}

/// Contiguous ranges `[k0, k1)` of `weights.len()` slices for `parts`
/// ranks, each holding about the same total weight (the work of its slices).
pub fn balanced_ranges(weights: &[f64], parts: usize) -> Vec<(usize, usize)> {
    let n = weights.len();
    let total: f64 = weights.iter().sum();
    let mut out = Vec::with_capacity(parts);
    let (mut k, mut acc) = (0usize, 0.0f64);
    for p in 0..parts {
        let start = k;
        let goal = total * (p + 1) as f64 / parts as f64;
        // Leave at least one slice for each later part where possible.
        let limit = n.saturating_sub(parts - p - 1);
        while k < limit && (p + 1 == parts || acc + 0.5 * weights[k] <= goal) {
            acc += weights[k];
            k += 1;
        }
        out.push((start, k));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_factors_go_to_the_longest_axis() {
        assert_eq!(brick_grid(1, [1.0, 1.0, 1.0]), [1, 1, 1]);
        assert_eq!(brick_grid(2, [1.0, 1.0, 0.5]), [2, 1, 1]);
        assert_eq!(brick_grid(4, [1.0, 1.0, 0.5]), [2, 2, 1]);
        assert_eq!(brick_grid(3, [0.5, 1.0, 0.9]), [1, 3, 1]);
        assert_eq!(brick_grid(8, [1.0; 3]), [2, 2, 2]);
    }

    #[test]
    fn bricks_tile_the_volume_and_hold_ghosts() {
        let grid = [2, 1, 3];
        let dims = [11, 4, 10];
        let mut owned = vec![0u8; 11 * 4 * 10];
        for r in 0..6 {
            let b = Brick::of_rank(r, grid, dims);
            let (lo, hi) = b.owned_voxels();
            for k in lo[2]..hi[2] {
                for j in lo[1]..hi[1] {
                    for i in lo[0]..hi[0] {
                        owned[i + 11 * (j + 4 * k)] += 1;
                    }
                }
            }
            let (hlo, hhi) = b.held_voxels();
            for a in 0..3 {
                assert_eq!(hlo[a], lo[a].saturating_sub(1));
                assert_eq!(hhi[a], (hi[a] + 1).min(dims[a]));
            }
        }
        assert!(owned.iter().all(|&c| c == 1));
    }

    #[test]
    fn light_order_puts_cells_nearer_the_light_first() {
        let o = light_order([2, 1, 1], DVec3::new(1.0, 0.2, 0.1));
        assert_eq!(o, vec![1, 0]);
        let o = light_order([1, 1, 3], DVec3::new(0.0, 0.0, -1.0));
        assert_eq!(o, vec![0, 1, 2]);
    }

    #[test]
    fn eye_order_puts_the_eye_slab_first() {
        // Eye far along +z: the z = 1 layer first.
        let o = eye_order([1, 1, 2], [4, 4, 4], DVec3::ONE, DVec3::new(0.0, 0.0, 3.0));
        assert_eq!(o, vec![1, 0]);
        // Eye above cell x = 0 looking down y: x = 0 cells before x = 1 at equal y.
        let o = eye_order([2, 2, 1], [4, 4, 4], DVec3::ONE, DVec3::new(-0.3, 3.0, 0.0));
        assert_eq!(o[0], 2); // cell (0, 1)
        assert_eq!(o[3], 1); // cell (1, 0)
    }

    #[test]
    fn ranges_balance_and_cover() {
        let w = vec![1.0; 10];
        assert_eq!(balanced_ranges(&w, 3), vec![(0, 3), (3, 7), (7, 10)]);
        let w = [5.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        let r = balanced_ranges(&w, 2);
        assert_eq!(r, vec![(0, 1), (1, 6)]);
        assert_eq!(balanced_ranges(&[1.0, 1.0], 3).len(), 3);
    }
}
