//! The densities as a frame holds them: one copy, in the fewest bytes that
//! hold every density exactly (`docs/design.md`, "Memory"). Integer data
//! over an integer range `lo..hi` have densities `d = q/levels` with the
//! integer numerator `q = clamp(v − lo, 0, levels)` and `levels = hi − lo`,
//! so 8-bit data keep one byte a voxel and 16-bit data two; anything else
//! is `f32` densities. The conversion is made in place where the stored
//! type allows (no second copy of the volume), on all cores.

use crate::{Densities, FileError, Result, Samples, Volume};
use rayon::prelude::*;

/// Densities in `[0, 1]`, `i` fastest, as numerators of a common
/// denominator where they are exactly that, else as `f32`.
#[derive(Debug, Clone, PartialEq)]
pub enum Quantised {
    /// `d = q/levels`, `1 ≤ levels ≤ 255`.
    U8 {
        /// Voxels along x, y, z.
        dims: [usize; 3],
        /// The numerators.
        q: Vec<u8>,
        /// Their denominator.
        levels: f64,
    },
    /// `d = q/levels`, `1 ≤ levels ≤ 65535`.
    U16 {
        /// Voxels along x, y, z.
        dims: [usize; 3],
        /// The numerators.
        q: Vec<u16>,
        /// Their denominator.
        levels: f64,
    },
    /// Any densities (float data, a range that is not integer, or a
    /// caller's own densities).
    F32(Densities),
}

impl From<Densities> for Quantised {
    fn from(d: Densities) -> Quantised {
        Quantised::F32(d)
    }
}

/// `d = q·(1/levels)` rounded to `f32`: the same arithmetic as
/// [`Volume::densities`] (`(v − lo)·(1/(hi − lo))`), so both give the
/// same `f32` density of a voxel.
#[inline]
pub fn density_of(q: f64, levels: f64) -> f32 {
    (q * (1.0 / levels)) as f32
}

impl Quantised {
    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        match self {
            Quantised::U8 { dims, .. } | Quantised::U16 { dims, .. } => *dims,
            Quantised::F32(d) => d.dims,
        }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        match self {
            Quantised::U8 { q, .. } => q.len(),
            Quantised::U16 { q, .. } => q.len(),
            Quantised::F32(d) => d.data.len(),
        }
    }

    /// True when there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The denominator of the numerators (`None`: `f32` densities).
    pub fn levels(&self) -> Option<f64> {
        match self {
            Quantised::U8 { levels, .. } | Quantised::U16 { levels, .. } => Some(*levels),
            Quantised::F32(_) => None,
        }
    }

    /// Density of voxel `i`, as [`Volume::densities`] gives it.
    #[inline]
    pub fn density(&self, i: usize) -> f32 {
        match self {
            Quantised::U8 { q, levels, .. } => density_of(q[i] as f64, *levels),
            Quantised::U16 { q, levels, .. } => density_of(q[i] as f64, *levels),
            Quantised::F32(d) => d.data[i],
        }
    }

    /// The densities as `f32`, a copy (for what needs them so: tests,
    /// and renderers without a narrower form).
    pub fn to_densities(&self) -> Densities {
        let data = match self {
            Quantised::F32(d) => d.data.clone(),
            _ => (0..self.len())
                .into_par_iter()
                .map(|i| self.density(i))
                .collect(),
        };
        Densities {
            dims: self.dims(),
            data,
        }
    }

    /// The 256-bin density histogram (bin `⌊256·d⌋`, the top one closed)
    /// of the voxels in the rows `rows` (ranges of voxel indices), on all
    /// cores.
    pub fn histogram(&self, rows: &[std::ops::Range<usize>]) -> Vec<u64> {
        // Per numerator its bin, once, rather than a division a voxel.
        let table = |levels: f64, n: usize| -> Vec<u8> {
            (0..n)
                .map(|q| bin(density_of(q as f64, levels)) as u8)
                .collect()
        };
        match self {
            Quantised::U8 { q, levels, .. } => {
                let t = table(*levels, 256);
                count_bins(rows, |i| t[q[i] as usize] as usize)
            }
            Quantised::U16 { q, levels, .. } => {
                let t = table(*levels, 65536);
                count_bins(rows, |i| t[q[i] as usize] as usize)
            }
            Quantised::F32(d) => count_bins(rows, |i| bin(d.data[i])),
        }
    }
}

