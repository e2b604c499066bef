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
    /// The closed density intervals over which the opacity is exactly 0
    /// (maximal runs of control-point densities whose A is 0, reaching
    /// `±∞` at the table's ends), for [`Self::transparent`].
    zero: Vec<(f64, f64)>,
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
        // Where A is exactly 0 (the alpha curve's own runs of zero points;
        // the other curves' points inside a run change nothing).
        let zero = tf.curves[3].zero_runs();
        Classifier {
            xs,
            base,
            slope,
            start,
            zero,
        }
    }

    /// Whether every density in `[lo, hi]` has zero opacity: whether the
    /// range lies in a run of control points of zero opacity (or beyond
    /// the first or last such point), where A evaluates to 0 exactly.
    /// That is `max_alpha(lo, hi) ≤ 0` (the tests compare them) in two
    /// compares a run instead of the segment search: the per-brick test
    /// took 1.3 ms of each Visible Human frame's set-up.
    pub fn transparent(&self, lo: f64, hi: f64) -> bool {
        self.zero.iter().any(|&(a, b)| a <= lo && hi <= b)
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

    /// The tables of the AVX-512 kernels: see [`Fine`].
    pub fn fine(&self) -> Fine {
        // The finest power-of-two binning up to 2^16 with at most one
        // segment start strictly inside any bin; past that the kernels
        // step through the starts (`exact` false).
        let mut bins = 4096usize;
        let inside = |bins: usize| {
            let mut count = vec![0u8; bins];
            for &x in &self.xs {
                let v = x * bins as f64;
                let b = v.floor();
                if b >= 0.0 && b < bins as f64 && v > b {
                    count[b as usize] = count[b as usize].saturating_add(1);
                }
            }
            count.iter().all(|&c| c <= 1)
        };
        while !inside(bins) && bins < 1 << 16 {
            bins *= 2;
        }
        let exact = inside(bins);
        let n = self.xs.len();
        let (start, next): (Vec<i32>, Vec<f64>) = (0..bins)
            .map(|b| {
                let lo = b as f64 / bins as f64;
                let s = self.xs.partition_point(|&x| x <= lo);
                (s as i32, self.xs.get(s).copied().unwrap_or(f64::INFINITY))
            })
            .unzip();
        let mut ends = self.xs.clone();
        ends.push(f64::INFINITY);
        // Segment 0 lies below the first start (constant); segment s ≥ 1
        // is [xs[s−1], xs[s]).
        let line = |c: usize| -> (Vec<f64>, Vec<f64>) {
            std::iter::once((self.base[0][c], 0.0))
                .chain((0..n).map(|j| {
                    let s = self.slope[j][c];
                    (self.base[j][c] - s * self.xs[j], s)
                }))
                .unzip()
        };
        let lines: [(Vec<f64>, Vec<f64>); 4] = std::array::from_fn(line);
        // The in-register tables of segments `s0..=s1`, for densities
        // clamped to `[lo, hi]`.
        let few_of = |s0: usize, s1: usize, lo: f64, hi: f64| {
            let n = s1 + 1 - s0;
            (n <= 32).then(|| {
                let pad = |v: &[f64], fill: f64| -> [f64; 32] {
                    std::array::from_fn(|i| v[s0..=s1].get(i).copied().unwrap_or(fill))
                };
                // The last kept segment reaches to +∞ (no end compared).
                let mut kept_ends = pad(&ends, f64::INFINITY);
                kept_ends[n - 1] = f64::INFINITY;
                // A channel of one value over all kept segments.
                let constant = std::array::from_fn(|c| {
                    let (c0, slope) = (&lines[c].0[s0..=s1], &lines[c].1[s0..=s1]);
                    (slope.iter().all(|&s| s == 0.0) && c0.iter().all(|&v| v == c0[0]))
                        .then_some(c0[0])
                });
                Box::new(Few {
                    segments: n,
                    wide: n > 16,
                    ends: kept_ends,
                    c0: std::array::from_fn(|c| pad(&lines[c].0, 0.0)),
                    slope: std::array::from_fn(|c| pad(&lines[c].1, 0.0)),
                    lo,
                    hi,
                    constant,
                })
            })
        };
        let few = few_of(0, n, f64::NEG_INFINITY, f64::INFINITY);
        // The runs of segments of zero opacity at either end.
        let zero = |s: usize| lines[3].0[s] == 0.0 && lines[3].1[s] == 0.0;
        let below = (0..ends.len()).take_while(|&s| zero(s)).last();
        let above = (0..ends.len()).rev().take_while(|&s| zero(s)).last();
        // What a sample the kernels classify can fall in: a density at or
        // above the zero run below and under the zero run above. Clamped
        // to the first and last control point (the curves are constant
        // beyond them), the constant end segments drop out too: segment
        // 1 holds `xs[0]` and segment n − 1 reaches `xs[n − 1]`, where its
        // line takes the last point's value up to rounding.
        let s0 = below.map_or(1, |b| b + 1).max(1);
        let s1 = above.map_or(n - 1, |a| a.saturating_sub(1)).min(n - 1);
        let shown = if n >= 2 && s0 <= s1 {
            few_of(s0, s1, self.xs[0], self.xs[n - 1])
        } else {
            few.clone()
        };
        Fine {
            few,
            bins,
            start,
            next,
            exact,
            zero_below: below.map_or(f64::NEG_INFINITY, |s| ends[s]),
            zero_above: above.map_or(f64::INFINITY, |s| {
                if s == 0 {
                    f64::NEG_INFINITY
                } else {
                    ends[s - 1]
                }
            }),
            ends,
            c0: lines.clone().map(|l| l.0),
            slope: lines.map(|l| l.1),
            shown,
        }
    }

    /// Channel `c` (0–3: R, G, B, A) at each segment start and its slope.
    pub fn channel_tables(&self, c: usize) -> (Vec<f64>, Vec<f64>) {
        (
            self.base.iter().map(|b| b[c]).collect(),
            self.slope.iter().map(|s| s[c]).collect(),
        )
    }

    /// The largest opacity over densities `[lo, hi]`: the curve is linear
    /// between control points, so it is attained at an end or a point
    /// (the tests' definition of [`Self::transparent`]).
    #[cfg(test)]
    pub fn max_alpha(&self, lo: f64, hi: f64) -> f64 {
        let mut m = self.alpha(lo).max(self.alpha(hi));
        // The points inside lie after lo's segment start: found by the
        // segment table, not a walk over every point (a brick's test, each
        // frame's set-up).
        let first = if lo < self.xs[0] {
            0
        } else {
            self.segment(lo).0 + 1
        };
        for (&x, b) in self.xs[first..].iter().zip(&self.base[first..]) {
            if x >= hi {
                break;
            }
            m = m.max(b[3]);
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

/// The curves for the AVX-512 kernels: a sample of density `d` finds its
/// segment by two lookups in bin `⌊d·bins⌋` (the segment at the bin's low
/// end, and the next segment start above it), and each channel is then
/// `c0[s] + slope[s]·d`, one line per segment (the same line as
/// [`Classifier::rgba`]'s up to rounding).
#[derive(Debug, Clone)]
pub struct Fine {
    /// Bins over `[0, 1]` (a power of two, so `d·bins` is exact).
    pub bins: usize,
    /// Per bin `b`, the segment holding `b/bins`: the number of segment
    /// starts at or below it.
    pub start: Vec<i32>,
    /// Per bin, the first segment start above `b/bins` (`+∞`: none).
    pub next: Vec<f64>,
    /// Whether every bin holds at most one start strictly inside it (then
    /// `start + (d ≥ next)` is the segment); otherwise the kernels step on
    /// through `ends`.
    pub exact: bool,
    /// Per segment `s`, where it ends (the start of `s + 1`; `+∞` last).
    pub ends: Vec<f64>,
    /// The opacity is exactly 0 below `zero_below` and at or above
    /// `zero_above` (`−∞`, `+∞`: no such run), so the kernels drop those
    /// samples before classifying them.
    pub zero_below: f64,
    pub zero_above: f64,
    /// Per channel (R, G, B, A) and segment, the line `c0 + slope·d`.
    pub c0: [Vec<f64>; 4],
    pub slope: [Vec<f64>; 4],
    /// With at most 32 segments, the same tables padded to 32 entries,
    /// small enough for in-register lookups (permutes instead of gathers).
    pub few: Option<Box<Few>>,
    /// The in-register tables of only the segments a classified sample can
    /// fall in (density in `[zero_below, zero_above)`, clamped to the
    /// first and last control point), where those are at most 32: fewer
    /// compares and permutes a sample for the AVX2 kernels (on the CT
    /// head's curves 6 segments instead of 9).
    pub shown: Option<Box<Few>>,
}

/// The tables of at most 32 segments, each padded to 32 entries (`ends`
/// with `+∞`), for lookups by permutes of register pairs.
#[derive(Debug, Clone)]
pub struct Few {
    /// How many segments there are (at most 32).
    pub segments: usize,
    /// More than 16 segments (lookups need both register pairs).
    pub wide: bool,
    /// Where each segment ends, as [`Fine::ends`].
    pub ends: [f64; 32],
    /// Per channel, the lines of [`Fine::c0`] and [`Fine::slope`].
    pub c0: [[f64; 32]; 4],
    pub slope: [[f64; 32]; 4],
    /// Densities are clamped to `[lo, hi]` before the lookups (`±∞` for
    /// all segments; else the curves are constant beyond).
    pub lo: f64,
    pub hi: f64,
    /// Per channel, its one value where it is constant over these
    /// segments (so its lookups can be left out).
    pub constant: [Option<f64>; 4],
}

impl Fine {
    /// The segment of density `d` (what the kernels compute in lanes).
    pub fn segment(&self, d: f64) -> usize {
        let b = (d * self.bins as f64).clamp(0.0, self.bins as f64 - 1.0) as usize;
        let mut s = self.start[b] as usize + usize::from(d >= self.next[b]);
        while d >= self.ends[s] {
            s += 1;
        }
        s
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
        // And it is the largest of the opacities at the ends and at every
        // control point strictly inside, for ranges that start and end on,
        // beside and between the points (outside [0, 1] too).
        let xs: Vec<f64> = tf
            .curves
            .iter()
            .flat_map(|c| c.points().iter().map(|p| p.0))
            .collect();
        let mut ends: Vec<f64> = (-2..=42).map(|i| i as f64 / 40.0).collect();
        for &x in &xs {
            ends.extend([x, x - 1e-12, x + 1e-12]);
        }
        for &lo in &ends {
            for &hi in ends.iter().filter(|&&hi| hi >= lo) {
                let inside = xs.iter().filter(|&&x| x > lo && x < hi);
                let want = inside.fold(c.alpha(lo).max(c.alpha(hi)), |m, &x| m.max(c.alpha(x)));
                assert_eq!(c.max_alpha(lo, hi), want, "[{lo}, {hi}]");
            }
        }
        // The lines of the AVX-512 tables give the same values.
        let f = c.fine();
        assert!(f.exact);
        // Opacity 0 up to 0.2 (the first alpha point), none at the top.
        assert_eq!((f.zero_below, f.zero_above), (0.2, f64::INFINITY));
        for i in 0..=1000 {
            let d = i as f64 / 1000.0 * 1.2 - 0.1;
            if d < f.zero_below || d >= f.zero_above {
                assert_eq!(c.alpha(d), 0.0, "d = {d}");
            }
        }
        for i in 0..=10_000 {
            let d = i as f64 / 10_000.0;
            let s = f.segment(d);
            for k in 0..4 {
                let v = f.c0[k][s] + f.slope[k][s] * d;
                assert!((v - c.rgba(d)[k]).abs() < 1e-12, "d = {d}, channel {k}");
            }
        }
        // The shown tables: of the 9 segments (8 control-point densities),
        // those from the opacity's first point 0.2 to the last point 1.0,
        // and their lines give the curves' values from 0.2 on, beyond 1
        // too (clamped).
        let few = f.few.as_deref().unwrap();
        let shown = f.shown.as_deref().unwrap();
        assert_eq!((few.segments, shown.segments), (9, 5));
        assert_eq!(shown.ends[..5], [0.25, 0.3, 0.5, 0.7, f64::INFINITY]);
        assert_eq!((shown.lo, shown.hi), (0.0, 1.0));
        // Blue is 0.4 everywhere; red and green vary where samples are
        // classified.
        assert_eq!(shown.constant, [None, None, Some(0.4), None]);
        assert_eq!(few.constant, [None, None, Some(0.4), None]);
        for i in 0..=10_000 {
            let d = 0.2 + i as f64 / 10_000.0;
            let dc = d.clamp(shown.lo, shown.hi);
            let s = shown.ends[..shown.segments - 1]
                .iter()
                .filter(|&&e| e <= dc)
                .count();
            for k in 0..4 {
                let v = shown.c0[k][s] + shown.slope[k][s] * dc;
                assert!((v - c.rgba(d)[k]).abs() < 1e-12, "d = {d}, channel {k}");
            }
        }
    }

    #[test]
    fn transparent_is_max_alpha_at_most_zero() {
        let opacities = [
            vec![(0.2, 0.0), (0.25, 1.0), (0.7, 0.1)],
            // The CT head's: zero below 0.12, a plateau, back to zero at
            // one point, then up.
            vec![
                (0.0, 0.0),
                (0.12, 0.0),
                (0.16, 0.004),
                (0.3, 0.004),
                (0.38, 0.0),
                (0.42, 0.15),
                (1.0, 0.5),
            ],
            vec![(0.1, 0.5), (0.4, 0.0), (0.6, 0.0), (0.9, 0.3)],
            vec![(0.3, 0.7), (0.8, 0.0)],
            vec![(0.5, 0.0)],
            vec![(0.5, 0.25)],
        ];
        for a in opacities {
            let tf = TransferFunction {
                curves: [
                    Curve::new(vec![(0.1, 0.2), (0.5, 0.9)]).unwrap(),
                    Curve::new(vec![(0.0, 1.0), (0.35, 0.0), (1.0, 0.5)]).unwrap(),
                    Curve::constant(0.4),
                    Curve::new(a.clone()).unwrap(),
                ],
            };
            let c = Classifier::new(&tf);
            let mut ends: Vec<f64> = (-2..=42).map(|i| i as f64 / 40.0).collect();
            for &x in &c.xs {
                // The points, beside them and the floats next to them.
                let (below, above) = (x.next_down(), x.next_up());
                ends.extend([x, x - 1e-12, x + 1e-12, below, above]);
            }
            let mut zero = 0;
            for &lo in &ends {
                for &hi in ends.iter().filter(|&&hi| hi >= lo) {
                    let want = c.max_alpha(lo, hi) <= 0.0;
                    assert_eq!(c.transparent(lo, hi), want, "{a:?}: [{lo}, {hi}]");
                    zero += usize::from(want);
                }
            }
            // Ranges of zero opacity exactly where a point has it (all
            // but the last curve).
            assert_eq!(zero > 0, a.iter().any(|p| p.1 == 0.0), "{a:?}");
        }
    }

    #[test]
    fn fine_tables_find_close_starts() {
        // Two starts 1e-6 apart: no binning up to 2^16 separates them.
        let tf = TransferFunction {
            curves: [
                Curve::new(vec![(0.3, 0.0), (0.5, 1.0)]).unwrap(),
                Curve::new(vec![(0.300001, 1.0), (0.6, 0.0)]).unwrap(),
                Curve::constant(0.4),
                Curve::new(vec![(0.2, 0.0), (0.3000005, 1.0), (0.7, 0.1)]).unwrap(),
            ],
        };
        let c = Classifier::new(&tf);
        let f = c.fine();
        assert!(!f.exact);
        for i in 0..=20_000 {
            let d = 0.29995 + i as f64 * 1e-8;
            let s = f.segment(d);
            for k in 0..4 {
                let v = f.c0[k][s] + f.slope[k][s] * d;
                assert!((v - c.rgba(d)[k]).abs() < 1e-9, "d = {d}, channel {k}");
            }
        }
    }
}
