//! What both passes share over one region: the classified curves, the
//! empty bricks and their world boxes, the termination thresholds, the
//! ownership test in voxel units, the kernels' views of it all, and the
//! helpers of the passes' parallel loops.

use crate::classify::Classifier;
use crate::field::{Bricks, Field};
use crate::kernels::{Backend, Curves, LightRow, Volume};
use crate::options::{Options, Simd, EYE_EPSILON, LIGHT_EPSILON};
use crate::spans::{occupied_boxes, row_spans, RowSpans};
use crate::{Region, Shading};
use std::sync::atomic::AtomicU64;
use tvr_frame::screen::tight_bounds_of;
use tvr_scene::DVec3;
use tvr_slicing::{box_slice_polygon, Plan};

/// The smallest range `[a, z]` holding both (`None`: an empty range).
pub(crate) fn hull(p: Option<(usize, usize)>, q: Option<(usize, usize)>) -> Option<(usize, usize)> {
    match (p, q) {
        (Some(p), Some(q)) => Some((p.0.min(q.0), p.1.max(q.1))),
        (p, q) => p.or(q),
    }
}

/// Everything the passes share.
pub(crate) struct Ctx<'a> {
    pub(crate) plan: &'a Plan,
    pub(crate) field: Field<'a>,
    pub(crate) cls: Classifier,
    pub(crate) region: &'a Region,
    pub(crate) shading: Shading,
    pub(crate) samples: AtomicU64,
    /// Per brick: is every density in it of zero opacity?
    pub(crate) empty: Option<Vec<bool>>,
    /// Eye pixels stop at this alpha (above 1: never).
    pub(crate) eye_stop: f64,
    /// Light texels stop below this transmittance (0: never).
    pub(crate) light_stop: f64,
    /// World boxes of the non-empty bricks (with `empty`).
    pub(crate) boxes: Vec<(DVec3, DVec3)>,
    /// Per light-texel row and slice, the texels to visit (with `empty`).
    pub(crate) light_spans: Option<RowSpans>,
    /// World to voxel index: `x = p·scale + offset` (`= u·n − ½`).
    pub(crate) scale: DVec3,
    pub(crate) offset: DVec3,
    /// The region's owned voxel-index box, `[vlo, vhi)` (closed where
    /// `hi_closed`): the ownership test of [`Region::owns`] in voxel units,
    /// one expression for every rank.
    pub(crate) vlo: [f64; 3],
    pub(crate) vhi: [f64; 3],
    /// The kernels and their tables, when they run.
    pub(crate) kern: Option<Kern>,
}

/// The kernels that run, their curve tables and brick flags.
pub(crate) struct Kern {
    pub(crate) backend: Backend,
    pub(crate) curves: Curves,
    /// Per brick, 1 if of zero opacity (empty when not skipping).
    pub(crate) empty: Vec<i32>,
}