/// The 256-bin histogram of the voxels `i` in `rows`, voxel `i` in bin
/// `bin(i)`, on all cores.
fn count_bins(rows: &[std::ops::Range<usize>], bin: impl Fn(usize) -> usize + Sync) -> Vec<u64> {
    rows.par_iter()
        .fold(
            || vec![0u64; 256],
            |mut h, r| {
                for i in r.clone() {
                    h[bin(i)] += 1;
                }
                h
            },
        )
        .reduce(
            || vec![0u64; 256],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                a
            },
        )
}

/// The histogram bin of density `d`: `⌊256·d⌋`, at most 255.
#[inline]
pub fn bin(d: f32) -> usize {
    ((d * 256.0) as usize).min(255)
}

/// A `Vec<i8>` as the `Vec<u8>` of the same bytes, without a copy.
fn unsigned8(v: Vec<i8>) -> Vec<u8> {
    let mut v = std::mem::ManuallyDrop::new(v);
    // SAFETY: i8 and u8 have the same size and alignment and every bit
    // pattern is valid for both; the allocation is handed over whole.
    unsafe { Vec::from_raw_parts(v.as_mut_ptr() as *mut u8, v.len(), v.capacity()) }
}

/// A `Vec<i16>` as the `Vec<u16>` of the same bytes, without a copy.
fn unsigned16(v: Vec<i16>) -> Vec<u16> {
    let mut v = std::mem::ManuallyDrop::new(v);
    // SAFETY: as `unsigned8`, for i16 and u16.
    unsafe { Vec::from_raw_parts(v.as_mut_ptr() as *mut u16, v.len(), v.capacity()) }
}

/// `q = clamp(v − lo, 0, w)` of every voxel, in place.
fn in_place<T: Copy + Send + Sync>(v: &mut [T], f: impl Fn(T) -> T + Sync + Send) {
    v.par_iter_mut().for_each(|x| *x = f(*x));
}

/// `f(v)` of every voxel, into a new vector (`None`: no room for it).
fn converted<T: Copy + Sync, U: Send>(v: &[T], f: impl Fn(T) -> U + Sync + Send) -> Option<Vec<U>> {
    let mut out = Vec::new();
    out.try_reserve_exact(v.len()).ok()?;
    v.par_iter().map(|&x| f(x)).collect_into_vec(&mut out);
    Some(out)
}

/// `f(v)` of every stored value taken as an integer, into a new vector
/// (on all cores). Float values would be truncated: [`Volume::quantise`]
/// never passes float data here.
fn converted_ints<U: Send>(s: &Samples, f: impl Fn(i64) -> U + Sync + Send) -> Option<Vec<U>> {
    match s {
        Samples::U8(v) => converted(v, |x| f(x as i64)),
        Samples::I8(v) => converted(v, |x| f(x as i64)),
        Samples::U16(v) => converted(v, |x| f(x as i64)),
        Samples::I16(v) => converted(v, |x| f(x as i64)),
        Samples::U32(v) => converted(v, |x| f(x as i64)),
        Samples::I32(v) => converted(v, |x| f(x as i64)),
        Samples::F32(v) => converted(v, |x| f(x as i64)),
        Samples::F64(v) => converted(v, |x| f(x as i64)),
    }
}

