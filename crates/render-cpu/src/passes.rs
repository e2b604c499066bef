//! The production passes over one region: multi-threaded over rows, each
//! slice visiting only the pixels and light texels its polygon covers.

use crate::classify::Classifier;
use crate::field::{Bricks, Field};
use crate::kernels::{
    Backend, BlockSlice, Curves, EyeRow, LightRow, LightSlice, Pixels, Volume, MAX_BLOCK,
};
use crate::light::{scatter_sigma, LightBuffer};
use crate::spans::{occupied_boxes, row_spans, RowSpans};
use crate::{Region, Shading};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use tvr_composite::Framelet;
use tvr_frame::screen::{bounds_of, project, screen_rect, tight_bounds_of, Bounds, Projector};
use tvr_scene::DVec3;
use tvr_slicing::{box_slice_polygon, Plan};

/// Work the passes may skip. Skipping empty space is exact (a sample in a
/// brick whose densities all have zero opacity contributes nothing);
/// termination changes the picture by less than its thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Skip samples in bricks of zero opacity (needs a [`crate::MinMax`]
    /// in the field).
    pub skip_empty: bool,
    /// Stop eye pixels whose remaining transmittance times the brightest
    /// possible sample, `(1 − A)·(k_a + k_d)`, is below [`EYE_EPSILON`]
    /// (front-to-back order only), and light texels whose transmittance is
    /// below [`LIGHT_EPSILON`]/`k_d` (without scattering).
    pub terminate: bool,
    /// The widest vector kernels the passes may use, each only where the
    /// CPU has it (the same arithmetic; narrower only to compare them).
    pub simd: Simd,
}

/// Kernels of the row loops, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// The plain loops, in `f64` (also where a field is too large for the
    /// kernels' 32-bit indices).
    Scalar,
    /// The kernels in one `f32` lane of plain Rust (any CPU).
    Portable,
    /// The kernels in eight `f32` lanes (AVX2 + FMA).
    Avx2,
    /// The kernels in sixteen `f32` lanes (AVX-512 F).
    Avx512,
}

impl Simd {
    /// The widest of `self` that this CPU runs.
    pub fn available(self) -> Simd {
        match self {
            Simd::Scalar => Simd::Scalar,
            widest => Backend::new(widest).level(),
        }
    }

    /// Its name in `tvr bench`'s output (`kernels`): the instruction set
    /// and the lanes' type, `avx512-f32`, `avx2-f32`, `portable-f32` or
    /// `scalar-f64`.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Scalar => "scalar-f64",
            Simd::Portable => "portable-f32",
            Simd::Avx2 => "avx2-f32",
            Simd::Avx512 => "avx512-f32",
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            skip_empty: true,
            terminate: true,
            simd: Simd::Avx512,
        }
    }
}

impl Options {
    /// Every sample evaluated: the order of work of the scalar reference.
    pub const EXACT: Options = Options {
        skip_empty: false,
        terminate: false,
        simd: Simd::Avx512,
    };
}

// Where early termination stops, alike for every renderer.
pub use tvr_frame::{EYE_EPSILON, LIGHT_EPSILON};

// A pass's counters are the frame's own (samples, eye and light).
pub use tvr_frame::PassStats;

/// The smallest range `[a, z]` holding both (`None`: an empty range).
fn hull(p: Option<(usize, usize)>, q: Option<(usize, usize)>) -> Option<(usize, usize)> {
    match (p, q) {
        (Some(p), Some(q)) => Some((p.0.min(q.0), p.1.max(q.1))),
        (p, q) => p.or(q),
    }
}

/// Everything the passes share.
struct Ctx<'a> {
    plan: &'a Plan,
    field: Field<'a>,
    cls: Classifier,
    region: &'a Region,
    shading: Shading,
    samples: AtomicU64,
    /// Per brick: is every density in it of zero opacity?
    empty: Option<Vec<bool>>,
    /// Eye pixels stop at this alpha (above 1: never).
    eye_stop: f64,
    /// Light texels stop below this transmittance (0: never).
    light_stop: f64,
    /// World boxes of the non-empty bricks (with `empty`).
    boxes: Vec<(DVec3, DVec3)>,
    /// Per light-texel row and slice, the texels to visit (with `empty`).
    light_spans: Option<RowSpans>,
    /// World to voxel index: `x = p·scale + offset` (`= u·n − ½`).
    scale: DVec3,
    offset: DVec3,
    /// The region's owned voxel-index box, `[vlo, vhi)` (closed where
    /// `hi_closed`): the ownership test of [`Region::owns`] in voxel units,
    /// one expression for every rank.
    vlo: [f64; 3],
    vhi: [f64; 3],
    /// The kernels and their tables, when they run.
    kern: Option<Kern>,
}

/// The kernels that run, their curve tables and brick flags.
struct Kern {
    backend: Backend,
    curves: Curves,
    /// Per brick, 1 if of zero opacity (empty when not skipping).
    empty: Vec<i32>,
}

