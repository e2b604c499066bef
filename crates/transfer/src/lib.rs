//! The four transfer curves (R, G, B, A) of translucentvr: reading and
//! writing the seed's `.curve` files, exact evaluation, and the automatic
//! transfer function for volumes given without curves.
//!
//! A curve is piecewise linear in density, constant beyond its first and last
//! control point; it is evaluated exactly at the interpolated density
//! (post-classification). The A curve is the opacity of one sample taken at a
//! spacing of one voxel (docs/design.md, optical model).

use std::path::Path;
pub use tvr_error::{FileError, Result};

/// One piecewise-linear curve: control points `(x, y)` with `x` strictly
/// increasing, both in `[0, 1]`, at least one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    points: Vec<(f64, f64)>,
}

impl Curve {
    /// A curve from control points; the error says which rule is broken
    /// (`what` names where the points came from).
    pub fn new(points: Vec<(f64, f64)>) -> std::result::Result<Curve, String> {
        if points.is_empty() {
            return Err("a curve needs at least one control point".into());
        }
        for (i, &(x, y)) in points.iter().enumerate() {
            if !(0.0..=1.0).contains(&x) || !(0.0..=1.0).contains(&y) {
                return Err(format!(
                    "control point {} ({x}, {y}) lies outside [0, 1]",
                    i + 1
                ));
            }
            if i > 0 && x <= points[i - 1].0 {
                return Err(format!(
                    "control point {} has x = {x}, not greater than the previous x = {}",
                    i + 1,
                    points[i - 1].0
                ));
            }
        }
        Ok(Curve { points })
    }

    /// A constant curve.
    pub fn constant(y: f64) -> Curve {
        Curve {
            points: vec![(0.0, y.clamp(0.0, 1.0))],
        }
    }

    /// The control points.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// The ranges `[a, b]` of density where the curve is exactly 0: each run
    /// of consecutive control points with `y = 0` (linear between them),
    /// open to `−∞`/`+∞` where the run holds the first/last point (the
    /// curve is constant beyond its ends). A range `[lo, hi]` lies where
    /// the curve is 0 iff some run holds it: the empty-space test of every
    /// renderer, in two compares a run.
    pub fn zero_runs(&self) -> Vec<(f64, f64)> {
        let p = &self.points;
        let last = p.len() - 1;
        let mut runs = Vec::new();
        let mut j = 0;
        while j <= last {
            if p[j].1 != 0.0 {
                j += 1;
                continue;
            }
            let first = j;
            while j < last && p[j + 1].1 == 0.0 {
                j += 1;
            }
            let lo = if first == 0 {
                f64::NEG_INFINITY
            } else {
                p[first].0
            };
            let hi = if j == last { f64::INFINITY } else { p[j].0 };
            runs.push((lo, hi));
            j += 1;
        }
        runs
    }

    /// The curve's value at density `d`:
    /// `y_i + (y_{i+1} − y_i)·(d − x_i)/(x_{i+1} − x_i)` on `[x_i, x_{i+1}]`,
    /// `y_0` below `x_0`, `y_last` above `x_last`.
    pub fn eval(&self, d: f64) -> f64 {
        let p = &self.points;
        let (x0, y0) = p[0];
        if d <= x0 {
            return y0;
        }
        let (xn, yn) = p[p.len() - 1];
        if d >= xn {
            return yn;
        }
        // First point with x > d; d lies in [p[i-1].x, p[i].x).
        let i = p.partition_point(|&(x, _)| x <= d);
        let (xa, ya) = p[i - 1];
        let (xb, yb) = p[i];
        ya + (yb - ya) * (d - xa) / (xb - xa)
    }

