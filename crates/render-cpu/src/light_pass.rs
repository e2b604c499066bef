//! Pass 1 and the light updates of pass 2: `T_{k+1} = T_k·(1 − α'_light)`
//! over the texels each slice's polygon covers, a row at a time
//! ([`Ctx::light_row`]) or a block of slices per row visit
//! ([`Ctx::light_block`]), then the optional scattering blur.

use crate::context::{hull, on_worker, own_bricks, rows_per_task, Ctx};
use crate::field::Field;
use crate::kernels::{LightSlice, MAX_BLOCK};
use crate::light::{scatter_sigma, LightBuffer};
use crate::options::{Options, PassStats};
use crate::ring::Touched;
use crate::{Region, Shading};
use rayon::prelude::*;
use std::sync::atomic::Ordering;
use tvr_frame::screen::{bounds_of, Bounds};
use tvr_scene::DVec3;
use tvr_slicing::Plan;

impl<'a> Ctx<'a> {
    /// One row of the light pass, texels `x0..=x1`, sample of texel `i` at
    /// voxel index `base + i·step_i`; returns the samples evaluated.
    #[inline]
    pub(crate) fn light_row(
        &self,
        row: &mut [f32],
        x0: usize,
        x1: usize,
        base: DVec3,
        step_i: DVec3,
        exponent: f64,
    ) -> u64 {
        if let Some((kern, k)) = self.light_kernel(step_i, exponent) {
            // SAFETY: `light_kernel` built the sampler's view from this
            // context's field (`Volume::new` checked it).
            return unsafe { kern.backend.light_row(&k, &kern.curves, row, x0, x1, base) };
        }
        self.light_row_body(row, x0, x1, base, step_i, exponent)
    }

    /// `T_{k+1} = T_k·(1 − α'_light)` over the texels slice `k`'s polygon
    /// covers, then the scattering blur: in place, or (with `from`) from
    /// `T_k` in `from` into `light`, which holds `T_{k−1}` and so first
    /// takes `T_k` over the texels the previous update wrote (`touched`);
    /// with scattering, whose blur rewrites every texel, only the texels
    /// the update changes (its span in each row) take `T_k`, and the blur
    /// reads the others from `from`. The second form reads `T_k` while the
    /// eye pass draws with it.
    pub(crate) fn light_slice(
        &self,
        light: &mut LightBuffer,
        from: Option<(&LightBuffer, &mut Touched)>,
        k: usize,
        c: f64,
        poly: &[DVec3],
    ) {
        let r = self.plan.light.res;
        let g = self.light_geometry(k, c, poly);
        let (b, exponent) = (g.bounds, self.plan.light_exponent());
        let span = |j: usize| self.light_span(&g, j);
        let (origin, step_i, step_j) = (g.origin, g.step_i, g.step_j);
        // Row `j`'s update over its span `x0..=x1`, and over whatever span
        // it has.
        let update_span = |j: usize, row: &mut [f32], (x0, x1): (usize, usize)| {
            let base = origin + j as f64 * step_j;
            self.light_row(row, x0, x1, base, step_i, exponent)
        };
        let update = |j: usize, row: &mut [f32]| span(j).map_or(0, |s| update_span(j, row, s));
        let count: u64 = match from {
            None => {
                let Some(b) = b else {
                    return;
                };
                light.t[b.y0 * r..(b.y1 + 1) * r]
                    .par_chunks_mut(r)
                    .with_max_len(rows_per_task(b.y1 + 1 - b.y0))
                    .enumerate()
                    .map(|(dj, row)| update(b.y0 + dj, row))
                    .sum()
            }
            Some((src, _)) if self.shading.scattering > 0.0 => {
                // The blur rewrites every texel: only the texels the
                // update changes take T_k first; the blur reads the others
                // from `src` (the stale bookkeeping is all-texels here
                // anyway).
                let mut own = vec![None; r];
                let count = light
                    .t
                    .par_chunks_mut(r)
                    .zip(own.par_iter_mut())
                    .with_max_len(rows_per_task(r))
                    .enumerate()
                    .map(|(j, (row, own))| {
                        let Some((x0, x1)) = span(j) else {
                            return 0;
                        };
                        *own = Some((x0, x1));
                        row[x0..=x1].copy_from_slice(&src.t[j * r + x0..=j * r + x1]);
                        update_span(j, row, (x0, x1))
                    })
                    .sum();
                self.samples.fetch_add(count, Ordering::Relaxed);
                light.blur_over(self.scatter_sigma(), src, &own);
                return;
            }
            Some((src, touched)) => {
                let (mut y0, mut y1) = touched.rows;
                if let Some(b) = b {
                    (y0, y1) = (y0.min(b.y0), y1.max(b.y1));
                }
                if y0 > y1 {
                    return;
                }
                let count = light.t[y0 * r..(y1 + 1) * r]
                    .par_chunks_mut(r)
                    .zip(touched.cols[y0..=y1].par_iter_mut())
                    .with_max_len(rows_per_task(y1 + 1 - y0))
                    .enumerate()
                    .map(|(dj, (row, cols))| {
                        let j = y0 + dj;
                        let now = span(j);
                        let Some((a, z)) = hull(*cols, now) else {
                            return 0;
                        };
                        row[a..=z].copy_from_slice(&src.t[j * r + a..=j * r + z]);
                        *cols = now;
                        update(j, row)
                    })
                    .sum();
                touched.rows = b.map_or((1, 0), |b| (b.y0, b.y1));
                count
            }
        };
        self.samples.fetch_add(count, Ordering::Relaxed);
        if self.shading.scattering > 0.0 {
            light.blur(self.scatter_sigma());
        }
    }

