//! Where the slices can hold anything: from the bricks of non-zero opacity,
//! for every pixel (or light texel) the range of slices whose samples may
//! fall in such a brick, and from those, per row and slice, the columns to
//! visit. Conservative by construction: a skipped sample lies outside every
//! non-empty brick, so skipping it is exact.

use crate::field::{Field, BRICK};
use rayon::prelude::*;
use tvr_scene::DVec3;
use tvr_slicing::{box_corners, Plan};

/// Per row and slice, the columns `[x0, x1]` to visit (`x0 > x1`: none),
/// kept for cells of `CELL × CELL` pixels (or texels): a frame's serial
/// part otherwise, and at most one pixel more on each side.
#[derive(Debug, Clone)]
pub struct RowSpans {
    slices: usize,
    /// Columns of the full grid.
    width: usize,
    x0: Vec<u32>,
    x1: Vec<u32>,
}

/// Pixels per cell side of [`RowSpans`].
const CELL: usize = 2;

impl RowSpans {
    /// The columns of row `y` that slice `k` may touch.
    #[inline]
    pub fn get(&self, y: usize, k: usize) -> Option<(usize, usize)> {
        let i = (y / CELL) * self.slices + k;
        let (a, b) = (self.x0[i] as usize, self.x1[i] as usize);
        (a <= b).then(|| (a * CELL, (b * CELL + CELL - 1).min(self.width - 1)))
    }
}

/// World boxes of the non-empty bricks (`empty[b]` false), each grown by a
/// hair so rounding never loses a sample on a face.
pub fn occupied_boxes(field: &Field<'_>, empty: &[bool], size: DVec3) -> Vec<(DVec3, DVec3)> {
    let Some(m) = field.minmax else {
        return Vec::new();
    };
    let n = field.global;
    let mut out = Vec::new();
    for bz in 0..m.bricks[2] {
        for by in 0..m.bricks[1] {
            for bx in 0..m.bricks[0] {
                if empty[bx + m.bricks[0] * (by + m.bricks[1] * bz)] {
                    continue;
                }
                // Samples whose lower neighbour is voxel i ∈ [B·b, B·b + B)
                // lie at voxel index x ∈ [B·b, B·b + B); the first and last
                // bricks also take the clamped half voxel at the faces.
                let span = |b: usize, a: usize| {
                    let first = m.origin[a] + b * BRICK;
                    let lo = if first == 0 { -0.5 } else { first as f64 };
                    let hi = ((first + BRICK) as f64).min(n[a] as f64 - 0.5);
                    let to_world = |x: f64| ((x + 0.5) / n[a] as f64 - 0.5) * size[a];
                    let eps = 1e-9 * size[a];
                    (to_world(lo) - eps, to_world(hi) + eps)
                };
                let (x, y, z) = (span(bx, 0), span(by, 1), span(bz, 2));
                out.push((DVec3::new(x.0, y.0, z.0), DVec3::new(x.1, y.1, z.1)));
            }
        }
    }
    out
}

/// The slices whose planes `c_k = c_max − (k + ½)Δ` cross `[c_lo, c_hi]`,
/// with a millionth of a slice to spare for rounding (the boxes are grown
/// by a hair already; a whole slice on each side cost 3 % more visits of
/// empty bricks on the CT head).
fn slice_range(plan: &Plan, c_lo: f64, c_hi: f64) -> Option<(usize, usize)> {
    let n = plan.slices as f64;
    let k_lo = ((plan.c_max - c_hi) / plan.spacing - 0.5 - 1e-6).ceil();
    let k_hi = ((plan.c_max - c_lo) / plan.spacing - 0.5 + 1e-6).floor();
    if k_hi < k_lo {
        return None;
    }
    if k_hi < 0.0 || k_lo > n - 1.0 {
        return None;
    }
    Some((k_lo.max(0.0) as usize, k_hi.min(n - 1.0) as usize))
}