    /// Parses a `.curve` file's text: one `x y` per line, `#` comments and
    /// blank lines ignored. Errors name `path` and the line.
    pub fn parse(text: &str, path: &Path) -> Result<Curve> {
        let mut points = Vec::new();
        let mut lines = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let mut it = line.split_whitespace();
            let (Some(xs), Some(ys), None) = (it.next(), it.next(), it.next()) else {
                return Err(FileError::at_line(
                    path,
                    n + 1,
                    format!("expected two numbers `x y`, found `{line}`"),
                ));
            };
            let num = |s: &str| {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        FileError::at_line(path, n + 1, format!("`{s}` is not a number"))
                    })
            };
            points.push((num(xs)?, num(ys)?));
            lines.push(n + 1);
        }
        if points.is_empty() {
            return Err(FileError::new(path, "curve file has no control points"));
        }
        Curve::new(points.clone()).map_err(|msg| {
            // Point to the line of the first offending point.
            let bad = (0..points.len())
                .find(|&i| {
                    let (x, y) = points[i];
                    !(0.0..=1.0).contains(&x)
                        || !(0.0..=1.0).contains(&y)
                        || (i > 0 && x <= points[i - 1].0)
                })
                .unwrap_or(0);
            FileError::at_line(path, lines[bad], msg)
        })
    }

    /// Reads a `.curve` file.
    pub fn read(path: &Path) -> Result<Curve> {
        let bytes = tvr_error::read_text_file(path, "curve file")?;
        let text = std::str::from_utf8(&bytes).map_err(|_| {
            FileError::new(path, "is not a text file (curve files are `x y` lines)")
        })?;
        Curve::parse(text, path)
    }

    /// The file text [`Curve::parse`] reads back exactly (`{:?}` prints the
    /// shortest decimal that round-trips an `f64`).
    pub fn to_text(&self, channel: &str) -> String {
        let mut s =
            format!("# {channel} transfer curve: one control point \"density value\" per line\n");
        for &(x, y) in &self.points {
            s.push_str(&format!("{x:?} {y:?}\n"));
        }
        s
    }
}

/// The four curves, evaluated together.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    /// R, G, B, A in that order.
    pub curves: [Curve; 4],
}

/// Names of the four channels, in curve order.
pub const CHANNELS: [&str; 4] = ["Red", "Green", "Blue", "Alpha"];

impl TransferFunction {
    /// `(R, G, B, A)` at density `d`.
    pub fn eval(&self, d: f64) -> [f64; 4] {
        [
            self.curves[0].eval(d),
            self.curves[1].eval(d),
            self.curves[2].eval(d),
            self.curves[3].eval(d),
        ]
    }

    /// The automatic transfer function for a volume given without curves,
    /// from the histogram `hist` of its densities over `[0, 1]` (equal bins).
    ///
    /// The rule: Otsu's threshold `t` of the histogram splits background
    /// from object; opacity is 0 up to `t`, rises linearly to 0.3 at `q`, the
    /// 99th percentile of the densities above `t` (at least `t + 0.05`,
    /// at most 1), and stays 0.3 beyond; colour is a warm ivory ramp, darker
    /// at `t` and brighter at `q`, so that structure shows under the shadows.
    pub fn automatic(hist: &[u64]) -> TransferFunction {
        let nb = hist.len().max(1);
        let t = otsu(hist).clamp(0.0, 0.9);
        // 99th percentile of the voxels above t.
        let first = ((t * nb as f64).ceil() as usize).min(nb - 1);
        let above: u64 = hist[first..].iter().sum();
        let mut q = 1.0;
        if above > 0 {
            let mut acc = 0u64;
            for (i, &c) in hist.iter().enumerate().skip(first) {
                acc += c;
                if acc as f64 >= 0.99 * above as f64 {
                    q = (i + 1) as f64 / nb as f64;
                    break;
                }
            }
        }
        let q = q.clamp(t + 0.05, 1.0);
        let ramp = |lo: f64, hi: f64| {
            let mut p = vec![(t, lo), (q, hi)];
            if t > 0.0 {
                p.insert(0, (0.0, lo));
            }
            if q < 1.0 {
                p.push((1.0, hi));
            }
            Curve { points: p }
        };
        let mut alpha = vec![(t, 0.0), (q, 0.3)];
        if t > 0.0 {
            alpha.insert(0, (0.0, 0.0));
        }
        if q < 1.0 {
            alpha.push((1.0, 0.3));
        }
        TransferFunction {
            curves: [
                ramp(0.85, 1.0),
                ramp(0.55, 0.95),
                ramp(0.35, 0.85),
                Curve { points: alpha },
            ],
        }
    }
}