impl Volume {
    /// The densities over `range` (`d = clamp((v − lo)/(hi − lo), 0, 1)`,
    /// docs/design.md), consuming the volume: numerators in place of the
    /// stored values where the data are integers and `lo`, `hi` integers
    /// `1 ≤ hi − lo ≤ 65535` apart (8-bit width: one byte a voxel), else
    /// `f32` ([`Volume::densities`]). Each density equals
    /// [`Volume::densities`]'s.
    pub fn quantise(self, range: (f64, f64)) -> Result<Quantised> {
        let (lo, hi) = range;
        let w = hi - lo;
        let integral = lo.fract() == 0.0 && hi.fract() == 0.0 && lo.abs() < 1e15;
        let integer_data = !matches!(self.samples, Samples::F32(_) | Samples::F64(_));
        if !(integer_data && integral && (1.0..=65535.0).contains(&w)) {
            return self.densities(Some(range)).map(Quantised::F32);
        }
        let dims = self.dims;
        let (lo, w) = (lo as i64, w as i64);
        let q = move |v: i64| (v - lo).clamp(0, w);
        let levels = w as f64;
        let narrow = w <= 255;
        // A conversion into a new vector: its room first, as one clear
        // error rather than an abort.
        let n = self.samples.len();
        let fail = || {
            FileError::new(
                &self.path,
                format!("cannot allocate densities for {n} voxels"),
            )
        };
        Ok(match self.samples {
            Samples::U8(mut v) if narrow => {
                if (lo, w) != (0, 255) {
                    in_place(&mut v, |x| q(x as i64) as u8);
                }
                Quantised::U8 { dims, q: v, levels }
            }
            Samples::I8(v) if narrow => {
                let mut v = unsigned8(v);
                in_place(&mut v, |x| q(x as i8 as i64) as u8);
                Quantised::U8 { dims, q: v, levels }
            }
            Samples::U16(mut v) if !narrow => {
                in_place(&mut v, |x| q(x as i64) as u16);
                Quantised::U16 { dims, q: v, levels }
            }
            Samples::I16(v) if !narrow => {
                let mut v = unsigned16(v);
                in_place(&mut v, |x| q(x as i16 as i64) as u16);
                Quantised::U16 { dims, q: v, levels }
            }
            samples if narrow => {
                let q = converted_ints(&samples, |x| q(x) as u8).ok_or_else(fail)?;
                Quantised::U8 { dims, q, levels }
            }
            samples => {
                let q = converted_ints(&samples, |x| q(x) as u16).ok_or_else(fail)?;
                Quantised::U16 { dims, q, levels }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vol(samples: Samples) -> Volume {
        let n = samples.len();
        Volume::from_samples([n, 1, 1], [1.0; 3], samples, "test").unwrap()
    }

    /// Every stored type and range: the numerators' densities equal
    /// `Volume::densities`' bit for bit, in the narrowest form.
    #[test]
    fn quantised_densities_equal_the_f32_ones() {
        let cases: Vec<(Samples, (f64, f64), &str)> = vec![
            (Samples::U8((0..=255).collect()), (0.0, 255.0), "u8"),
            (Samples::U8((0..=255).collect()), (10.0, 200.0), "u8"),
            (Samples::U8((0..=255).collect()), (0.0, 1000.0), "u16"),
            (Samples::I8((-128..=127).collect()), (-100.0, 100.0), "u8"),
            (
                Samples::U16((0..4000).map(|i| i * 16).collect()),
                (3.0, 60000.0),
                "u16",
            ),
            (
                Samples::I16((-2000..2000).map(|i| i * 16).collect()),
                (-32000.0, 32000.0),
                "u16",
            ),
            (Samples::I16((-2000..2000).collect()), (-100.0, 100.0), "u8"),
            (Samples::U32((0..70000).collect()), (5.0, 65000.0), "u16"),
            (Samples::I32((-300..300).collect()), (0.0, 255.0), "u8"),
            (Samples::U16((0..4000).collect()), (0.5, 3000.0), "f32"),
            (Samples::U16((0..4000).collect()), (0.0, 70000.0), "f32"),
            (
                Samples::F32((0..100).map(|i| i as f32).collect()),
                (0.0, 99.0),
                "f32",
            ),
        ];
        for (samples, range, form) in cases {
            let v = vol(samples);
            let want = v.densities(Some(range)).unwrap();
            let got = v.clone().quantise(range).unwrap();
            let name = match &got {
                Quantised::U8 { .. } => "u8",
                Quantised::U16 { .. } => "u16",
                Quantised::F32(_) => "f32",
            };
            assert_eq!(name, form, "{:?} over {range:?}", v.voxel_type());
            assert_eq!(
                got.to_densities(),
                want,
                "{:?} over {range:?}",
                v.voxel_type()
            );
            let half = got.len() / 2;
            let rows = [0..half, half..got.len()];
            let mut h = vec![0u64; 256];
            for &d in &want.data {
                h[bin(d)] += 1;
            }
            assert_eq!(got.histogram(&rows), h);
        }
    }

    #[test]
    fn in_place_conversions_keep_the_allocation() {
        let v = vol(Samples::I16((0..1000).collect()));
        let Samples::I16(s) = &v.samples else {
            unreachable!()
        };
        let p = s.as_ptr() as usize;
        let Quantised::U16 { q, .. } = v.quantise((0.0, 999.0)).unwrap() else {
            panic!("16-bit data over a 999-wide range are u16 numerators");
        };
        assert_eq!(q.as_ptr() as usize, p);
        assert_eq!(q[500], 500);
    }
}