/// Row spans over a `w × h` grid of pixels (or texels): `cells` maps each
/// box (its corners) to the pixels `(x0, x1, y0, y1)` it may cover
/// (inclusive, `x0 > x1` for none), whose cells get marked with the slices
/// the box spans.
pub fn row_spans(
    plan: &Plan,
    w: usize,
    h: usize,
    boxes: &[(DVec3, DVec3)],
    cells: impl Fn(&[DVec3; 8]) -> (usize, usize, usize, usize) + Sync,
) -> RowSpans {
    let ns = plan.slices;
    let width = w;
    let (w, h) = (w.div_ceil(CELL), h.div_ceil(CELL));
    // Each box's slices and cells, then per cell the union of the slice
    // ranges of the boxes over it, as one interval; in bands of rows, one
    // task each (a frame's serial part otherwise).
    let marks: Vec<(u32, u32, [usize; 4])> = boxes
        .par_iter()
        .filter_map(|&(a, b)| {
            let corners = box_corners(a, b);
            let proj = corners.map(|p| p.dot(plan.h));
            let c_lo = proj.iter().cloned().fold(f64::INFINITY, f64::min);
            let c_hi = proj.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let (k0, k1) = slice_range(plan, c_lo, c_hi)?;
            let (x0, x1, y0, y1) = cells(&corners);
            (x0 <= x1 && y0 <= y1).then_some((
                k0 as u32,
                k1 as u32,
                [x0 / CELL, x1 / CELL, y0 / CELL, y1 / CELL],
            ))
        })
        .collect();
    let band = h.div_ceil(4 * rayon::current_num_threads()).max(1);
    let mut x0 = vec![1u32; h * ns];
    let mut x1 = vec![0u32; h * ns];
    x0.par_chunks_mut(band * ns)
        .zip(x1.par_chunks_mut(band * ns))
        .enumerate()
        .for_each(|(bi, (x0, x1))| {
            let (ya, yb) = (bi * band, ((bi + 1) * band).min(h));
            let mut lo = vec![u32::MAX; w * (yb - ya)];
            let mut hi = vec![0u32; w * (yb - ya)];
            for &(k0, k1, [cx0, cx1, cy0, cy1]) in &marks {
                for y in cy0.max(ya)..=cy1.min(yb.saturating_sub(1)) {
                    let row = w * (y - ya);
                    for i in row + cx0..=row + cx1 {
                        lo[i] = lo[i].min(k0);
                        hi[i] = hi[i].max(k1);
                    }
                }
            }
            // Per row and slice, the first and last column whose interval
            // holds the slice: a sweep with "next unfilled slice"
            // pointers, so each row costs O(w + slices).
            let mut next: Vec<u32> = Vec::with_capacity(ns + 1);
            for y in ya..yb {
                for (dst, cols) in [(&mut *x0, false), (&mut *x1, true)] {
                    next.clear();
                    next.extend(0..=ns as u32);
                    let order: Box<dyn Iterator<Item = usize>> = if cols {
                        Box::new((0..w).rev())
                    } else {
                        Box::new(0..w)
                    };
                    for x in order {
                        let i = x + w * (y - ya);
                        if lo[i] > hi[i] {
                            continue;
                        }
                        let mut k = find(&mut next, lo[i] as usize);
                        while k <= hi[i] as usize {
                            dst[(y - ya) * ns + k] = x as u32;
                            next[k] = k as u32 + 1;
                            k = find(&mut next, k + 1);
                        }
                    }
                }
            }
        });
    RowSpans {
        slices: ns,
        width,
        x0,
        x1,
    }
}

/// The first unfilled slot at or after `k` (`next[k] == k` when unfilled),
/// with path halving.
fn find(next: &mut [u32], mut k: usize) -> usize {
    while next[k] as usize != k {
        let up = next[next[k] as usize];
        next[k] = up;
        k = up as usize;
    }
    k
}