/// Otsu's threshold of a histogram over `[0, 1]`, as a density: the bin edge
/// that maximises the between-class variance.
pub fn otsu(hist: &[u64]) -> f64 {
    let nb = hist.len();
    let total: f64 = hist.iter().map(|&c| c as f64).sum();
    if nb < 2 || total == 0.0 {
        return 0.5;
    }
    let centre = |i: usize| (i as f64 + 0.5) / nb as f64;
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| c as f64 * centre(i))
        .sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    // Edges of equal best variance form a plateau where a gap separates the
    // classes; its middle is the most robust choice.
    let (mut best, mut first_edge, mut last_edge) = (-1.0f64, 0.5, 0.5);
    for (i, &count) in hist.iter().enumerate().take(nb - 1) {
        w0 += count as f64;
        sum0 += count as f64 * centre(i);
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / w1;
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        let edge = (i + 1) as f64 / nb as f64;
        if between > best * (1.0 + 1e-12) {
            best = between;
            first_edge = edge;
            last_edge = edge;
        } else if between >= best * (1.0 - 1e-12) {
            last_edge = edge;
        }
    }
    0.5 * (first_edge + last_edge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_is_piecewise_linear_and_constant_outside() {
        let c = Curve::new(vec![(0.2, 0.1), (0.6, 0.5), (0.8, 0.0)]).unwrap();
        assert_eq!(c.eval(0.0), 0.1);
        assert_eq!(c.eval(0.2), 0.1);
        assert!((c.eval(0.4) - 0.3).abs() < 1e-15);
        assert_eq!(c.eval(0.6), 0.5);
        assert!((c.eval(0.7) - 0.25).abs() < 1e-15);
        assert_eq!(c.eval(1.0), 0.0);
        assert_eq!(Curve::constant(0.7).eval(0.3), 0.7);
    }

    #[test]
    fn parse_reads_seed_curve() {
        let text = "# comment\n0.0 0.0\n\n0.5 1.0 # inline\n1 0.25\n";
        let c = Curve::parse(text, Path::new("A.curve")).unwrap();
        assert_eq!(c.points(), &[(0.0, 0.0), (0.5, 1.0), (1.0, 0.25)]);
        let back = Curve::parse(&c.to_text("Alpha"), Path::new("x")).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn parse_errors_name_file_and_line() {
        let p = Path::new("R.curve");
        let e = Curve::parse("0 0\n0.5 abc\n", p).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.to_string().starts_with("R.curve:2:"), "{e}");
        let e = Curve::parse("0 0\n0.5 1\n0.5 0.2\n", p).unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(e.message.contains("not greater"), "{}", e.message);
        let e = Curve::parse("# only a comment\n\n", p).unwrap_err();
        assert!(e.message.contains("no control points"));
        let e = Curve::parse("0 0\n1.5 0\n", p).unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = Curve::parse("0 0 0\n", p).unwrap_err();
        assert_eq!(e.line, Some(1));
        assert!(Curve::parse("0 nan\n", p).is_err());
    }

    #[test]
    fn otsu_splits_two_peaks() {
        let mut h = vec![0u64; 100];
        h[5] = 1000;
        h[70] = 300;
        let t = otsu(&h);
        assert!(t > 0.06 && t <= 0.70, "t = {t}");
        let tf = TransferFunction::automatic(&h);
        assert_eq!(tf.eval(0.05)[3], 0.0);
        assert!(tf.eval(0.705)[3] > 0.2);
        for c in &tf.curves {
            Curve::new(c.points().to_vec()).unwrap();
        }
    }

    #[test]
    fn automatic_is_valid_on_degenerate_histograms() {
        for h in [vec![0u64; 256], vec![5u64; 1], {
            let mut v = vec![0u64; 256];
            v[255] = 9;
            v
        }] {
            let tf = TransferFunction::automatic(&h);
            for c in &tf.curves {
                Curve::new(c.points().to_vec()).unwrap();
            }
        }
    }
}