impl<'a> Ctx<'a> {
    /// The context without its light spans: [`Self::with_light_spans`]
    /// adds them, or a caller computes them ([`Self::light_row_spans`])
    /// beside other work (they took a serial 1.3–2 ms of each frame).
    fn new(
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

    /// One row of the light pass, texels `x0..=x1`, sample of texel `i` at
    /// voxel index `base + i·step_i`; returns the samples evaluated.
    #[inline]
    fn light_row(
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

    #[inline(always)]
    fn light_row_body(
        &self,
        row: &mut [f32],
        x0: usize,
        x1: usize,
        base: DVec3,
        step_i: DVec3,
        exponent: f64,
    ) -> u64 {
        let mut n = 0;
        for (i, t) in row.iter_mut().enumerate().take(x1 + 1).skip(x0) {
            if (*t as f64) < self.light_stop {
                continue;
            }
            let v = base + i as f64 * step_i;
            if !self.owns_voxel(v) {
                continue;
            }
            let Some(d) = self.density_voxel(v) else {
                continue;
            };
            n += 1;
            let a = self.cls.alpha(d);
            if a > 0.0 {
                // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ)
                *t = (*t as f64 * transmit(a, exponent)) as f32;
            }
        }
        n
    }

    /// A block of slices drawn into one row of the eye pass, in order:
    /// slice `j` is plane `list[j].0` over pixels `list[j].1..=list[j].2`
    /// of `px` (none where the first is larger), with light buffer
    /// `light(j)`. Returns the samples evaluated.
    fn eye_block<'l>(
        &self,
        px: &mut Pixels<'_>,
        ray: RayRow,
        list: &[(f64, usize, usize)],
        light: impl Fn(usize) -> &'l LightBuffer,
        eye_h: f64,
    ) -> u64 {
        if let Some((kern, e)) = self
            .eye_kernel(ray, eye_h)
            .filter(|_| list.len() <= MAX_BLOCK)
        {
            let mut slices = [BlockSlice {
                plane: 0.0,
                light: &[],
                x0: 1,
                x1: 0,
            }; MAX_BLOCK];
            for (j, &(c, x0, x1)) in list.iter().enumerate() {
                slices[j] = BlockSlice {
                    plane: c - eye_h,
                    light: &light(j).t,
                    x0,
                    x1,
                };
            }
            // SAFETY: `eye_kernel` built the sampler's view from this
            // context's field (`Volume::new` checked it); the block is no
            // longer than the kernel takes.
            return unsafe {
                kern.backend
                    .eye_block(&e, &kern.curves, px, &slices[..list.len()])
            };
        }
        list.iter()
            .enumerate()
            .filter(|(_, l)| l.1 <= l.2)
            .map(|(j, &(c, x0, x1))| self.eye_row_body(px, ray, x0, x1, c, eye_h, light(j)))
            .sum()
    }

    /// One row of the eye pass by the plain loops (`f64`), pixels
    /// `x0..=x1` of `px` (rays by `ray`), drawing slice plane `c` with
    /// light buffer `light`; returns the samples evaluated.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn eye_row_body(
        &self,
        px: &mut Pixels<'_>,
        ray: RayRow,
        x0: usize,
        x1: usize,
        c: f64,
        eye_h: f64,
        light: &LightBuffer,
    ) -> u64 {
        let plan = self.plan;
        let (ka, kd) = (self.shading.ambient, self.shading.diffuse);
        let mut n = 0;
        for xi in x0..=x1 {
            let dst_a = px.alpha[xi] as f64;
            if dst_a >= self.eye_stop {
                continue;
            }
            // The unnormalised ray D meets plane x·h = c at eye + t·D,
            // t = (c − eye·h)/(D·h).
            let dir = ray.d0 + (xi + ray.column) as f64 * ray.dx;
            let t = (c - eye_h) / dir.dot(plan.h);
            if !(t > 0.0 && t < f64::INFINITY) {
                continue;
            }
            let p = plan.eye + t * dir;
            let v = p * self.scale + self.offset;
            if !self.owns_voxel(v) {
                continue;
            }
            let Some(d) = self.density_voxel(v) else {
                continue;
            };
            n += 1;
            let col = self.cls.rgba(d);
            let a = col[3];
            if a <= 0.0 {
                continue;
            }
            // α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)
            let alpha = 1.0 - transmit(a, px.exps[xi] as f64);
            // Contribution α'·c·(k_a + k_d·T_k), composited with *over*.
            let wgt = alpha * (ka + kd * light.lookup(&plan.light, p));
            let tr = if plan.front_to_back {
                1.0 - dst_a
            } else {
                1.0 - alpha
            };
            let planes = [&mut px.red[xi], &mut px.green[xi], &mut px.blue[xi]];
            for (ch, dst) in planes.into_iter().enumerate() {
                let (src, d) = (wgt * col[ch], *dst as f64);
                *dst = if plan.front_to_back {
                    d + tr * src
                } else {
                    src + tr * d
                } as f32;
            }
            px.alpha[xi] = if plan.front_to_back {
                dst_a + tr * alpha
            } else {
                alpha + tr * dst_a
            } as f32;
        }
        n
    }

    /// The kernels' sampler on this context's field, where they run.
    fn volume(&self) -> Option<(&Kern, Volume<'_>)> {
        let kern = self.kern.as_ref()?;
        let (bricked, bricked16, inv_levels) = self.field.brick_views();
        let vol = Volume::new(
            bricked,
            bricked16,
            inv_levels,
            self.field.dims,
            self.field.origin,
            &kern.empty,
            self.vlo,
            self.vhi,
            self.region.hi_closed,
        )?;
        Some((kern, vol))
    }

