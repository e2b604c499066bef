//! The production passes over one region: multi-threaded over rows, each
//! slice visiting only the pixels and light texels its polygon covers.

use crate::classify::Classifier;
use crate::field::Field;
use crate::light::{scatter_sigma, LightBuffer};
use crate::{Region, Shading};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use tvr_composite::{Framelet, Rect};
use tvr_scene::DVec3;
use tvr_slicing::{box_corners, box_slice_polygon, Plan};

/// Counters of one pass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PassStats {
    /// Volume samples evaluated (eye and light).
    pub samples: u64,
}

/// Inclusive pixel or texel bounds `[x0, x1] × [y0, y1]`.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

/// Bounds of points given in continuous pixel/texel coordinates (centre of
/// `i` at `i`), grown by one for rounding, within `[0, w) × [0, h)`.
fn bounds_of(pts: impl Iterator<Item = (f64, f64)>, w: usize, h: usize) -> Option<Bounds> {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return None;
    }
    let lo = |v: f64| (v.floor() - 1.0).max(0.0) as usize;
    let hi = |v: f64, n: usize| ((v.ceil() + 1.0).max(0.0) as usize).min(n - 1);
    if x1 < -1.0 || y1 < -1.0 || x0 > w as f64 || y0 > h as f64 {
        return None;
    }
    Some(Bounds {
        x0: lo(x0),
        x1: hi(x1, w),
        y0: lo(y0),
        y1: hi(y1, h),
    })
}

/// Pixel coordinates (centre of pixel `x` at `x`) of world points; `None`
/// if a point is not in front of the eye (then the whole screen is used).
fn project(plan: &Plan, pts: &[DVec3]) -> Option<Vec<(f64, f64)>> {
    let cam = &plan.camera;
    let b = &plan.basis;
    let t = cam.tan_half_fov();
    let (w, h) = (cam.width as f64, cam.height as f64);
    pts.iter()
        .map(|&p| {
            let d = p - plan.eye;
            let z = d.dot(b.f);
            if z <= 1e-9 {
                return None;
            }
            let a = d.dot(b.r) / z / (t * w / h);
            let bb = d.dot(b.u) / z / t;
            Some(((a + 1.0) * 0.5 * w - 0.5, (1.0 - bb) * 0.5 * h - 0.5))
        })
        .collect()
}

/// The screen rectangle the region covers (the framelet's rectangle).
pub fn screen_rect(plan: &Plan, region: &Region) -> Rect {
    let (lo, hi) = region.world_box(plan.size);
    let corners = box_corners(lo, hi);
    let (w, h) = (plan.camera.width, plan.camera.height);
    let full = Rect { x: 0, y: 0, w, h };
    match project(plan, &corners) {
        None => full,
        Some(px) => match bounds_of(px.into_iter(), w, h) {
            None => Rect {
                x: 0,
                y: 0,
                w: 0,
                h: 0,
            },
            Some(b) => Rect {
                x: b.x0,
                y: b.y0,
                w: b.x1 - b.x0 + 1,
                h: b.y1 - b.y0 + 1,
            },
        },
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
}

impl<'a> Ctx<'a> {
    fn new(
        plan: &'a Plan,
        field: Field<'a>,
        tf: &tvr_transfer::TransferFunction,
        region: &'a Region,
        shading: Shading,
    ) -> Ctx<'a> {
        Ctx {
            plan,
            field,
            cls: Classifier::new(tf),
            region,
            shading,
            samples: AtomicU64::new(0),
        }
    }

    /// Texture coordinate of world point `p`, if the region owns it.
    #[inline]
    fn owned(&self, p: DVec3) -> Option<DVec3> {
        let u = p / self.plan.size + DVec3::splat(0.5);
        self.region.owns(u).then_some(u)
    }

    /// `T_{k+1} = T_k·(1 − α'_light)` over the texels slice `k`'s polygon
    /// covers, then the scattering blur.
    fn light_slice(&self, light: &mut LightBuffer, c: f64, poly: &[DVec3]) {
        let plan = self.plan;
        let frame = &plan.light;
        let r = frame.res;
        let Some(b) = bounds_of(poly.iter().map(|&p| frame.coords(p)), r, r) else {
            return;
        };
        let exponent = plan.light_exponent();
        let rows = &mut light.t[b.y0 * r..(b.y1 + 1) * r];
        let count: u64 = rows
            .par_chunks_mut(r)
            .enumerate()
            .map(|(dj, row)| {
                let j = b.y0 + dj;
                let mut n = 0;
                for (i, t) in row.iter_mut().enumerate().take(b.x1 + 1).skip(b.x0) {
                    let q = frame.texel_centre(i, j);
                    let Some(u) = self.owned(plan.light_sample(q, c)) else {
                        continue;
                    };
                    n += 1;
                    let a = self.cls.alpha(self.field.sample(u));
                    if a > 0.0 {
                        // α'_light = 1 − (1 − A)^(Δ/(l·h)/δ)
                        *t *= (1.0 - a).powf(exponent);
                    }
                }
                n
            })
            .sum();
        self.samples.fetch_add(count, Ordering::Relaxed);
        if self.shading.scattering > 0.0 {
            light.blur(scatter_sigma(
                self.shading.scattering,
                plan.spacing,
                plan.l_dot_h(),
                frame,
            ));
        }
    }

    fn polygon(&self, c: f64) -> Vec<DVec3> {
        let (lo, hi) = self.region.world_box(self.plan.size);
        box_slice_polygon(lo, hi, self.plan.h, c)
    }
}