    /// The scattering blur's width in texels.
    fn scatter_sigma(&self) -> f64 {
        scatter_sigma(
            self.shading.scattering,
            self.plan.spacing,
            self.plan.l_dot_h(),
            &self.plan.light,
        )
    }

    /// Where slice `k`'s light samples lie: the light sample of texel
    /// (i, j) is q + l·(c − q·h)/(l·h), linear in q and so in (i, j), at
    /// voxel index `origin + i·step_i + j·step_j`; and the texels its
    /// polygon covers.
    pub(crate) fn light_geometry(&self, k: usize, c: f64, poly: &[DVec3]) -> LightGeometry {
        let plan = self.plan;
        let frame = &plan.light;
        let r = frame.res;
        let lh = plan.l_dot_h();
        let along = |v: DVec3| v - plan.l * (v.dot(plan.h) / lh);
        let step = frame.texel_size();
        let q0 = frame.texel_centre(0, 0);
        LightGeometry {
            k,
            bounds: bounds_of(poly.iter().map(|&p| frame.coords(p)), r, r),
            origin: (along(q0) + plan.l * (c / lh)) * self.scale + self.offset,
            step_i: along(step * frame.e_x) * self.scale,
            step_j: along(step * frame.e_y) * self.scale,
        }
    }

    /// The texels of row `j` the light update of `g`'s slice visits.
    pub(crate) fn light_span(&self, g: &LightGeometry, j: usize) -> Option<(usize, usize)> {
        let b = g.bounds?;
        if j < b.y0 || j > b.y1 {
            return None;
        }
        let (x0, x1) = match &self.light_spans {
            None => (b.x0, b.x1),
            Some(s) => {
                let (a, z) = s.get(j, g.k)?;
                (a.max(b.x0), z.min(b.x1))
            }
        };
        (x0 <= x1).then_some((x0, x1))
    }

    /// Whether the light updates may run a block of slices per row visit:
    /// the vector kernels, and no blur between slices.
    pub(crate) fn light_blocks(&self) -> bool {
        self.volume().is_some() && self.shading.scattering == 0.0
    }

