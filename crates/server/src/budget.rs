//! The work bound of one frame: before a frame starts, its cost is
//! estimated from the last frame's, and a frame that would take longer
//! than the policy's `max_frame_ms` is rendered with fewer slices and a
//! smaller light buffer (and says so), so that no view the page accepts
//! holds the render loop for minutes.
//!
//! The estimate is a cost model, not a prediction to the millisecond: its
//! job is to tell a 0.2 s frame from a 20-minute one. A frame's work is
//!
//! `u = n · (W·H + R²·(1 + b))`
//!
//! for `n` slices, a `W × H` image (the eye pass touches each pixel once a
//! slice) and an `R × R` light buffer (the light pass likewise), where the
//! scattering blur adds `b = 2·(2·⌈3σ⌉ + 1)` taps a texel (two separable
//! passes) of width `σ = s·√(Δ/(l·h))·R/(2a)` texels (docs/design.md,
//! forward scattering), taken with the slice spacing `Δ = √3/n` and the
//! light frame's half-size `a = √3/2` of a unit volume, `l·h = 1`. The
//! milliseconds per unit come from the last frame rendered.

/// The work units of a frame (see the module's formula).
pub fn units(
    width: usize,
    height: usize,
    slices: usize,
    shadow_res: usize,
    scattering: f64,
) -> f64 {
    let n = slices.max(1) as f64;
    let r = shadow_res as f64;
    let taps = if scattering > 0.0 {
        let a = 3f64.sqrt() / 2.0;
        let sigma = scattering * (3f64.sqrt() / n).sqrt() * r / (2.0 * a);
        2.0 * (2.0 * (3.0 * sigma).ceil() + 1.0)
    } else {
        0.0
    };
    n * ((width * height) as f64 + r * r * (1.0 + taps))
}

/// What a frame is rendered with after the bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    /// Slices to render.
    pub slices: usize,
    /// Light-buffer resolution to render.
    pub shadow_res: usize,
    /// Why they are fewer than asked, or empty when they are not.
    pub note: String,
}

/// The slices and light buffer of a `width × height` frame asked at
/// `slices` and `shadow_res`, reduced until its estimate at `ms_per_unit`
/// is at most `max_ms`: the light buffer halves (not below 64) while it
/// is the larger term, else the slices shrink in proportion (not below
/// 16), then the light buffer again (not below 16).
pub fn fit(
    width: usize,
    height: usize,
    slices: usize,
    shadow_res: usize,
    scattering: f64,
    ms_per_unit: f64,
    max_ms: f64,
) -> Fitted {
    let est = |s: usize, r: usize| units(width, height, s, r, scattering) * ms_per_unit;
    let asked = est(slices, shadow_res);
    let (mut s, mut r) = (slices, shadow_res);
    while est(s, r) > max_ms {
        let e = est(s, r);
        // The light term a slice, at this slice count (the blur's width
        // depends on the slice spacing).
        let light = units(0, 0, s, r, scattering) / s as f64;
        if light > (width * height) as f64 && r > 64 {
            r = (r / 2).max(64);
        } else if s > 16 {
            let scaled = (s as f64 * max_ms / e).floor() as usize;
            s = scaled.clamp(16, s - 1);
        } else if r > 16 {
            r = (r / 2).max(16);
        } else {
            break;
        }
    }
    let note = if (s, r) == (slices, shadow_res) {
        String::new()
    } else {
        format!(
            "this view at {slices} slices and a {shadow_res}² light buffer would take about {} s: \
             rendered at {s} slices and {r}² to stay under {} s",
            fmt_s(asked),
            fmt_s(max_ms)
        )
    };
    Fitted {
        slices: s,
        shadow_res: r,
        note,
    }
}

/// Seconds of `ms`, to two significant figures at most.
fn fmt_s(ms: f64) -> String {
    let s = ms / 1e3;
    if s >= 10.0 {
        format!("{s:.0}")
    } else {
        format!("{s:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_work_is_linear_in_slices_without_scattering() {
        assert_eq!(units(4, 2, 3, 2, 0.0), 3.0 * (8.0 + 4.0));
        assert_eq!(units(4, 2, 6, 2, 0.0), 2.0 * units(4, 2, 3, 2, 0.0));
        // Scattering adds the blur's taps to each light texel.
        assert!(units(4, 2, 3, 64, 1.0) > units(4, 2, 3, 64, 0.0) * 2.0);
    }

    #[test]
    fn a_cheap_frame_is_left_alone() {
        let f = fit(512, 512, 300, 512, 0.0, 1e-6, 5000.0);
        assert_eq!((f.slices, f.shadow_res, f.note.as_str()), (300, 512, ""));
    }

    #[test]
    fn a_huge_frame_is_fitted_under_the_bound() {
        // The view: 8192 slices, a 4096² light buffer, scattering
        // 10, at the cost of a normal frame (300 slices, 512², 150 ms).
        let c = 150.0 / units(512, 512, 300, 512, 0.0);
        let asked = units(512, 512, 8192, 4096, 10.0) * c;
        assert!(asked > 60_000.0, "{asked} ms");
        let f = fit(512, 512, 8192, 4096, 10.0, c, 5000.0);
        assert!(units(512, 512, f.slices, f.shadow_res, 10.0) * c <= 5000.0);
        // The blur of a 4096² map dominates: the light buffer gives way.
        assert!(f.shadow_res < 4096, "{f:?}");
        assert!(f.slices >= 16 && f.shadow_res >= 16, "{f:?}");
        assert!(f.note.contains("8192 slices") && f.note.contains("under 5.0 s"));
    }
}
