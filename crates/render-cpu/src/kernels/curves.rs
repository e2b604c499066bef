//! The four transfer curves as the kernels evaluate them, in `f32`: each
//! segment's start `x_s`, the channels' values there `c_s` and slopes
//! `m_s`, so `c(d) = c_s + m_s·(d − x_s)` ([`optics::curve`]); a segment
//! found by compares against at most 15 ends in registers (up to 16
//! segments that a classified sample can fall in, looked up by permutes),
//! or by the fine binning's table gathers.

use super::lanes::Lanes;
use super::optics;
use crate::classify::Fine;

/// The in-register form: up to 16 segments.
#[derive(Debug, Clone)]
pub(crate) struct Shown {
    segments: usize,
    /// Where segment `i` ends (`+∞` past the last).
    ends: [f32; 16],
    /// Per segment, its start `x`, and per channel value and slope there.
    x: [f32; 16],
    c: [[f32; 16]; 4],
    m: [[f32; 16]; 4],
    /// Densities are clamped to `[lo, hi]` first (the curves are constant
    /// beyond).
    lo: f32,
    hi: f32,
    /// A channel constant over these segments, with its value.
    constant: [Option<f32>; 4],
}

/// The curves' tables.
#[derive(Debug, Clone)]
pub(crate) struct Curves {
    /// The opacity is 0 below `zero_below` and at or above `zero_above`.
    pub zero_below: f32,
    pub zero_above: f32,
    shown: Option<Shown>,
    bins: usize,
    start: Vec<i32>,
    next: Vec<f32>,
    exact: bool,
    ends: Vec<f32>,
    x: Vec<f32>,
    c: [Vec<f32>; 4],
    m: [Vec<f32>; 4],
}

/// A sample's segment: an index into [`Shown`] or into the gather tables,
/// with the density (clamped for [`Shown`]).
#[derive(Clone, Copy)]
pub(crate) struct Seg<L: Lanes> {
    s: L::I,
    d: L::F,
    x: L::F,
}

impl Curves {
    /// From the classifier's fine tables (lines `c0 + slope·d` per
    /// segment, in `f64`): each line's value at its segment's start.
    pub(crate) fn new(f: &Fine) -> Curves {
        let n = f.ends.len();
        // Segment s ≥ 1 starts at ends[s − 1]; segment 0 is constant (any x).
        let start_of = |s: usize| if s == 0 { 0.0 } else { f.ends[s - 1] };
        let at = |c: usize, s: usize, x: f64| f.c0[c][s] + f.slope[c][s] * x;
        let x: Vec<f32> = (0..n).map(|s| start_of(s) as f32).collect();
        let c = std::array::from_fn(|ch| (0..n).map(|s| at(ch, s, start_of(s)) as f32).collect());
        let m = std::array::from_fn(|ch| f.slope[ch].iter().map(|&v| v as f32).collect());
        let shown = f.shown.as_deref().filter(|w| w.segments <= 16).map(|w| {
            let k = w.segments;
            // The start of kept segment i: the end of i − 1; the first
            // kept one's line is evaluated from its own end (any point
            // of the line will do; one in the segment keeps it exact).
            let xs: Vec<f64> = (0..k)
                .map(|i| match i {
                    0 if k > 1 => w.ends[0],
                    0 => w.lo.clamp(0.0, 1.0),
                    _ => w.ends[i - 1],
                })
                .collect();
            let pad = |v: &dyn Fn(usize) -> f64, fill: f32| -> [f32; 16] {
                std::array::from_fn(|i| if i < k { v(i) as f32 } else { fill })
            };
            Shown {
                segments: k,
                ends: pad(&|i| w.ends[i], f32::INFINITY),
                x: pad(&|i| xs[i], 0.0),
                c: std::array::from_fn(|ch| pad(&|i| w.c0[ch][i] + w.slope[ch][i] * xs[i], 0.0)),
                m: std::array::from_fn(|ch| pad(&|i| w.slope[ch][i], 0.0)),
                lo: w.lo.max(f32::MIN as f64) as f32,
                hi: w.hi.min(f32::MAX as f64) as f32,
                constant: w.constant.map(|c| c.map(|v| v as f32)),
            }
        });
        Curves {
            zero_below: f.zero_below as f32,
            zero_above: f.zero_above as f32,
            shown,
            bins: f.bins,
            start: f.start.clone(),
            next: f.next.iter().map(|&v| v as f32).collect(),
            exact: f.exact,
            ends: f.ends.iter().map(|&v| v as f32).collect(),
            x,
            c,
            m,
        }
    }

    /// Lanes of `m` whose density may have non-zero opacity (outside the
    /// zero runs at either end).
    #[inline(always)]
    pub(crate) fn may_show<L: Lanes>(&self, l: L, d: L::F, m: L::M) -> L::M {
        let m = l.and(m, l.ge(d, l.splat(self.zero_below)));
        l.and(m, l.lt(d, l.splat(self.zero_above)))
    }

    /// The segment of densities `d` (lanes of `m`).
    #[inline(always)]
    pub(crate) fn segment<L: Lanes>(&self, l: L, d: L::F, m: L::M) -> Seg<L> {
        if let Some(w) = &self.shown {
            let d = l.min(l.max(d, l.splat(w.lo)), l.splat(w.hi));
            let mut s = l.splat_i(0);
            for &end in &w.ends[..w.segments - 1] {
                s = l.inc_i(s, l.ge(d, l.splat(end)));
            }
            return Seg {
                s,
                d,
                x: l.lut16(&w.x, s),
            };
        }
        let top = self.bins as f32 - 1.0;
        // `max` gives its second operand for NaN: every bin is in range.
        let b = l.min(
            l.max(l.mul(d, l.splat(self.bins as f32)), l.splat(0.0)),
            l.splat(top),
        );
        let bin = l.to_i(b);
        // SAFETY: `bin` lies in `0..bins`, the length of `start` and
        // `next`; segments stay below `ends.len()` (its last is +∞, which
        // no density reaches), the length of every table.
        unsafe {
            let start = l.gather_i(self.start.as_ptr(), bin, m);
            let next = l.gather(self.next.as_ptr(), bin, m);
            let mut s = l.inc_i(start, l.and(m, l.ge(d, next)));
            if !self.exact {
                loop {
                    let end = l.gather(self.ends.as_ptr(), s, m);
                    let up = l.and(m, l.ge(d, end));
                    if !l.any(up) {
                        break;
                    }
                    s = l.inc_i(s, up);
                }
            }
            Seg {
                s,
                d,
                x: l.gather(self.x.as_ptr(), s, m),
            }
        }
    }

    /// Channel `c` (R, G, B, A) at the densities of segment `s` (lanes of
    /// `m`, those [`Self::segment`] was given): [`optics::curve`].
    #[inline(always)]
    pub(crate) fn channel<L: Lanes>(&self, l: L, c: usize, s: Seg<L>, m: L::M) -> L::F {
        if let Some(w) = &self.shown {
            if let Some(v) = w.constant[c] {
                return l.splat(v);
            }
            let (cs, ms) = (l.lut16(&w.c[c], s.s), l.lut16(&w.m[c], s.s));
            return optics::curve(l, s.d, s.x, cs, ms);
        }
        // SAFETY: `s.s` comes from `segment` with the same lanes: an index
        // of every table.
        unsafe {
            let cs = l.gather(self.c[c].as_ptr(), s.s, m);
            let ms = l.gather(self.m[c].as_ptr(), s.s, m);
            optics::curve(l, s.d, s.x, cs, ms)
        }
    }
}