    /// The eye kernel's view of this context for one row.
    fn eye_kernel(&self, ray: RayRow, _eye_h: f64) -> Option<(&Kern, EyeRow<'_>)> {
        let plan = self.plan;
        if !(1..=4096).contains(&plan.light.res) {
            return None;
        }
        let (kern, vol) = self.volume()?;
        let e = EyeRow {
            vol,
            eye: plan.eye,
            scale: self.scale,
            offset: self.offset,
            h: plan.h,
            d0: ray.d0,
            dx: ray.dx,
            column: ray.column,
            stop: self.eye_stop as f32,
            ka: self.shading.ambient as f32,
            kd: self.shading.diffuse as f32,
            front_to_back: plan.front_to_back,
            res: plan.light.res,
            e_x: plan.light.e_x,
            e_y: plan.light.e_y,
            half_width: plan.light.a,
        };
        Some((kern, e))
    }

    /// The light kernels' view of this context (texels step by `step`).
    fn light_kernel(&self, step: DVec3, exponent: f64) -> Option<(&Kern, LightRow<'_>)> {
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
    fn owns_voxel(&self, v: DVec3) -> bool {
        (0..3).all(|a| {
            v[a] >= self.vlo[a]
                && (v[a] < self.vhi[a] || (self.region.hi_closed[a] && v[a] <= self.vhi[a]))
        })
    }

    /// Density at voxel index `v`, or `None` in a brick of zero opacity.
    #[inline(always)]
    fn density_voxel(&self, v: DVec3) -> Option<f64> {
        let x = [v.x, v.y, v.z];
        if let (Some(empty), Some(b)) = (&self.empty, self.field.brick_of(x)) {
            if empty[b] {
                return None;
            }
        }
        Some(self.field.sample_voxel(x))
    }

    /// The context with its light spans.
    fn with_light_spans(mut self) -> Ctx<'a> {
        self.light_spans = self.light_row_spans();
        self
    }

    /// Per light-texel row and slice, the texels to visit (with empty-space
    /// skipping).
    fn light_row_spans(&self) -> Option<RowSpans> {
        self.empty.as_ref()?;
        let (plan, r) = (self.plan, self.plan.light.res);
        Some(row_spans(plan, r, r, &self.boxes, |corners| {
            let b = tight_bounds_of(corners.iter().map(|&p| plan.light.coords(p)), r, r);
            b.map_or((1, 0, 1, 0), |b| (b.x0, b.x1, b.y0, b.y1))
        }))
    }

    /// Per pixel row and slice, the pixels to visit.
    fn eye_spans(&self) -> Option<RowSpans> {
        self.empty.as_ref()?;
        let (w, h) = (self.plan.camera.width, self.plan.camera.height);
        let to = Projector::new(self.plan);
        Some(row_spans(
            self.plan,
            w,
            h,
            &self.boxes,
            // Per box, without a vector of its corners (thousands a frame).
            |corners| match corners.map(|p| to.point(p)) {
                px if px.contains(&None) => (0, w - 1, 0, h - 1),
                px => tight_bounds_of(px.into_iter().flatten(), w, h)
                    .map_or((1, 0, 1, 0), |b| (b.x0, b.x1, b.y0, b.y1)),
            },
        ))
    }

