//! Where a region lands on the screen: the projection of world points to
//! pixel coordinates and the framelet's rectangle, shared by every
//! renderer so that their framelets cover the same pixels.

use crate::Region;
use tvr_composite::Rect;
use tvr_scene::DVec3;
use tvr_slicing::{box_corners, Plan};

/// Inclusive pixel or texel bounds `[x0, x1] × [y0, y1]`.
#[derive(Debug, Clone, Copy)]
pub struct Bounds {
    /// First column.
    pub x0: usize,
    /// Last column.
    pub x1: usize,
    /// First row.
    pub y0: usize,
    /// Last row.
    pub y1: usize,
}

/// Bounds of points given in continuous pixel/texel coordinates (centre of
/// `i` at `i`), grown by one for rounding, within `[0, w) × [0, h)`.
pub fn bounds_of(pts: impl Iterator<Item = (f64, f64)>, w: usize, h: usize) -> Option<Bounds> {
    let lo = |v: f64| (v.floor() - 1.0).max(0.0) as usize;
    let hi = |v: f64, n: usize| ((v.ceil() + 1.0).max(0.0) as usize).min(n - 1);
    bounds_by(pts, w, h, lo, hi)
}

/// The pixels (texels) whose centres lie in the bounding box of points
/// given as in [`bounds_of`], to a millionth of a pixel: for the spans,
/// where the points are corners of boxes grown by a hair already and each
/// sample projects onto its own pixel's centre. (One pixel more on each
/// side visited empty bricks for nothing.)
pub fn tight_bounds_of(
    pts: impl Iterator<Item = (f64, f64)>,
    w: usize,
    h: usize,
) -> Option<Bounds> {
    let lo = |v: f64| (v - 1e-6).ceil().max(0.0) as usize;
    let hi = |v: f64, n: usize| ((v + 1e-6).floor().max(0.0) as usize).min(n - 1);
    bounds_by(pts, w, h, lo, hi).filter(|b| b.x0 <= b.x1 && b.y0 <= b.y1)
}

/// [`bounds_of`] with the rounding of its edges given: `lo` for the first
/// pixel, `hi` for the last.
fn bounds_by(
    pts: impl Iterator<Item = (f64, f64)>,
    w: usize,
    h: usize,
    lo: impl Fn(f64) -> usize,
    hi: impl Fn(f64, usize) -> usize,
) -> Option<Bounds> {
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
pub fn project(plan: &Plan, pts: &[DVec3]) -> Option<Vec<(f64, f64)>> {
    let to = Projector::new(plan);
    pts.iter().map(|&p| to.point(p)).collect()
}

/// The camera's projection with its constants taken once: `tan` of the
/// half field of view for every corner was most of the 3.4–3.9 ms that
/// the eye spans' boxes took a Visible Human frame.
pub struct Projector {
    eye: DVec3,
    basis: tvr_scene::Basis,
    /// `tan(fov_y/2)`, and that times `W/H`.
    t: f64,
    tw: f64,
    w: f64,
    h: f64,
}

impl Projector {
    /// The projection of `plan`'s camera.
    pub fn new(plan: &Plan) -> Projector {
        let cam = &plan.camera;
        let t = cam.tan_half_fov();
        let (w, h) = (cam.width as f64, cam.height as f64);
        Projector {
            eye: plan.eye,
            basis: plan.basis,
            t,
            tw: t * w / h,
            w,
            h,
        }
    }

    /// [`project`] of one point.
    #[inline]
    pub fn point(&self, p: DVec3) -> Option<(f64, f64)> {
        let b = &self.basis;
        let d = p - self.eye;
        let z = d.dot(b.f);
        if z <= 1e-9 {
            return None;
        }
        let a = d.dot(b.r) / z / self.tw;
        let bb = d.dot(b.u) / z / self.t;
        Some((
            (a + 1.0) * 0.5 * self.w - 0.5,
            (1.0 - bb) * 0.5 * self.h - 0.5,
        ))
    }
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
