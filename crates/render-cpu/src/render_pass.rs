//! Pass 2: the region drawn into a framelet in blocks of slices, the eye
//! pass of a block beside the light updates of the next one (the ring of
//! light buffers, [`crate::ring`]).

use crate::context::{on_worker, own_bricks, rows_per_task, Ctx, Kern};
use crate::field::Field;
use crate::kernels::{BlockSlice, EyeRow, Pixels, MAX_BLOCK};
use crate::light::LightBuffer;
use crate::options::{Options, PassStats};
use crate::ring::{Ring, Touched};
use crate::screen::{eye_exponents, RayRow};
use crate::{Region, Shading};
use rayon::prelude::*;
use std::sync::atomic::Ordering;
use tvr_composite::Framelet;
use tvr_frame::screen::{bounds_of, project, screen_rect, Bounds};
use tvr_slicing::Plan;

impl<'a> Ctx<'a> {
    /// The eye kernel's view of this context for one row.
    pub(crate) fn eye_kernel(&self, ray: RayRow) -> Option<(&Kern, EyeRow<'_>)> {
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
        if let Some((kern, e)) = self.eye_kernel(ray).filter(|_| list.len() <= MAX_BLOCK) {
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
    let ((mut acc, ring), (exps, (spans, light_spans))) = rayon::join(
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
    // The light buffers T_j of two blocks (see `Ring`).
    let first = slices.start;
    let mut ring = Ring::new(ring, first);
    let slot = ring.slots();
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
    // The first block's buffers before it.
    let pro = lights(first, block - 1);
    let mut outs = ring.take(pro.start + 1..pro.end + 1);
    let (bufs, stale) = ring.parts();
    update(pro.clone(), bufs.get(first), &mut outs, stale);
    ring.put(pro.start + 1, outs);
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
        let mut outs = ring.take(next.start + 1..next.end + 1);
        let (bufs, stale) = ring.parts();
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
                        |j| bufs.get(k0 + j),
                        eye_h,
                    )
                })
                .sum();
            ctx.samples.fetch_add(count, Ordering::Relaxed);
        };
        if next.is_empty() {
            eye();
        } else {
            let src = bufs.get(next.start);
            rayon::join(eye, || update(next.clone(), src, &mut outs, stale));
        }
        ring.put(next.start + 1, outs);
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
    (
        Framelet { rect, pixels },
        PassStats { samples },
        ring.into_held(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Simd;
    use tvr_scene::DVec3;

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
            front: None,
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