    /// The light updates of slices `ks` (at most [`MAX_BLOCK`], needs
    /// [`Self::light_blocks`]) in one visit of each row: from `T_k` in
    /// `src` into `outs` (`T_{k+1}`, …), over each row's texels the slices
    /// visit or where an output may differ from `T_k` (`stale[j]` for
    /// output `j`). Leaves in `stale` where each output now differs from
    /// the last, and returns where the slices changed the transmittance.
    /// (The stale texels are rewritten with the values they should hold;
    /// counting them as changed made every slot's stale region grow to all
    /// the texels any earlier slice had touched, rewritten by every block.)
    pub(crate) fn light_block(
        &self,
        ks: std::ops::Range<usize>,
        src: &LightBuffer,
        outs: &mut [LightBuffer],
        stale: &mut [&mut Touched],
    ) -> Touched {
        let r = src.res;
        let mut changed = Touched::none(r);
        let geos: Vec<LightGeometry> = ks
            .clone()
            .map(|k| {
                let c = self.plan.plane(k);
                self.light_geometry(k, c, &self.polygon(c))
            })
            .collect();
        let Some(g0) = geos.first() else {
            return changed;
        };
        // Every slice's texels step alike along a row.
        let Some((kern, kernel)) = self.light_kernel(g0.step_i, self.plan.light_exponent()) else {
            return changed;
        };
        // Rows to visit: the slices' (the rows they may change) and the
        // stale ones.
        let slice_rows = geos
            .iter()
            .filter_map(|g| g.bounds.map(|b| (b.y0, b.y1)))
            .map(Some)
            .reduce(hull)
            .flatten();
        let stale_rows = stale.iter().map(|st| Some(st.rows).filter(|r| r.0 <= r.1));
        let Some((y0, y1)) = std::iter::once(slice_rows)
            .chain(stale_rows)
            .reduce(hull)
            .flatten()
        else {
            return changed;
        };
        let stale_ref: Vec<&Touched> = stale.iter().map(|s| &**s).collect();
        let ptrs = RowsMut(outs.iter_mut().map(|o| o.t.as_mut_ptr()).collect());
        let ptrs = &ptrs;
        let count: u64 = changed.cols[y0..=y1]
            .par_iter_mut()
            .with_max_len(rows_per_task(y1 + 1 - y0))
            .enumerate()
            .map(|(dj, cols)| {
                let j = y0 + dj;
                let mut cover = None;
                let mut list = [LightSlice {
                    base: DVec3::ZERO,
                    x0: 1,
                    x1: 0,
                }; MAX_BLOCK];
                for (s, g) in geos.iter().enumerate() {
                    let span = self.light_span(g, j);
                    cover = hull(cover, span);
                    if let Some((x0, x1)) = span {
                        list[s] = LightSlice {
                            base: g.origin + j as f64 * g.step_j,
                            x0,
                            x1,
                        };
                    }
                }
                // Only the slices change the newest buffer; the stale
                // texels are written with the values it already has.
                *cols = cover;
                for st in &stale_ref {
                    if st.rows.0 <= j && j <= st.rows.1 {
                        cover = hull(cover, st.cols[j]);
                    }
                }
                let Some((a, z)) = cover else {
                    return 0;
                };
                let mut out_rows: [&mut [f32]; MAX_BLOCK] = Default::default();
                for (o, &p) in out_rows.iter_mut().zip(&ptrs.0) {
                    // SAFETY: each task holds rows of its own, and every
                    // output buffer has `r` rows of `r` texels.
                    *o = unsafe { std::slice::from_raw_parts_mut(p.add(j * r), r) };
                }
                let (src_row, outs) = (&src.t[j * r..(j + 1) * r], &mut out_rows[..geos.len()]);
                let list = &list[..geos.len()];
                // SAFETY: `light_kernel` built the sampler's view from this
                // context's field (`Volume::new` checked it); the block is
                // no longer than the kernel takes.
                unsafe {
                    kern.backend
                        .light_block(&kernel, &kern.curves, src_row, outs, a, z, list)
                }
            })
            .sum();
        self.samples.fetch_add(count, Ordering::Relaxed);
        changed.rows = slice_rows.unwrap_or((1, 0));
        // Each output but the last may differ from the last where the
        // slices changed it.
        let last = stale.len() - 1;
        for (i, st) in stale.iter_mut().enumerate() {
            **st = if i == last {
                Touched::none(r)
            } else {
                changed.clone()
            };
        }
        changed
    }
}

/// Slice `k`'s light samples (see [`Ctx::light_geometry`]).
pub(crate) struct LightGeometry {
    pub(crate) k: usize,
    pub(crate) bounds: Option<Bounds>,
    pub(crate) origin: DVec3,
    pub(crate) step_i: DVec3,
    pub(crate) step_j: DVec3,
}

/// The output buffers of a block of light updates, for tasks that each
/// write rows of their own.
struct RowsMut(Vec<*mut f32>);
// SAFETY: the pointers are only turned into slices of distinct rows.
unsafe impl Sync for RowsMut {}

/// Pass 1: the light transmittance of the region alone, starting from full
/// light, after all its slices.
pub fn light_pass(
    plan: &Plan,
    field: Field<'_>,
    tf: &tvr_transfer::TransferFunction,
    region: &Region,
    shading: Shading,
    opts: Options,
) -> (LightBuffer, PassStats) {
    on_worker(|| light_pass_on_worker(plan, field, tf, region, shading, opts))
}

fn light_pass_on_worker(
    plan: &Plan,
    field: Field<'_>,
    tf: &tvr_transfer::TransferFunction,
    region: &Region,
    shading: Shading,
    opts: Options,
) -> (LightBuffer, PassStats) {
    let own = own_bricks(&field, opts);
    let field = own.as_ref().map_or(field, |b| field.with_bricks(b));
    let ctx = Ctx::new(plan, field, tf, region, shading, opts).with_light_spans();
    let mut light = LightBuffer::ones(plan.light.res);
    for k in region.slice_range(plan.slices) {
        if tvr_frame::frame_cancelled() {
            break; // the frame is abandoned
        }
        let c = plan.plane(k);
        let poly = ctx.polygon(c);
        if !poly.is_empty() {
            ctx.light_slice(&mut light, None, k, c, &poly);
        }
    }
    let samples = ctx.samples.load(Ordering::Relaxed);
    (light, PassStats { samples })
}