impl<'a> Ctx<'a> {
    /// The context without its light spans: [`Self::with_light_spans`]
    /// adds them, or a caller computes them ([`Self::light_row_spans`])
    /// beside other work (they took a serial 1.3–2 ms of each frame).
    pub(crate) fn new(
        plan: &'a Plan,
        field: Field<'a>,
        tf: &tvr_transfer::TransferFunction,
        region: &'a Region,
        shading: Shading,
        opts: Options,
    ) -> Ctx<'a> {
        let cls = Classifier::new(tf);
        let empty = match (opts.skip_empty, field.minmax) {
            (true, Some(m)) => Some(
                m.range
                    .iter()
                    .map(|&(lo, hi)| cls.transparent(lo as f64, hi as f64))
                    .collect::<Vec<bool>>(),
            ),
            _ => None,
        };
        let gain = (shading.ambient + shading.diffuse).max(1.0);
        let (eye_stop, light_stop) = if opts.terminate {
            let light = if shading.scattering > 0.0 || shading.diffuse <= 0.0 {
                0.0
            } else {
                LIGHT_EPSILON / shading.diffuse.max(1.0)
            };
            (1.0 - EYE_EPSILON / gain, light)
        } else {
            (2.0, 0.0)
        };
        let boxes = match &empty {
            Some(e) => occupied_boxes(&field, e, plan.size),
            None => Vec::new(),
        };
        let kern = (opts.simd.available() > Simd::Scalar && field.bricks.is_some()).then(|| Kern {
            backend: Backend::new(opts.simd),
            curves: Curves::new(&cls.fine()),
            empty: empty
                .as_ref()
                .map(|e| e.iter().map(|&b| b as i32).collect())
                .unwrap_or_default(),
        });
        let n = DVec3::new(
            field.global[0] as f64,
            field.global[1] as f64,
            field.global[2] as f64,
        );
        Ctx {
            plan,
            field,
            cls,
            region,
            shading,
            samples: AtomicU64::new(0),
            empty,
            eye_stop,
            light_stop,
            boxes,
            light_spans: None,
            scale: n / plan.size,
            offset: 0.5 * n - DVec3::splat(0.5),
            vlo: std::array::from_fn(|a| region.lo[a] * n[a] - 0.5),
            vhi: std::array::from_fn(|a| region.hi[a] * n[a] - 0.5),
            kern,
        }
    }

    /// The kernels' sampler on this context's field, where they run.
    pub(crate) fn volume(&self) -> Option<(&Kern, Volume<'_>)> {
        let kern = self.kern.as_ref()?;
        let vol = Volume::new(
            self.field.brick_views(),
            self.field.dims,
            self.field.origin,
            &kern.empty,
            self.vlo,
            self.vhi,
            self.region.hi_closed,
        )?;
        Some((kern, vol))
    }

    /// The light kernels' view of this context (texels step by `step`).
    pub(crate) fn light_kernel(&self, step: DVec3, exponent: f64) -> Option<(&Kern, LightRow<'_>)> {
        let (kern, vol) = self.volume()?;
        let k = LightRow {
            vol,
            step,
            exponent: exponent as f32,
            stop: self.light_stop as f32,
        };
        Some((kern, k))
    }

    /// Does the region own the sample at voxel index `v`?
    #[inline(always)]
    pub(crate) fn owns_voxel(&self, v: DVec3) -> bool {
        (0..3).all(|a| {
            v[a] >= self.vlo[a]
                && (v[a] < self.vhi[a] || (self.region.hi_closed[a] && v[a] <= self.vhi[a]))
        })
    }

    /// Density at voxel index `v`, or `None` in a brick of zero opacity.
    #[inline(always)]
    pub(crate) fn density_voxel(&self, v: DVec3) -> Option<f64> {
        let x = [v.x, v.y, v.z];
        if let (Some(empty), Some(b)) = (&self.empty, self.field.brick_of(x)) {
            if empty[b] {
                return None;
            }
        }
        Some(self.field.sample_voxel(x))
    }

    /// The context with its light spans.
    pub(crate) fn with_light_spans(mut self) -> Ctx<'a> {
        self.light_spans = self.light_row_spans();
        self
    }

    /// Per light-texel row and slice, the texels to visit (with empty-space
    /// skipping).
    pub(crate) fn light_row_spans(&self) -> Option<RowSpans> {
        self.empty.as_ref()?;
        let (plan, r) = (self.plan, self.plan.light.res);
        Some(row_spans(plan, r, r, &self.boxes, |corners| {
            let b = tight_bounds_of(corners.iter().map(|&p| plan.light.coords(p)), r, r);
            b.map_or((1, 0, 1, 0), |b| (b.x0, b.x1, b.y0, b.y1))
        }))
    }

    pub(crate) fn polygon(&self, c: f64) -> Vec<DVec3> {
        let (lo, hi) = self.region.world_box(self.plan.size);
        box_slice_polygon(lo, hi, self.plan.h, c)
    }
}

/// The bricked copy the kernels sample, where they run on a field
/// without one (a caller's own field; `CpuRenderer` prepares one).
pub(crate) fn own_bricks(field: &Field<'_>, opts: Options) -> Option<Bricks> {
    (field.bricks.is_none() && opts.simd.available() > Simd::Scalar)
        .then(|| Bricks::new(field, None))
}

