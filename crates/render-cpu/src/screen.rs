//! The screen side of a region: each framelet row's rays and per-pixel
//! opacity-correction exponents, and the pixels each row of each slice
//! visits (the eye spans, from the non-empty bricks' boxes).

use crate::context::Ctx;
use crate::spans::{row_spans, RowSpans};
use tvr_frame::screen::{tight_bounds_of, Projector};
use tvr_scene::DVec3;
use tvr_slicing::Plan;

/// The rays of one pixel row: pixel `x` of the image (column `x − column`
/// of the row) looks along the unnormalised `d0 + x·dx`, which
/// [`tvr_scene::Camera::ray_dir`] normalises.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RayRow {
    pub d0: DVec3,
    pub dx: DVec3,
    pub column: usize,
}

impl<'a> Ctx<'a> {
    /// Per pixel row and slice, the pixels to visit.
    pub(crate) fn eye_spans(&self) -> Option<RowSpans> {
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
}

/// Whether this CPU runs the AVX2 + FMA builds of the row loops.
#[cfg(target_arch = "x86_64")]
static HAS_AVX2: std::sync::LazyLock<bool> = std::sync::LazyLock::new(|| {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
});

/// The per-pixel exponents `Δ/|dir·h|/δ` of one framelet row of rays
/// (pixel `i` of `out` in column `r.column + i`).
pub(crate) fn eye_exponents(plan: &Plan, r: &RayRow, out: &mut [f32]) {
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
