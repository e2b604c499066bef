//! The half-angle slicing plan of one frame (Kniss et al. 2002, as fixed by
//! docs/design.md): the half vector and the eye's compositing order, the global
//! slice planes every rank shares, and the light buffer's frame. Everything
//! here is decided in double precision from normalised vectors, so every
//! renderer and every rank slices alike.

use tvr_scene::{Basis, Camera, DVec3};

/// The light buffer's plane: through the origin, perpendicular to `l`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightFrame {
    /// Unit direction toward the light.
    pub l: DVec3,
    /// First in-plane axis, `e_x = e_y × l`.
    pub e_x: DVec3,
    /// Second in-plane axis, `e_y = normalize(w − (w·l)·l)`.
    pub e_y: DVec3,
    /// Half-width of the covered square `[−a, a]²`.
    pub a: f64,
    /// Resolution `R` of the `R × R` map.
    pub res: usize,
}

impl LightFrame {
    /// The frame for light direction `l` (unit) over the box `[−s/2, s/2]`:
    /// `w = (0, 1, 0)`, or `(0, 0, 1)` if `|l_y| > 0.99`; `a` is the largest
    /// `|p·e_x|` or `|p·e_y|` over the 8 corners `p`.
    pub fn new(l: DVec3, size: DVec3, res: usize) -> LightFrame {
        let w = if l.y.abs() > 0.99 { DVec3::Z } else { DVec3::Y };
        let e_y = (w - w.dot(l) * l).normalize();
        let e_x = e_y.cross(l);
        let a = corners(size)
            .iter()
            .map(|p| p.dot(e_x).abs().max(p.dot(e_y).abs()))
            .fold(0.0f64, f64::max);
        LightFrame {
            l,
            e_x,
            e_y,
            a,
            res,
        }
    }

    /// Centre of texel `(i, j)`:
    /// `q = (−a + (i + ½)·2a/R)·e_x + (−a + (j + ½)·2a/R)·e_y`.
    pub fn texel_centre(&self, i: usize, j: usize) -> DVec3 {
        let step = 2.0 * self.a / self.res as f64;
        (-self.a + (i as f64 + 0.5) * step) * self.e_x
            + (-self.a + (j as f64 + 0.5) * step) * self.e_y
    }

    /// Continuous texel coordinates of a lookup at `p`:
    /// `s = (p·e_x + a)·R/(2a) − ½`, `t = (p·e_y + a)·R/(2a) − ½`.
    pub fn coords(&self, p: DVec3) -> (f64, f64) {
        let k = self.res as f64 / (2.0 * self.a);
        (
            (p.dot(self.e_x) + self.a) * k - 0.5,
            (p.dot(self.e_y) + self.a) * k - 0.5,
        )
    }

    /// World units per texel, `2a/R`.
    pub fn texel_size(&self) -> f64 {
        2.0 * self.a / self.res as f64
    }
}

/// The 8 corners of the box `[−s/2, s/2]`.
pub fn corners(size: DVec3) -> [DVec3; 8] {
    box_corners(-0.5 * size, 0.5 * size)
}

