//! The scalar reference renderer: docs/design.md's optical model written out
//! literally in double precision, one loop per slice over every pixel and
//! every light texel, no clipping, no threads. Slow by design; the tests
//! hold the production passes to it.

use tvr_scene::DVec3;
use tvr_slicing::Plan;
use tvr_transfer::TransferFunction;
use tvr_volume::Densities;

use crate::Shading;

/// Trilinear, clamp-to-edge density at texture coordinate `u`, as a sum of
/// the eight weighted neighbours.
fn density(vol: &Densities, u: DVec3) -> f64 {
    let n = vol.dims;
    let mut base = [0isize; 3];
    let mut frac = [0f64; 3];
    for a in 0..3 {
        let x = u[a] * n[a] as f64 - 0.5; // voxel centres at (i + ½)/n
        base[a] = x.floor() as isize;
        frac[a] = x - x.floor();
    }
    let mut sum = 0.0;
    for corner in 0..8 {
        let mut w = 1.0;
        let mut idx = [0usize; 3];
        for a in 0..3 {
            let hi = (corner >> a) & 1 == 1;
            w *= if hi { frac[a] } else { 1.0 - frac[a] };
            let i = base[a] + hi as isize;
            idx[a] = i.clamp(0, n[a] as isize - 1) as usize;
        }
        sum += w * vol.at(idx[0], idx[1], idx[2]) as f64;
    }
    sum
}

/// Bilinear lookup of `light` at `p`, indices clamped to `[0, R − 1]`.
fn lookup(plan: &Plan, light: &[f64], p: DVec3) -> f64 {
    let f = &plan.light;
    let r = f.res as f64;
    let s = (p.dot(f.e_x) + f.a) * r / (2.0 * f.a) - 0.5;
    let t = (p.dot(f.e_y) + f.a) * r / (2.0 * f.a) - 0.5;
    let at = |i: f64, j: f64| {
        let i = (i as isize).clamp(0, f.res as isize - 1) as usize;
        let j = (j as isize).clamp(0, f.res as isize - 1) as usize;
        light[i + f.res * j]
    };
    let (s0, t0) = (s.floor(), t.floor());
    let (fs, ft) = (s - s0, t - t0);
    (1.0 - fs) * (1.0 - ft) * at(s0, t0)
        + fs * (1.0 - ft) * at(s0 + 1.0, t0)
        + (1.0 - fs) * ft * at(s0, t0 + 1.0)
        + fs * ft * at(s0 + 1.0, t0 + 1.0)
}

fn inside(u: DVec3) -> bool {
    (0..3).all(|a| (0.0..=1.0).contains(&u[a]))
}

/// Separable Gaussian of `sigma` texels, truncated at `⌈3σ⌉`, clamp-to-edge.
pub(crate) fn blur(light: &mut [f64], res: usize, sigma: f64) {
    let rad = (3.0 * sigma).ceil() as isize;
    if rad <= 0 {
        return;
    }
    let norm: f64 = (-rad..=rad)
        .map(|i| (-((i * i) as f64) / (2.0 * sigma * sigma)).exp())
        .sum();
    let g = |i: isize| (-((i * i) as f64) / (2.0 * sigma * sigma)).exp() / norm;
    let cl = |i: isize| i.clamp(0, res as isize - 1) as usize;
    for pass in 0..2 {
        let src = light.to_vec();
        for j in 0..res {
            for i in 0..res {
                let mut acc = 0.0;
                for o in -rad..=rad {
                    acc += g(o)
                        * if pass == 0 {
                            src[cl(i as isize + o) + res * j]
                        } else {
                            src[i + res * cl(j as isize + o)]
                        };
                }
                light[i + res * j] = acc;
            }
        }
    }
}

/// Renders the whole volume: premultiplied RGBA, `H × W`, row 0 the top.
pub fn render(
    plan: &Plan,
    vol: &Densities,
    tf: &TransferFunction,
    shading: Shading,
) -> Vec<[f64; 4]> {
    let cam = &plan.camera;
    let (w, h) = (cam.width, cam.height);
    let res = plan.light.res;
    let mut eye_buf = vec![[0.0f64; 4]; w * h];
    let mut light = vec![1.0f64; res * res];
    let delta = plan.spacing; // Δ
    let vox = plan.voxel_spacing; // δ
    let u_of = |p: DVec3| p / plan.size + DVec3::splat(0.5); // u = p/s + ½
    for k in 0..plan.slices {
        let c = plan.plane(k); // c_k = c_max − (k + ½)Δ
                               // Eye pass: slice k drawn with T_k.
        for y in 0..h {
            for x in 0..w {
                let dir = cam.ray_dir(&plan.basis, x, y);
                let dh = dir.dot(plan.h);
                let t = (c - plan.eye.dot(plan.h)) / dh;
                if t <= 0.0 {
                    continue; // behind the eye
                }
                let p = plan.eye + t * dir;
                let u = u_of(p);
                if !inside(u) {
                    continue;
                }
                let [r, g, b, a] = tf.eval(density(vol, u));
                // α' = 1 − (1 − A)^(Δ_eye/δ), Δ_eye = Δ/|dir·h|
                let alpha = 1.0 - (1.0 - a).powf(delta / dh.abs() / vox);
                let tk = lookup(plan, &light, p);
                let shade = alpha * (shading.ambient + shading.diffuse * tk);
                let src = [shade * r, shade * g, shade * b, alpha];
                let dst = eye_buf[x + w * y];
                eye_buf[x + w * y] = if plan.front_to_back {
                    std::array::from_fn(|ch| dst[ch] + (1.0 - dst[3]) * src[ch])
                // dst over src
                } else {
                    std::array::from_fn(|ch| src[ch] + (1.0 - alpha) * dst[ch]) // src over dst
                };
            }
        }
        // Light pass: T_{k+1} = T_k·(1 − α'_light).
        for j in 0..res {
            for i in 0..res {
                let q = plan.light.texel_centre(i, j);
                let p = q + plan.l * ((c - q.dot(plan.h)) / plan.l.dot(plan.h));
                let u = u_of(p);
                if !inside(u) {
                    continue;
                }
                let a = tf.eval(density(vol, u))[3];
                let alpha = 1.0 - (1.0 - a).powf(delta / plan.l.dot(plan.h) / vox);
                light[i + res * j] *= 1.0 - alpha;
            }
        }
        if shading.scattering > 0.0 {
            // σ = s·√(Δ/(l·h)) in world units, over the texel size 2a/R.
            let sigma = shading.scattering * (delta / plan.l.dot(plan.h)).sqrt()
                / (2.0 * plan.light.a / res as f64);
            blur(&mut light, res, sigma);
        }
    }
    eye_buf
}