    /// `T_{k+1} = T_k·(1 − α'_light)` over the texels slice `k`'s polygon
    /// covers, then the scattering blur: in place, or (with `from`) from
    /// `T_k` in `from` into `light`, which holds `T_{k−1}` and so first
    /// takes `T_k` over the texels the previous update wrote (`touched`);
    /// with scattering, whose blur rewrites every texel, only the texels
    /// the update changes (its span in each row) take `T_k`, and the blur
    /// reads the others from `from`. The second form reads `T_k` while the
    /// eye pass draws with it.
    fn light_slice(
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
    fn light_geometry(&self, k: usize, c: f64, poly: &[DVec3]) -> LightGeometry {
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
    fn light_span(&self, g: &LightGeometry, j: usize) -> Option<(usize, usize)> {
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
    fn light_blocks(&self) -> bool {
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
    fn light_block(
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

    fn polygon(&self, c: f64) -> Vec<DVec3> {
        let (lo, hi) = self.region.world_box(self.plan.size);
        box_slice_polygon(lo, hi, self.plan.h, c)
    }
}

/// Slice `k`'s light samples (see [`Ctx::light_geometry`]).
struct LightGeometry {
    k: usize,
    bounds: Option<Bounds>,
    origin: DVec3,
    step_i: DVec3,
    step_j: DVec3,
}

/// The output buffers of a block of light updates, for tasks that each
/// write rows of their own.
struct RowsMut(Vec<*mut f32>);
// SAFETY: the pointers are only turned into slices of distinct rows.
unsafe impl Sync for RowsMut {}

/// Per light-buffer row, the texels where a buffer of the ring may differ
/// from the newest light buffer (`None`: none), and the rows that holds
/// (`y0 > y1`: none). [`Ctx::light_slice`] leaves in it the texels the
/// update wrote.
#[derive(Clone)]
struct Touched {
    cols: Vec<Option<(usize, usize)>>,
    rows: (usize, usize),
}

impl Touched {
    /// No texel.
    fn none(res: usize) -> Touched {
        Touched {
            cols: vec![None; res],
            rows: (1, 0),
        }
    }

    /// Every texel: after a blur every texel may have changed.
    fn all(res: usize) -> Touched {
        Touched {
            cols: vec![Some((0, res - 1)); res],
            rows: (0, res - 1),
        }
    }

    /// Grows each row's columns to cover `other`'s too.
    fn add(&mut self, other: &Touched) {
        let (y0, y1) = other.rows;
        if y0 > y1 {
            return;
        }
        for (mine, &theirs) in self.cols[y0..=y1].iter_mut().zip(&other.cols[y0..=y1]) {
            *mine = hull(*mine, theirs);
        }
        let mine = Some(self.rows).filter(|r| r.0 <= r.1);
        self.rows = hull(mine, Some((y0, y1))).unwrap_or((1, 0));
    }
}

/// Slices per block of the render pass: the eye pass draws a block's
/// slices in one visit of each row, while the light updates of the next
/// block run beside it, so the light buffers of two blocks are held. Up to
/// [`MAX_BLOCK`] where those fit in 64 MiB, down to 1.
fn block_size(res: usize) -> usize {
    let bytes = 4 * res * res;
    let mut b = MAX_BLOCK;
    while b > 1 && 2 * b * bytes > 64 << 20 {
        b /= 2;
    }
    b
}

/// The bricked copy the kernels sample, where they run on a field
/// without one (a caller's own field; `CpuRenderer` prepares one).
fn own_bricks(field: &Field<'_>, opts: Options) -> Option<Bricks> {
    (field.bricks.is_none() && opts.simd.available() > Simd::Scalar)
        .then(|| Bricks::new(field, None))
}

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

/// Runs `f` on a thread of the rayon pool (at once if this is one). A
/// pass forks and joins once or twice per slice or block; from a thread
/// outside the pool each join would put this thread to sleep and wake it
/// again, which measured 25–30 % of a frame.
fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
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

/// The rays of one pixel row: pixel `x` of the image (column `x − column`
/// of the row) looks along the unnormalised `d0 + x·dx`, which
/// [`tvr_scene::Camera::ray_dir`] normalises.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RayRow {
    pub d0: DVec3,
    pub dx: DVec3,
    pub column: usize,
}

/// Pass 2: the region rendered with `light` as its initial light buffer,
/// into a framelet over the screen rectangle the region covers.
///
/// # Panics
/// When `light` is not `R × R` texels at the plan's light resolution `R`.
pub fn render_pass(
    plan: &Plan,
    field: Field<'_>,
    tf: &tvr_transfer::TransferFunction,
    region: &Region,
    shading: Shading,
    light: LightBuffer,
    opts: Options,
) -> (Framelet, PassStats) {
    // The kernels read the light buffer unchecked at the plan's resolution.
    assert!(
        light.res == plan.light.res && light.t.len() == light.res * light.res,
        "render_pass: a light buffer of {} texels at resolution {} for a plan's {}",
        light.t.len(),
        light.res,
        plan.light.res
    );
    let (framelet, stats, _) =
        on_worker(|| render_pass_on_worker(plan, field, tf, region, shading, light, opts));
    (framelet, stats)
}

/// [`render_pass`], also returning the light buffers its ring holds at the
/// end, each with the `j` of the `T_j` it should be (for the tests: every
/// texel of each must be `T_j`'s, wherever the eye pass may read).
fn render_pass_on_worker(
    plan: &Plan,
    field: Field<'_>,
    tf: &tvr_transfer::TransferFunction,
    region: &Region,
    shading: Shading,
    light: LightBuffer,
    opts: Options,
) -> (Framelet, PassStats, Vec<(usize, LightBuffer)>) {
    let rect = screen_rect(plan, region);
    // Nothing to draw: return before the set-up below (the context's
    // spans, the eye buffer cleared, the light buffers copied).
    let slices = region.slice_range(plan.slices);
    if rect.area() == 0 || slices.is_empty() {
        return (
            Framelet {
                rect,
                pixels: Vec::new(),
            },
            PassStats { samples: 0 },
            Vec::new(),
        );
    }
    let own = own_bricks(&field, opts);
    let field = own.as_ref().map_or(field, |b| field.with_bricks(b));
    let mut ctx = Ctx::new(plan, field, tf, region, shading, opts);
    if !plan.front_to_back {
        // Back to front, what lies in front is not known yet.
        ctx.eye_stop = 2.0;
    }
    let res = light.res;
    let block = block_size(res);
    let n = 2 * block;
    // Each framelet row's rays, once for all slices.
    let ray_rows: Vec<RayRow> = (rect.y..rect.y + rect.h)
        .map(|y| {
            let (d0, dx) = plan.camera.row_rays(&plan.basis, y);
            RayRow {
                d0,
                dx,
                column: rect.x,
            }
        })
        .collect();
    // The eye buffer (row y holds its red, green, blue and alpha planes,
    // `rect.w` each, one after another) and the light buffers' ring (see
    // below) are cleared and copied beside the per-pixel exponents and the
    // eye and light spans: alone they were a serial 3–5 ms of a frame.
    let ctx_ref = &ctx;
    let ((mut acc, mut ring), (exps, (spans, light_spans))) = rayon::join(
        || (vec![0.0f32; 4 * rect.area()], vec![light; n]),
        || {
            let mut exps = vec![0.0f32; rect.area()];
            exps.par_chunks_mut(rect.w.max(1))
                .zip(&ray_rows)
                .for_each(|(row, r)| eye_exponents(plan, r, row));
            let spans = rayon::join(|| ctx_ref.eye_spans(), || ctx_ref.light_row_spans());
            (exps, spans)
        },
    );
    ctx.light_spans = light_spans;
    let eye_h = plan.eye.dot(plan.h);
    // The light buffers T_j in a ring, T_j in slot (j − first) mod n; each
    // slot starts as T_first. The light update of slice k writes T_{k+1}
    // from T_k. The eye pass draws a block of slices [k0, k1) with
    // T_{k0}..T_{k1−1}, while the updates of slices k1 − 1 onward write the
    // next block's buffers into the other half of the ring.
    let first = slices.start;
    let slot = |j: usize| (j - first) % n;
    let mut stale: Vec<Touched> = vec![Touched::none(res); n];
    // Which T_j each slot holds.
    let mut held = vec![first; n];
    // Light updates from slice k on, at most `count`. The region's last
    // light update would feed none of its slices (the light-only pass
    // serves later regions), and without k_d nothing reads the light buffer.
    let lights = |k: usize, count: usize| {
        let end = if shading.diffuse > 0.0 {
            (k + count).min(slices.end - 1).max(k)
        } else {
            k
        };
        k..end
    };
    // Light updates of slices `ks` in order: each from the buffer the one
    // before wrote (the first from `src`) into the next of `outs`.
    let update = |ks: std::ops::Range<usize>,
                  src: &LightBuffer,
                  outs: &mut [LightBuffer],
                  stale: &mut [Touched]| {
        if !ks.is_empty() && ctx.light_blocks() {
            // The outputs' stale texels in the order of the outputs, and
            // every other buffer's.
            let outs_at: Vec<usize> = ks.clone().map(|k| slot(k + 1)).collect();
            let mut mine: Vec<Option<&mut Touched>> = (0..outs_at.len()).map(|_| None).collect();
            let mut others = Vec::new();
            for (i, st) in stale.iter_mut().enumerate() {
                match outs_at.iter().position(|&o| o == i) {
                    Some(p) => mine[p] = Some(st),
                    None => others.push(st),
                }
            }
            let mut mine: Vec<&mut Touched> = mine.into_iter().flatten().collect();
            let changed = ctx.light_block(ks, src, outs, &mut mine);
            for st in others {
                st.add(&changed);
            }
            return;
        }
        for (i, k) in ks.enumerate() {
            let (done, rest) = outs.split_at_mut(i);
            let from = if i == 0 { src } else { &done[i - 1] };
            let d = slot(k + 1);
            let c = plan.plane(k);
            let poly = ctx.polygon(c);
            ctx.light_slice(&mut rest[0], Some((from, &mut stale[d])), k, c, &poly);
            // Every other buffer now differs from T_{k+1} where it wrote.
            let wrote = if shading.scattering > 0.0 {
                Touched::all(src.res)
            } else {
                std::mem::replace(&mut stale[d], Touched::none(src.res))
            };
            for (j, st) in stale.iter_mut().enumerate() {
                if j != d {
                    st.add(&wrote);
                }
            }
        }
    };
    // Takes the slots of T_{j0}..T_{j1−1} out of the ring.
    let take = |ring: &mut [LightBuffer], js: std::ops::Range<usize>| -> Vec<LightBuffer> {
        js.map(|j| {
            let res = ring[slot(j)].res;
            std::mem::replace(&mut ring[slot(j)], LightBuffer { res, t: Vec::new() })
        })
        .collect()
    };
    // The first block's buffers before it.
    let pro = lights(first, block - 1);
    let mut outs = take(&mut ring, pro.start + 1..pro.end + 1);
    update(pro.clone(), &ring[slot(first)], &mut outs, &mut stale);
    for (i, b) in outs.into_iter().enumerate() {
        ring[slot(pro.start + 1 + i)] = b;
        held[slot(pro.start + 1 + i)] = pro.start + 1 + i;
    }
    let (w, h) = (plan.camera.width, plan.camera.height);
    for k0 in slices.clone().step_by(block) {
        if tvr_frame::frame_cancelled() {
            break; // the frame is abandoned
        }
        let k1 = (k0 + block).min(slices.end);
        // Each slice of the block: plane, and the framelet's pixels its
        // polygon covers.
        let parts: Vec<(f64, Option<Bounds>)> = (k0..k1)
            .map(|k| {
                let c = plan.plane(k);
                let poly = ctx.polygon(c);
                if poly.is_empty() {
                    return (c, None);
                }
                let b = match project(plan, &poly) {
                    Some(px) => bounds_of(px.into_iter(), w, h),
                    None => Some(Bounds {
                        x0: 0,
                        x1: w - 1,
                        y0: 0,
                        y1: h - 1,
                    }),
                };
                // Clip to the framelet.
                let b = b.and_then(|b| {
                    let b = Bounds {
                        x0: b.x0.max(rect.x),
                        x1: b.x1.min(rect.x + rect.w - 1),
                        y0: b.y0.max(rect.y),
                        y1: b.y1.min(rect.y + rect.h - 1),
                    };
                    (b.x0 <= b.x1 && b.y0 <= b.y1).then_some(b)
                });
                (c, b)
            })
            .collect();
        // The next block's light updates, beside this block's eye pass.
        let next = lights(k1 - 1, block);
        let mut outs = take(&mut ring, next.start + 1..next.end + 1);
        let ring_ref = &ring;
        let mut eye = || {
            let y0 = parts.iter().filter_map(|p| p.1.map(|b| b.y0)).min();
            let y1 = parts.iter().filter_map(|p| p.1.map(|b| b.y1)).max();
            let (Some(y0), Some(y1)) = (y0, y1) else {
                return;
            };
            let sp = &spans;
            let parts = &parts;
            let rows = &mut acc[4 * (y0 - rect.y) * rect.w..4 * (y1 - rect.y + 1) * rect.w];
            let count: u64 = rows
                .par_chunks_mut(4 * rect.w)
                .with_max_len(rows_per_task(y1 + 1 - y0))
                .enumerate()
                .map(|(dy, row)| {
                    let y = y0 + dy;
                    let mut list = [(0.0, 1, 0); MAX_BLOCK];
                    for (j, &(c, b)) in parts.iter().enumerate() {
                        let Some(b) = b.filter(|b| b.y0 <= y && y <= b.y1) else {
                            continue;
                        };
                        let (a, z) = match sp {
                            None => (b.x0, b.x1),
                            Some(s) => match s.get(y, k0 + j) {
                                None => continue,
                                Some((a, z)) => (a.max(b.x0), z.min(b.x1)),
                            },
                        };
                        if a <= z {
                            list[j] = (c, a - rect.x, z - rect.x);
                        }
                    }
                    let list = &list[..parts.len()];
                    if list.iter().all(|l| l.1 > l.2) {
                        return 0;
                    }
                    let (red, rest) = row.split_at_mut(rect.w);
                    let (green, rest) = rest.split_at_mut(rect.w);
                    let (blue, alpha) = rest.split_at_mut(rect.w);
                    let base = (y - rect.y) * rect.w;
                    let mut px = Pixels {
                        red,
                        green,
                        blue,
                        alpha,
                        exps: &exps[base..base + rect.w],
                    };
                    ctx.eye_block(
                        &mut px,
                        ray_rows[y - rect.y],
                        list,
                        |j| &ring_ref[slot(k0 + j)],
                        eye_h,
                    )
                })
                .sum();
            ctx.samples.fetch_add(count, Ordering::Relaxed);
        };
        if next.is_empty() {
            eye();
        } else {
            let src = &ring[slot(next.start)];
            let st = &mut stale;
            rayon::join(eye, || update(next.clone(), src, &mut outs, st));
        }
        for (i, b) in outs.into_iter().enumerate() {
            ring[slot(next.start + 1 + i)] = b;
            held[slot(next.start + 1 + i)] = next.start + 1 + i;
        }
    }
    // The eye buffer's planes interleaved into pixels, row by row (a
    // division and a remainder for each pixel took a third of its 1 ms).
    let mut pixels = vec![[0.0f32; 4]; rect.area()];
    pixels
        .par_chunks_mut(rect.w)
        .zip(acc.par_chunks(4 * rect.w))
        .for_each(|(out, planes)| {
            let (red, rest) = planes.split_at(rect.w);
            let (green, rest) = rest.split_at(rect.w);
            let (blue, alpha) = rest.split_at(rect.w);
            for (x, p) in out.iter_mut().enumerate() {
                *p = [red[x], green[x], blue[x], alpha[x]];
            }
        });
    let samples = ctx.samples.load(Ordering::Relaxed);
    let ring = held.into_iter().zip(ring).collect();
    (Framelet { rect, pixels }, PassStats { samples }, ring)
}

/// Whether this CPU runs the AVX2 + FMA builds of the row loops.
#[cfg(target_arch = "x86_64")]
static HAS_AVX2: std::sync::LazyLock<bool> = std::sync::LazyLock::new(|| {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
});

/// The per-pixel exponents `Δ/|dir·h|/δ` of one framelet row of rays
/// (pixel `i` of `out` in column `r.column + i`).
fn eye_exponents(plan: &Plan, r: &RayRow, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if *HAS_AVX2 {
        // SAFETY: the CPU has AVX2.
        return unsafe { eye_exponents_avx2(plan, r, out) };
    }
    eye_exponents_body(plan, r, out)
}

/// [`eye_exponents`] compiled for AVX2, which the compiler vectorises four
/// pixels wide: the same operations in the same order (no contraction into
/// fused multiply-adds), so the same values, at a quarter of a frame's
/// 2–3.5 ms of set-up it took pixel by pixel.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn eye_exponents_avx2(plan: &Plan, r: &RayRow, out: &mut [f32]) {
    eye_exponents_body(plan, r, out)
}

#[inline(always)]
fn eye_exponents_body(plan: &Plan, r: &RayRow, out: &mut [f32]) {
    for (i, e) in out.iter_mut().enumerate() {
        let x = (r.column + i) as f64;
        *e = plan.eye_exponent((r.d0 + x * r.dx).normalize()) as f32;
    }
}

/// Rows per parallel task at most: sixteen tasks per thread, so a slice
/// costs one fork-join of a few dozen tasks (few enough to be cheap,
/// enough to balance rows of unequal cost) rather than one per row. The
/// row iterators take it as their *largest* piece (`with_max_len`), so
/// they split into such tasks up front: as a smallest piece, rayon split
/// on demand, and a thread that ran out of work often found none to
/// steal while the other finished a large piece (7–9 % of the two
/// threads' time in the block loop went idle).
fn rows_per_task(rows: usize) -> usize {
    rows.div_ceil(16 * rayon::current_num_threads()).max(1)
}

/// `(1 − A)^e`, the transmittance of one opacity-corrected sample, as
/// `2^(e·log2(1 − A))` with short polynomials (relative error below 1e-9
/// for `A ∈ [0, 1)` and `e ≤ 25`, far inside the 1e-5 budget against the
/// reference, at a fraction of libm's `pow`). Small opacities (`A ≤ 1/64`,
/// `e ≤ 2`: soft tissue, say) take a shorter way, `e^y` with
/// `y = e·ln(1 − A)`, both by their Taylor series ([`LN_SMALL`],
/// [`EXP_SMALL`]; relative error below 1e-14).
#[inline(always)]
pub(crate) fn transmit(a: f64, e: f64) -> f64 {
    if a <= SMALL_A && e <= SMALL_E {
        // y = e·ln(1 − A) = −e·A·Σ Aᵏ/(k + 1)
        let s = LN_SMALL[1..].iter().fold(LN_SMALL[0], |s, &c| s * a + c);
        let y = -(e * (a * s));
        return EXP_SMALL[1..].iter().fold(EXP_SMALL[0], |p, &c| p * y + c);
    }
    let x = 1.0 - a;
    if x <= 0.0 {
        return 0.0;
    }
    exp2(e * log2(x))
}

/// `log2(x)` for finite `x > 0`: `x = m·2^k`, `m ∈ [√½, √2)`, and
/// `ln m = 2·atanh(z)`, `z = (m − 1)/(m + 1)`, `|z| < 0.172`, by its series
/// to `z¹¹`.
#[inline(always)]
fn log2(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut k = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        k += 1;
    }
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let s = LOG_SERIES[1..]
        .iter()
        .fold(LOG_SERIES[0], |s, &c| s * z2 + c);
    k as f64 + z * s * std::f64::consts::LOG2_E
}

/// The largest opacity, and exponent, that [`transmit`]'s short series
/// takes: there `|y| ≤ 2·ln(64/63) < 1/31`, so the series below, cut at
/// the seventh term, are off by less than `(1/64)⁷/8` and `(1/31)⁷/7!`.
pub(crate) const SMALL_A: f64 = 1.0 / 64.0;
/// See [`SMALL_A`].
pub(crate) const SMALL_E: f64 = 2.0;

/// `−ln(1 − A)/A = Σ Aᵏ/(k + 1)`, highest power first, to `A⁶`.
pub(crate) const LN_SMALL: [f64; 7] = [
    1.0 / 7.0,
    1.0 / 6.0,
    1.0 / 5.0,
    1.0 / 4.0,
    1.0 / 3.0,
    1.0 / 2.0,
    1.0,
];

/// `e^y = Σ yⁱ/i!`, highest power first, to `y⁶`: [`EXP_SERIES`]'s last
/// seven terms.
pub(crate) const EXP_SMALL: [f64; 7] = {
    let (mut c, mut i) = ([0.0; 7], 0);
    while i < 7 {
        c[i] = EXP_SERIES[EXP_SERIES.len() - 7 + i];
        i += 1;
    }
    c
};

/// `2·atanh(z)/z = Σ 2z^{2i}/(2i + 1)`, highest power first, to `z¹⁰`
/// (what `log2` and the AVX-512 kernels evaluate by Horner's rule, the AVX2
/// ones by Estrin's scheme).
pub(crate) const LOG_SERIES: [f64; 6] =
    [2.0 / 11.0, 2.0 / 9.0, 2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0, 2.0];

/// `e^t = Σ tⁱ/i!`, highest power first, to `t⁹` (what `exp2` and the
/// AVX-512 kernels evaluate by Horner's rule, the AVX2 ones by Estrin's
/// scheme).
pub(crate) const EXP_SERIES: [f64; 10] = [
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// `2^y` for `y ≤ 0` (0 below −1022): `y = n + f`, `n` the nearest
/// integer, `|f| ≤ ½`, `2^f = e^t`, `t = f·ln 2`, by its Taylor series to
/// `t⁹`.
#[inline(always)]
fn exp2(y: f64) -> f64 {
    if y < -1022.0 {
        return 0.0;
    }
    // Round to nearest without a libm call: adding 1.5·2^52 pushes the
    // fraction out of the mantissa.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let n = (y + MAGIC) - MAGIC;
    let t = (y - n) * std::f64::consts::LN_2;
    let p = EXP_SERIES[1..]
        .iter()
        .fold(EXP_SERIES[0], |p, &c| p * t + c);
    p * f64::from_bits(((n as i64 + 1023) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transmit_matches_pow() {
        let mut worst = 0.0f64;
        for i in 0..2000 {
            let a = i as f64 / 2000.0;
            for e in [0.01, 0.3, 1.0, 1.7, 4.0, 25.0] {
                let want = (1.0 - a).powf(e);
                let got = transmit(a, e);
                worst = worst.max((got - want).abs() / want.max(1e-300));
            }
        }
        assert!(worst < 1e-9, "worst relative error {worst:e}");
        assert_eq!(transmit(1.0, 2.0), 0.0);
        // The short series, up to its bounds and just past them.
        let mut small = 0.0f64;
        for i in 0..=400 {
            for e in [0.01, 0.5, 1.0, 1.37, SMALL_E, SMALL_E * 1.001] {
                let a = SMALL_A * (i as f64 / 400.0) * 1.001;
                let want = (1.0 - a).powf(e);
                small = small.max((transmit(a, e) - want).abs() / want);
            }
        }
        assert!(
            small < 1e-14,
            "worst relative error, small opacities {small:e}"
        );
    }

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

    /// The light buffers the render pass's ring holds at the end are each
    /// `T_j` at every texel, as the in-place updates of the light pass make
    /// them, on every kernel: what the ring's stale bookkeeping must keep,
    /// on a volume whose slices cover different texels (two blobs apart,
    /// so a slot's own slices leave texels that earlier slices changed).
    #[test]
    fn ring_buffers_are_their_transmittance_at_every_texel() {
        use crate::{Bricks, MinMax};
        use tvr_scene::Camera;
        use tvr_transfer::{Curve, TransferFunction};
        use tvr_volume::Densities;
        let dims = [26, 20, 18];
        let blob = |p: [f64; 3], c: [f64; 3], r: f64| {
            let d2: f64 = (0..3).map(|a| (p[a] - c[a]).powi(2)).sum();
            (1.0 - d2 / (r * r)).max(0.0)
        };
        let data = (0..dims[0] * dims[1] * dims[2])
            .map(|i| {
                let p = [
                    (i % dims[0]) as f64,
                    (i / dims[0] % dims[1]) as f64,
                    (i / (dims[0] * dims[1])) as f64,
                ];
                let d = blob(p, [5.0, 5.0, 4.0], 5.0) + blob(p, [20.0, 14.0, 13.0], 5.0);
                ((255.0 * d.min(1.0)).round() / 255.0) as f32
            })
            .collect();
        let vol = Densities { dims, data };
        let ramp = |y: f64| Curve::new(vec![(0.1, 0.0), (1.0, y)]).unwrap();
        let tf = TransferFunction {
            curves: [ramp(1.0), ramp(0.8), ramp(0.6), ramp(0.9)],
        };
        let camera = Camera {
            azimuth: 25.0,
            elevation: 15.0,
            distance: 2.5,
            fov_y: 30.0,
            width: 40,
            height: 36,
            up: Default::default(),
        };
        let (res, slices) = (36, 75);
        let l = DVec3::new(-0.6, 0.5, 0.6).normalize();
        let plan = Plan::new(&camera, l, [1.0, 0.8, 0.7], dims, slices, res);
        let minmax = MinMax::new(&Field::whole(&vol));
        let bricks = Bricks::new(&Field::whole(&vol), Some(255.0));
        let field = Field::whole(&vol).with_minmax(&minmax).with_bricks(&bricks);
        let shading = Shading {
            ambient: 0.1,
            diffuse: 1.0,
            scattering: 0.0,
        };
        for simd in [Simd::Scalar, Simd::Portable, Simd::Avx2, Simd::Avx512] {
            for terminate in [false, true] {
                let opts = Options {
                    skip_empty: true,
                    terminate,
                    simd,
                };
                let region = Region::whole();
                let light = LightBuffer::ones(res);
                let (_, _, ring) = on_worker(|| {
                    render_pass_on_worker(&plan, field, &tf, &region, shading, light, opts)
                });
                // T_j by the light pass's in-place updates, from T_0 = 1.
                let ctx = Ctx::new(&plan, field, &tf, &region, shading, opts).with_light_spans();
                let mut t = LightBuffer::ones(res);
                let mut want = vec![t.clone()];
                for k in 0..slices - 1 {
                    let c = plan.plane(k);
                    ctx.light_slice(&mut t, None, k, c, &ctx.polygon(c));
                    want.push(t.clone());
                }
                assert!(
                    ring.iter().any(|(j, _)| *j > 2 * MAX_BLOCK),
                    "a ring that never wrapped"
                );
                for (j, buf) in &ring {
                    let worst = buf
                        .t
                        .iter()
                        .zip(&want[*j].t)
                        .map(|(a, b)| (a - b).abs() as f64)
                        .fold(0.0, f64::max);
                    // The same kernels' arithmetic, a block or a slice at a time.
                    assert!(
                        worst <= 1e-7,
                        "{simd:?}, terminate {terminate}: T_{j} off by {worst:e}"
                    );
                }
                let shadowed = want[slices - 1].t.iter().filter(|&&v| v < 0.9).count();
                assert!(
                    shadowed > res,
                    "{simd:?}: too little shadow to test ({shadowed} texels)"
                );
            }
        }
    }
}