/// Pass 1: the light transmittance of the region alone, starting from full
/// light, after all its slices.
pub fn light_pass(
    plan: &Plan,
    field: Field<'_>,
    tf: &tvr_transfer::TransferFunction,
    region: &Region,
    shading: Shading,
) -> (LightBuffer, PassStats) {
    let ctx = Ctx::new(plan, field, tf, region, shading);
    let mut light = LightBuffer::ones(plan.light.res);
    for k in 0..plan.slices {
        let c = plan.plane(k);
        let poly = ctx.polygon(c);
        if !poly.is_empty() {
            ctx.light_slice(&mut light, c, &poly);
        }
    }
    let samples = ctx.samples.load(Ordering::Relaxed);
    (light, PassStats { samples })
}

/// One pixel's ray, precomputed for the frame.
#[derive(Clone, Copy)]
struct PixelRay {
    dir: DVec3,
    /// `1/(dir·h)`: the ray parameter per unit of plane offset.
    inv_dh: f64,
    /// `Δ/|dir·h|/δ`, the eye's opacity-correction exponent.
    exponent: f64,
}

/// Pass 2: the region rendered with `light` as its initial light buffer,
/// into a framelet over the screen rectangle the region covers.
pub fn render_pass(
    plan: &Plan,
    field: Field<'_>,
    tf: &tvr_transfer::TransferFunction,
    region: &Region,
    shading: Shading,
    mut light: LightBuffer,
) -> (Framelet, PassStats) {
    let ctx = Ctx::new(plan, field, tf, region, shading);
    let rect = screen_rect(plan, region);
    let mut acc = vec![[0.0f64; 4]; rect.area()];
    let rays: Vec<PixelRay> = (0..rect.area())
        .map(|n| {
            let (x, y) = (rect.x + n % rect.w.max(1), rect.y + n / rect.w.max(1));
            let dir = plan.camera.ray_dir(&plan.basis, x, y);
            let dh = dir.dot(plan.h);
            PixelRay {
                dir,
                inv_dh: 1.0 / dh,
                exponent: plan.eye_exponent(dir),
            }
        })
        .collect();
    let eye_h = plan.eye.dot(plan.h);
    let (ka, kd) = (shading.ambient, shading.diffuse);
    for k in 0..plan.slices {
        let c = plan.plane(k);
        let poly = ctx.polygon(c);
        if poly.is_empty() || rect.area() == 0 {
            continue;
        }
        let (w, h) = (plan.camera.width, plan.camera.height);
        let b = match project(plan, &poly) {
            Some(px) => bounds_of(px.into_iter(), w, h),
            None => Some(Bounds {
                x0: 0,
                x1: w - 1,
                y0: 0,
                y1: h - 1,
            }),
        };
        if let Some(b) = b {
            // Clip to the framelet.
            let x0 = b.x0.max(rect.x);
            let x1 = b.x1.min(rect.x + rect.w - 1);
            let y0 = b.y0.max(rect.y);
            let y1 = b.y1.min(rect.y + rect.h - 1);
            if x0 <= x1 && y0 <= y1 {
                let lt = &light;
                let ry = &rays;
                let rows = &mut acc[(y0 - rect.y) * rect.w..(y1 - rect.y + 1) * rect.w];
                let count: u64 = rows
                    .par_chunks_mut(rect.w)
                    .enumerate()
                    .map(|(dy, row)| {
                        let base = (y0 - rect.y + dy) * rect.w;
                        let mut n = 0;
                        for xi in (x0 - rect.x)..=(x1 - rect.x) {
                            let ray = ry[base + xi];
                            // The ray meets plane x·h = c at t = (c − eye·h)/(dir·h).
                            let t = (c - eye_h) * ray.inv_dh;
                            if t.is_nan() || t <= 0.0 || !ray.inv_dh.is_finite() {
                                continue;
                            }
                            let p = plan.eye + t * ray.dir;
                            let Some(u) = ctx.owned(p) else { continue };
                            n += 1;
                            let d = ctx.field.sample(u);
                            let a = ctx.cls.alpha(d);
                            if a <= 0.0 {
                                continue;
                            }
                            let col = ctx.cls.rgba(d);
                            // α'_eye = 1 − (1 − A)^(Δ/|dir·h|/δ)
                            let alpha = 1.0 - (1.0 - a).powf(ray.exponent);
                            // Contribution α'·c·(k_a + k_d·T_k).
                            let wgt = alpha * (ka + kd * lt.lookup(&plan.light, p));
                            let src = [wgt * col[0], wgt * col[1], wgt * col[2], alpha];
                            let dst = &mut row[xi];
                            if plan.front_to_back {
                                let tr = 1.0 - dst[3];
                                for ch in 0..4 {
                                    dst[ch] += tr * src[ch];
                                }
                            } else {
                                let tr = 1.0 - alpha;
                                for ch in 0..4 {
                                    dst[ch] = src[ch] + tr * dst[ch];
                                }
                            }
                        }
                        n
                    })
                    .sum();
                ctx.samples.fetch_add(count, Ordering::Relaxed);
            }
        }
        // The last slice's light update would feed no later slice.
        if k + 1 < plan.slices {
            ctx.light_slice(&mut light, c, &poly);
        }
    }
    let pixels = acc
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32])
        .collect();
    let samples = ctx.samples.load(Ordering::Relaxed);
    (Framelet { rect, pixels }, PassStats { samples })
}