/// The 8 corners of the box `[lo, hi]`; bit 0, 1, 2 of the index picks
/// `hi` along x, y, z.
pub fn box_corners(lo: DVec3, hi: DVec3) -> [DVec3; 8] {
    std::array::from_fn(|n| {
        DVec3::new(
            if n & 1 == 0 { lo.x } else { hi.x },
            if n & 2 == 0 { lo.y } else { hi.y },
            if n & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// The slicing plan of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The camera.
    pub camera: Camera,
    /// Its frame.
    pub basis: Basis,
    /// Eye position.
    pub eye: DVec3,
    /// Physical size `s` of the box, `max(s) = 1`.
    pub size: DVec3,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// `δ = min(s_i / n_i)`: the spacing at which the A curve is an opacity.
    pub voxel_spacing: f64,
    /// From the volume toward the eye, `v = −f`.
    pub v: DVec3,
    /// Toward the light.
    pub l: DVec3,
    /// The half vector: `normalize(v + l)` if `v·l ≥ 0`, else `normalize(l − v)`.
    pub h: DVec3,
    /// True when the eye composites front to back (`v·l ≥ 0`).
    pub front_to_back: bool,
    /// Largest projection of a box corner on `h`.
    pub c_max: f64,
    /// Smallest projection of a box corner on `h`.
    pub c_min: f64,
    /// Number of slices `N`.
    pub slices: usize,
    /// Slice spacing along `h`, `Δ = (c_max − c_min)/N`.
    pub spacing: f64,
    /// The light buffer's frame.
    pub light: LightFrame,
}

impl Plan {
    /// The plan for `camera`, world light direction `l` (any length, not
    /// zero), a box of size `size` holding `dims` voxels, `slices` slices and
    /// an `R × R` light buffer.
    pub fn new(
        camera: &Camera,
        l: DVec3,
        size: [f64; 3],
        dims: [usize; 3],
        slices: usize,
        shadow_res: usize,
    ) -> Plan {
        let basis = camera.basis();
        let size = DVec3::from(size);
        let l = l.normalize();
        let v = -basis.f;
        let front_to_back = v.dot(l) >= 0.0;
        let h = if front_to_back {
            (v + l).normalize()
        } else {
            (l - v).normalize()
        };
        let proj = corners(size).map(|p| p.dot(h));
        let c_max = proj.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let c_min = proj.iter().cloned().fold(f64::INFINITY, f64::min);
        let voxel_spacing = (0..3)
            .map(|i| size[i] / dims[i] as f64)
            .fold(f64::INFINITY, f64::min);
        Plan {
            camera: *camera,
            basis,
            eye: camera.eye(),
            size,
            dims,
            voxel_spacing,
            v,
            l,
            h,
            front_to_back,
            c_max,
            c_min,
            slices,
            spacing: (c_max - c_min) / slices as f64,
            light: LightFrame::new(l, size, shadow_res),
        }
    }

    /// The plane of slice `k`, `c_k = c_max − (k + ½)·Δ`; slice 0 is nearest
    /// the light.
    pub fn plane(&self, k: usize) -> f64 {
        self.c_max - (k as f64 + 0.5) * self.spacing
    }

    /// `l · h` (always positive).
    pub fn l_dot_h(&self) -> f64 {
        self.l.dot(self.h)
    }

    /// Exponent of the light's opacity correction, `Δ/(l·h)/δ`:
    /// `α'_light = 1 − (1 − A)^exponent`.
    pub fn light_exponent(&self) -> f64 {
        self.spacing / self.l_dot_h() / self.voxel_spacing
    }

    /// Exponent of the eye's opacity correction along ray `dir`,
    /// `Δ/|dir·h|/δ`.
    pub fn eye_exponent(&self, dir: DVec3) -> f64 {
        self.spacing / dir.dot(self.h).abs() / self.voxel_spacing
    }

    /// Where the light ray through texel centre `q` meets slice plane `c`:
    /// `q + l·(c − q·h)/(l·h)`.
    pub fn light_sample(&self, q: DVec3, c: f64) -> DVec3 {
        q + self.l * ((c - q.dot(self.h)) / self.l_dot_h())
    }

    /// The polygon where slice plane `c` cuts the whole box (its vertices,
    /// in no particular order; empty when the plane misses the box).
    pub fn slice_polygon(&self, c: f64) -> Vec<DVec3> {
        box_slice_polygon(-0.5 * self.size, 0.5 * self.size, self.h, c)
    }
}

/// The area of a convex polygon given by its vertices in any order, lying
/// in a plane with unit normal `h`.
pub fn polygon_area(points: &[DVec3], h: DVec3) -> f64 {
    if points.len() < 3 {
        return 0.0;
    }
    let c = points.iter().fold(DVec3::ZERO, |a, &p| a + p) / points.len() as f64;
    let ax = (points[0] - c).normalize_or_zero();
    let ay = h.cross(ax);
    let mut ang: Vec<(f64, DVec3)> = points
        .iter()
        .map(|&p| ((p - c).dot(ay).atan2((p - c).dot(ax)), p))
        .collect();
    ang.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut area = 0.0;
    for i in 0..ang.len() {
        let (a, b) = (ang[i].1 - c, ang[(i + 1) % ang.len()].1 - c);
        area += 0.5 * a.cross(b).dot(h);
    }
    area.abs()
}

/// The vertices where the plane `x·h = c` cuts the box `[lo, hi]` (no
/// particular order; empty when it misses).
pub fn box_slice_polygon(lo: DVec3, hi: DVec3, h: DVec3, c: f64) -> Vec<DVec3> {
    let corner = box_corners(lo, hi);
    let mut out = Vec::new();
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            if a & bit != 0 {
                continue;
            }
            let (pa, pb) = (corner[a], corner[a | bit]);
            let (da, db) = (pa.dot(h) - c, pb.dot(h) - c);
            if (da <= 0.0 && db >= 0.0) || (da >= 0.0 && db <= 0.0) {
                let t = if da == db { 0.0 } else { da / (da - db) };
                out.push(pa + t * (pb - pa));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use tvr_scene::{Light, LightDir};

    fn plan_for(light: DVec3, az: f64) -> Plan {
        let cam = Camera {
            azimuth: az,
            ..Camera::default()
        };
        let l = Light {
            dir: LightDir::Camera(light),
            ..Light::default()
        }
        .world_dir(&cam);
        Plan::new(&cam, l, [1.0, 0.5, 0.25], [64, 32, 16], 100, 64)
    }

    #[test]
    fn half_vector_cases() {
        // Light beside the eye: front to back, h between v and l.
        let p = plan_for(DVec3::new(-0.4, 0.6, 1.0), 0.0);
        assert!(p.front_to_back);
        assert!(p.h.dot(p.v) > 0.0 && p.h.dot(p.l) > 0.0);
        // Light behind the volume: back to front, h toward the light, away from the eye.
        let p = plan_for(DVec3::new(0.3, 0.2, -1.0), 30.0);
        assert!(!p.front_to_back);
        assert!(p.h.dot(p.v) < 0.0 && p.h.dot(p.l) > 0.0);
        assert!((p.h.length() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn slices_span_the_box() {
        let p = plan_for(DVec3::new(-0.4, 0.6, 1.0), 20.0);
        assert!((p.plane(0) - (p.c_max - 0.5 * p.spacing)).abs() < 1e-15);
        assert!((p.plane(p.slices - 1) - (p.c_min + 0.5 * p.spacing)).abs() < 1e-12);
        assert!((p.voxel_spacing - 1.0 / 64.0).abs() < 1e-15);
        // Every slice's polygon lies on its plane and inside the box.
        for k in [0, 50, 99] {
            let poly = p.slice_polygon(p.plane(k));
            assert!(poly.len() >= 3);
            for q in poly {
                assert!((q.dot(p.h) - p.plane(k)).abs() < 1e-12);
                assert!(q.x.abs() <= 0.5 + 1e-12 && q.y.abs() <= 0.25 + 1e-12);
            }
        }
    }

    #[test]
    fn light_frame_is_orthonormal_and_covers_the_box() {
        for l in [DVec3::new(0.3, 0.5, 0.8), DVec3::new(0.0, 1.0, 0.05)] {
            let f = LightFrame::new(l.normalize(), DVec3::new(1.0, 0.8, 0.6), 32);
            assert!(f.e_x.dot(f.e_y).abs() < 1e-12);
            assert!(f.e_x.dot(f.l).abs() < 1e-12 && f.e_y.dot(f.l).abs() < 1e-12);
            for p in corners(DVec3::new(1.0, 0.8, 0.6)) {
                let (s, t) = f.coords(p);
                assert!((-0.5 - 1e-9..=31.5 + 1e-9).contains(&s));
                assert!((-0.5 - 1e-9..=31.5 + 1e-9).contains(&t));
            }
            // A texel centre maps back to its own index.
            let (s, t) = f.coords(f.texel_centre(3, 7));
            assert!((s - 3.0).abs() < 1e-9 && (t - 7.0).abs() < 1e-9);
        }
    }

    #[test]
    fn polygon_area_of_a_box_section() {
        // The plane z = 0 cuts the unit cube in a unit square.
        let p = box_slice_polygon(DVec3::splat(-0.5), DVec3::splat(0.5), DVec3::Z, 0.0);
        assert!((polygon_area(&p, DVec3::Z) - 1.0).abs() < 1e-12);
        // A diagonal plane through the centre: a rectangle 1 × √2.
        let h = DVec3::new(1.0, 0.0, 1.0).normalize();
        let p = box_slice_polygon(DVec3::splat(-0.5), DVec3::splat(0.5), h, 0.0);
        assert!((polygon_area(&p, h) - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn light_sample_lies_on_plane() {
        let p = plan_for(DVec3::new(-0.4, 0.6, 1.0), 45.0);
        let q = p.light.texel_centre(10, 20);
        let x = p.light_sample(q, p.plane(30));
        assert!((x.dot(p.h) - p.plane(30)).abs() < 1e-12);
        // And on the light ray through q.
        let d = x - q;
        assert!(d.cross(p.l).length() < 1e-12);
    }
}