/// Runs `f` on a thread of the rayon pool (at once if this is one). A
/// pass forks and joins once or twice per slice or block; from a thread
/// outside the pool each join would put this thread to sleep and wake it
/// again, which measured 25–30 % of a frame.
pub(crate) fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// Rows per parallel task at most: sixteen tasks per thread, so a slice
/// costs one fork-join of a few dozen tasks (few enough to be cheap,
/// enough to balance rows of unequal cost) rather than one per row. The
/// row iterators take it as their *largest* piece (`with_max_len`), so
/// they split into such tasks up front: as a smallest piece, rayon split
/// on demand, and a thread that ran out of work often found none to
/// steal while the other finished a large piece (7–9 % of the two
/// threads' time in the block loop went idle).
pub(crate) fn rows_per_task(rows: usize) -> usize {
    rows.div_ceil(16 * rayon::current_num_threads()).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spans leave out no sample the passes would take: every pixel's
    /// and every light texel's sample that the region owns in a brick of
    /// non-zero opacity lies within its row's span for its slice, on
    /// random scenes of blobs in empty space (computed here as the scalar
    /// loops compute them, for every pixel, texel and slice). And the spans
    /// leave out much of the rest, so the check is not vacuous.
    #[test]
    fn spans_hold_every_sample_outside_empty_bricks() {
        use crate::MinMax;
        use tvr_scene::Camera;
        use tvr_transfer::{Curve, TransferFunction};
        use tvr_volume::Densities;
        let mut next = crate::uniforms();
        // Whether the passes take the sample at voxel index `v`, and
        // whether a span holds column `x`.
        let takes = |ctx: &Ctx<'_>, v: DVec3| ctx.owns_voxel(v) && ctx.density_voxel(v).is_some();
        let within =
            |span: Option<(usize, usize)>, x: usize| span.is_some_and(|(a, z)| a <= x && x <= z);
        let (mut taken, mut visited, mut all) = (0u64, 0u64, 0u64);
        for case in 0..10 {
            let dims = [
                10 + (next() * 20.0) as usize,
                12,
                9 + (next() * 16.0) as usize,
            ];
            let blobs: Vec<([f64; 3], f64)> = (0..2)
                .map(|_| ([next(), next(), next()], 0.12 + 0.2 * next()))
                .collect();
            let data = (0..dims[0] * dims[1] * dims[2])
                .map(|i| {
                    let u = [i % dims[0], i / dims[0] % dims[1], i / (dims[0] * dims[1])]
                        .iter()
                        .zip(dims)
                        .map(|(&v, n)| (v as f64 + 0.5) / n as f64)
                        .collect::<Vec<_>>();
                    let d = blobs
                        .iter()
                        .map(|(c, r)| {
                            let r2: f64 = (0..3).map(|a| (u[a] - c[a]).powi(2)).sum();
                            1.0 - r2.sqrt() / r
                        })
                        .fold(0.0f64, f64::max);
                    d as f32
                })
                .collect();
            let vol = Densities { dims, data };
            let t0 = 0.05 + 0.2 * next();
            let ramp = |y: f64| Curve::new(vec![(t0, 0.0), (t0 + 0.2, y)]).unwrap();
            let tf = TransferFunction {
                curves: [ramp(1.0), ramp(0.7), ramp(0.4), ramp(0.9)],
            };
            let camera = Camera {
                azimuth: 360.0 * next(),
                elevation: 120.0 * next() - 60.0,
                width: 30 + (next() * 20.0) as usize,
                height: 24 + (next() * 20.0) as usize,
                ..Camera::default()
            };
            let l = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
            let slices = 20 + (next() * 60.0) as usize;
            let res = 16 + (next() * 24.0) as usize;
            let plan = Plan::new(&camera, l, [1.0, 0.9, 0.8], dims, slices, res);
            let minmax = MinMax::new(&Field::whole(&vol));
            let field = Field::whole(&vol).with_minmax(&minmax);
            let shading = Shading {
                ambient: 0.0,
                diffuse: 1.0,
                scattering: 0.0,
            };
            let region = Region::whole();
            let ctx = Ctx::new(&plan, field, &tf, &region, shading, Options::default())
                .with_light_spans();
            let eye = ctx.eye_spans().expect("spans come with skipping");
            let eye_h = plan.eye.dot(plan.h);
            let (w, h) = (camera.width, camera.height);
            for k in 0..slices {
                let c = plan.plane(k);
                for y in 0..h {
                    let span = eye.get(y, k);
                    visited += span.map_or(0, |(a, z)| (z + 1 - a) as u64);
                    all += w as u64;
                    let (d0, dx) = plan.camera.row_rays(&plan.basis, y);
                    for x in 0..w {
                        let dir = d0 + x as f64 * dx;
                        let t = (c - eye_h) / dir.dot(plan.h);
                        if !(t > 0.0 && t < f64::INFINITY) {
                            continue;
                        }
                        if takes(&ctx, (plan.eye + t * dir) * ctx.scale + ctx.offset) {
                            taken += 1;
                            let inside = within(span, x);
                            assert!(inside, "case {case}: pixel ({x}, {y}) of slice {k}");
                        }
                    }
                }
                let g = ctx.light_geometry(k, c, &ctx.polygon(c));
                for j in 0..res {
                    let span = ctx.light_span(&g, j);
                    visited += span.map_or(0, |(a, z)| (z + 1 - a) as u64);
                    all += res as u64;
                    let base = g.origin + j as f64 * g.step_j;
                    for i in 0..res {
                        if takes(&ctx, base + i as f64 * g.step_i) {
                            taken += 1;
                            let inside = within(span, i);
                            assert!(inside, "case {case}: texel ({i}, {j}) of slice {k}");
                        }
                    }
                }
            }
        }
        assert!(taken > 10_000, "only {taken} samples checked");
        assert!(
            (visited as f64) < 0.5 * all as f64,
            "the spans visit {visited} of {all} pixels and texels"
        );
    }
}
