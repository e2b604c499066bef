//! Post-classification: the four curves merged into one table of linear
//! segments, so a sample finds its segment once for all channels. It
//! reproduces `Curve::eval` up to float rounding (no quantised lookup).

use tvr_transfer::TransferFunction;

/// The transfer function as segments between the union of all curves'
/// control-point densities.
#[derive(Debug, Clone)]
pub struct Classifier {
    /// Segment start densities, increasing; segment `j` is `[xs[j], xs[j+1])`.
    xs: Vec<f64>,
    /// RGBA at `xs[j]`.
    base: Vec<[f64; 4]>,
    /// RGBA slope on segment `j` (zero on the last, constant, one).
    slope: Vec<[f64; 4]>,
    /// For bin `b` of `[0, 1]` in `LUT` bins, the segment holding `b/LUT`:
    /// a starting point, so finding a segment takes a step or two.
    start: Vec<u16>,
}

/// Bins of the segment-finding table.
const LUT: usize = 4096;

impl Classifier {
    /// Builds the table of `tf`.
    pub fn new(tf: &TransferFunction) -> Classifier {
        let mut xs: Vec<f64> = tf
            .curves
            .iter()
            .flat_map(|c| c.points().iter().map(|p| p.0))
            .collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        let base: Vec<[f64; 4]> = xs.iter().map(|&x| tf.eval(x)).collect();
        let slope = (0..xs.len())
            .map(|j| {
                if j + 1 < xs.len() {
                    let w = xs[j + 1] - xs[j];
                    std::array::from_fn(|c| (base[j + 1][c] - base[j][c]) / w)
                } else {
                    [0.0; 4]
                }
            })
            .collect();
        let start = (0..LUT)
            .map(|b| {
                let d = b as f64 / LUT as f64;
                xs.partition_point(|&x| x <= d).saturating_sub(1) as u16
            })
            .collect();
        Classifier {
            xs,
            base,
            slope,
            start,
        }
    }

    /// The segment `j` with `xs[j] ≤ d < xs[j+1]` (0 below `xs[0]`) and
    /// `d − xs[j]` (0 below `xs[0]`, so the value is constant there).
    #[inline(always)]
    fn segment(&self, d: f64) -> (usize, f64) {
        if d <= self.xs[0] {
            return (0, 0.0);
        }
        let b = ((d * LUT as f64) as usize).min(LUT - 1);
        let mut j = self.start[b] as usize;
        while j + 1 < self.xs.len() && self.xs[j + 1] <= d {
            j += 1;
        }
        (j, d - self.xs[j])
    }

    /// The opacity as tables for gathers: segment starts with a trailing
    /// `+∞`, the opacity at each start, its slope, and the segment-finding
    /// table (`LUT` bins over `[0, 1]`).
    pub fn alpha_tables(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<i32>) {
        let mut xs = self.xs.clone();
        xs.push(f64::INFINITY);
        let (alpha0, slope) = self.channel_tables(3);
        (
            xs,
            alpha0,
            slope,
            self.start.iter().map(|&j| j as i32).collect(),
        )
    }

    /// Channel `c` (0–3: R, G, B, A) at each segment start and its slope.
    pub fn channel_tables(&self, c: usize) -> (Vec<f64>, Vec<f64>) {
        (
            self.base.iter().map(|b| b[c]).collect(),
            self.slope.iter().map(|s| s[c]).collect(),
        )
    }

    /// The largest opacity over densities `[lo, hi]`: the curve is linear
    /// between control points, so it is attained at an end or a point.
    pub fn max_alpha(&self, lo: f64, hi: f64) -> f64 {
        let mut m = self.alpha(lo).max(self.alpha(hi));
        for (j, &x) in self.xs.iter().enumerate() {
            if x > lo && x < hi {
                m = m.max(self.base[j][3]);
            }
        }
        m
    }

    /// Opacity A at density `d`.
    #[inline(always)]
    pub fn alpha(&self, d: f64) -> f64 {
        let (j, t) = self.segment(d);
        self.base[j][3] + self.slope[j][3] * t
    }

    /// `(R, G, B, A)` at density `d`.
    #[inline(always)]
    pub fn rgba(&self, d: f64) -> [f64; 4] {
        let (j, t) = self.segment(d);
        let (b, s) = (&self.base[j], &self.slope[j]);
        [
            b[0] + s[0] * t,
            b[1] + s[1] * t,
            b[2] + s[2] * t,
            b[3] + s[3] * t,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tvr_transfer::Curve;

    #[test]
    fn matches_curve_eval() {
        let tf = TransferFunction {
            curves: [
                Curve::new(vec![(0.1, 0.2), (0.5, 0.9)]).unwrap(),
                Curve::new(vec![(0.0, 1.0), (0.3, 0.0), (1.0, 0.5)]).unwrap(),
                Curve::constant(0.4),
                Curve::new(vec![(0.2, 0.0), (0.25, 1.0), (0.7, 0.1)]).unwrap(),
            ],
        };
        let c = Classifier::new(&tf);
        for i in 0..=1000 {
            let d = i as f64 / 1000.0;
            let (a, b) = (c.rgba(d), tf.eval(d));
            for k in 0..4 {
                assert!((a[k] - b[k]).abs() < 1e-12, "d = {d}, channel {k}");
            }
            assert!((c.alpha(d) - b[3]).abs() < 1e-12);
        }
        // Exactly at control points and just around them.
        for &(x, _) in tf.curves[3].points() {
            for d in [x, x - 1e-12, x + 1e-12] {
                assert!((c.alpha(d) - tf.eval(d)[3]).abs() < 1e-12, "d = {d}");
            }
        }
        // The opacity is zero exactly where max_alpha says so.
        assert_eq!(c.max_alpha(0.0, 0.2), 0.0);
        assert!(c.max_alpha(0.0, 0.2 + 1e-9) > 0.0);
        assert_eq!(c.max_alpha(0.24, 0.26), 1.0);
    }
}
