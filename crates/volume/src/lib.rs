//! Voxel grids for translucentvr: the readers of every volume format we take
//! (the seed's descriptor, NRRD, MetaImage, VTK image data, NIfTI-1, raw with
//! dims in the name), the stored values kept as read, their statistics and
//! histogram, and the normalisation to densities in `[0, 1]` that docs/design.md
//! fixes: `d = clamp((v − lo)/(hi − lo), 0, 1)`.
//!
//! For distributed runs, [`read_header`] gives the dims without the data,
//! and [`read_volume_box`] reads one brick (plus ghost voxels) with memory
//! proportional to the brick, not the whole volume.

use std::path::{Path, PathBuf};
pub use tvr_error::{FileError, Result};

mod orientation;
mod quantised;
mod read;
mod synthetic;
pub use orientation::{Orientation, SignedAxis, Snapped, Space};
pub use quantised::{bin, density_of, Quantised};
pub use read::{
    read_header, read_volume, read_volume_box, read_volume_with, Format, Header, ReadOptions,
    SubVolume, FORMATS,
};
pub use synthetic::synthetic;

/// The stored type of one voxel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoxelType {
    /// unsigned 8-bit
    U8,
    /// signed 8-bit
    I8,
    /// unsigned 16-bit
    U16,
    /// signed 16-bit
    I16,
    /// unsigned 32-bit
    U32,
    /// signed 32-bit
    I32,
    /// IEEE-754 single
    F32,
    /// IEEE-754 double
    F64,
}

impl VoxelType {
    /// The name `tvr info` prints (NumPy-style).
    pub fn name(self) -> &'static str {
        match self {
            VoxelType::U8 => "uint8",
            VoxelType::I8 => "int8",
            VoxelType::U16 => "uint16",
            VoxelType::I16 => "int16",
            VoxelType::U32 => "uint32",
            VoxelType::I32 => "int32",
            VoxelType::F32 => "float32",
            VoxelType::F64 => "float64",
        }
    }

    /// Bytes per voxel.
    pub fn size(self) -> usize {
        match self {
            VoxelType::U8 | VoxelType::I8 => 1,
            VoxelType::U16 | VoxelType::I16 => 2,
            VoxelType::U32 | VoxelType::I32 | VoxelType::F32 => 4,
            VoxelType::F64 => 8,
        }
    }
}

/// The stored values of a volume, as read (already in native byte order).
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    /// unsigned 8-bit
    U8(Vec<u8>),
    /// signed 8-bit
    I8(Vec<i8>),
    /// unsigned 16-bit
    U16(Vec<u16>),
    /// signed 16-bit
    I16(Vec<i16>),
    /// unsigned 32-bit
    U32(Vec<u32>),
    /// signed 32-bit
    I32(Vec<i32>),
    /// single float
    F32(Vec<f32>),
    /// double float
    F64(Vec<f64>),
}

macro_rules! each_samples {
    ($s:expr, $v:ident => $body:expr) => {
        match $s {
            Samples::U8($v) => $body,
            Samples::I8($v) => $body,
            Samples::U16($v) => $body,
            Samples::I16($v) => $body,
            Samples::U32($v) => $body,
            Samples::I32($v) => $body,
            Samples::F32($v) => $body,
            Samples::F64($v) => $body,
        }
    };
}

impl Samples {
    /// Number of voxels.
    pub fn len(&self) -> usize {
        each_samples!(self, v => v.len())
    }

    /// True when there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stored type.
    pub fn voxel_type(&self) -> VoxelType {
        match self {
            Samples::U8(_) => VoxelType::U8,
            Samples::I8(_) => VoxelType::I8,
            Samples::U16(_) => VoxelType::U16,
            Samples::I16(_) => VoxelType::I16,
            Samples::U32(_) => VoxelType::U32,
            Samples::I32(_) => VoxelType::I32,
            Samples::F32(_) => VoxelType::F32,
            Samples::F64(_) => VoxelType::F64,
        }
    }

    /// Voxel `i` as a double.
    #[allow(clippy::unnecessary_cast)] // the f64 arm of the macro
    pub fn get(&self, i: usize) -> f64 {
        each_samples!(self, v => v[i] as f64)
    }

    /// The smallest and largest value of the voxels in the rows `rows`
    /// (ranges of voxel indices), on all cores (`(∞, −∞)` for none).
    #[allow(clippy::unnecessary_cast)] // the f64 arm of the macro
    pub fn min_max_in(&self, rows: &[std::ops::Range<usize>]) -> (f64, f64) {
        use rayon::prelude::*;
        let none = (f64::INFINITY, f64::NEG_INFINITY);
        let both = |a: (f64, f64), b: (f64, f64)| (a.0.min(b.0), a.1.max(b.1));
        each_samples!(self, v => rows
            .par_iter()
            .map(|r| {
                v[r.clone()]
                    .iter()
                    .fold(none, |m, &x| both(m, (x as f64, x as f64)))
            })
            .reduce(|| none, both))
    }

    /// Whether every voxel is finite (always, for integer data), on all
    /// cores.
    pub fn all_finite(&self) -> bool {
        use rayon::prelude::*;
        match self {
            Samples::F32(v) => v.par_iter().all(|x| x.is_finite()),
            Samples::F64(v) => v.par_iter().all(|x| x.is_finite()),
            _ => true,
        }
    }

    /// Calls `f` on every voxel, as doubles, in storage order.
    #[allow(clippy::unnecessary_cast)] // the f64 arm of the macro
    pub fn for_each(&self, mut f: impl FnMut(f64)) {
        each_samples!(self, v => v.iter().for_each(|&x| f(x as f64)))
    }
}

/// Voxels a task in the statistics' parallel loops: fixed, so their
/// sums are taken in the same order on any machine.
const CHUNK: usize = 1 << 16;

/// Stored minimum, maximum and mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// smallest stored value
    pub min: f64,
    /// largest stored value
    pub max: f64,
    /// mean of the stored values
    pub mean: f64,
}

/// A voxel grid: dims, spacing and the stored values, `i` (x) fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct Volume {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// `|spacing|` between voxel centres, in the file's units.
    pub spacing: [f64; 3],
    /// Physical size before normalisation: the descriptor's `sizex…`
    /// (default: the dims), or dims × spacing for the other formats.
    pub extent: [f64; 3],
    /// The stored values.
    pub samples: Samples,
    /// The file it was read from (for messages).
    pub path: PathBuf,
}

/// Densities in `[0, 1]`, one `f32` per voxel, `i` fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct Densities {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// One density per voxel.
    pub data: Vec<f32>,
}

impl Densities {
    /// Density of voxel `(i, j, k)`.
    #[inline]
    pub fn at(&self, i: usize, j: usize, k: usize) -> f32 {
        self.data[i + self.dims[0] * (j + self.dims[1] * k)]
    }
}

impl Volume {
    /// A volume from values in memory (procedural volumes, tests).
    pub fn from_samples(
        dims: [usize; 3],
        spacing: [f64; 3],
        samples: Samples,
        path: impl AsRef<Path>,
    ) -> Result<Volume> {
        let path = path.as_ref();
        let n = voxel_count(dims, path)?;
        if samples.len() != n {
            return Err(FileError::new(
                path,
                format!("{} voxels given, dims need {n}", samples.len()),
            ));
        }
        let extent = extent_of(dims, spacing);
        Ok(Volume {
            dims,
            spacing,
            extent,
            samples,
            path: path.to_path_buf(),
        })
    }

    /// The stored type.
    pub fn voxel_type(&self) -> VoxelType {
        self.samples.voxel_type()
    }

    /// Stored min, max and mean; an error names the file if a value is NaN
    /// or infinite. On all cores, in fixed chunks summed in order, so the
    /// mean is the same on any machine.
    #[allow(clippy::unnecessary_cast)] // the f64 arm of the macro
    pub fn stats(&self) -> Result<Stats> {
        use rayon::prelude::*;
        /// (min, max, sum, all finite) of one chunk.
        type Part = (f64, f64, f64, bool);
        let parts: Vec<Part> = each_samples!(&self.samples, v => v
            .par_chunks(CHUNK)
            .map(|c| {
                c.iter().fold(
                    (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, true),
                    |(lo, hi, sum, ok), &x| {
                        let x = x as f64;
                        (lo.min(x), hi.max(x), sum + x, ok && x.is_finite())
                    },
                )
            })
            .collect());
        let (lo, hi, sum, ok) = parts
            .into_iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY, 0.0f64, true), |a, b| {
                (a.0.min(b.0), a.1.max(b.1), a.2 + b.2, a.3 && b.3)
            });
        if !ok {
            return Err(FileError::new(
                &self.path,
                "holds a NaN or infinite voxel value",
            ));
        }
        let n = self.samples.len().max(1) as f64;
        Ok(Stats {
            min: lo,
            max: hi,
            mean: sum / n,
        })
    }

    /// An error naming the file if a value is NaN or infinite (on all
    /// cores; integer data pass at once).
    pub fn check_finite(&self) -> Result<()> {
        if self.samples.all_finite() {
            Ok(())
        } else {
            Err(FileError::new(
                &self.path,
                "holds a NaN or infinite voxel value",
            ))
        }
    }

    /// A histogram of the stored values over `[min, max]` in `bins` bins
    /// (on all cores).
    pub fn histogram(&self, bins: usize) -> Result<Vec<u64>> {
        self.histogram_over(&self.stats()?, bins)
    }

    /// [`Self::histogram`] over the range of stats `st` already taken.
    #[allow(clippy::unnecessary_cast)] // the f64 arm of the macro
    pub fn histogram_over(&self, st: &Stats, bins: usize) -> Result<Vec<u64>> {
        use rayon::prelude::*;
        let nb = bins.max(1);
        let width = st.max - st.min;
        let bin = |v: f64| -> usize {
            let b = if width > 0.0 {
                (((v - st.min) / width) * nb as f64) as usize
            } else {
                0
            };
            b.min(nb - 1)
        };
        let add = |mut a: Vec<u64>, b: Vec<u64>| {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
            a
        };
        Ok(each_samples!(&self.samples, v => v
            .par_chunks(CHUNK)
            .map(|c| {
                let mut h = vec![0u64; nb];
                c.iter().for_each(|&x| h[bin(x as f64)] += 1);
                h
            })
            .reduce(|| vec![0u64; nb], add)))
    }

    /// The default normalisation range in stored units: `0..255` for
    /// unsigned 8-bit data, the data's own min..max for every other type.
    pub fn default_range(&self) -> Result<(f64, f64)> {
        match self.samples {
            Samples::U8(_) => {
                self.stats()?; // never fails for u8, kept for symmetry
                Ok((0.0, 255.0))
            }
            _ => {
                let st = self.stats()?;
                Ok((st.min, st.max))
            }
        }
    }

    /// Densities `d = clamp((v − lo)/(hi − lo), 0, 1)`, with `hi = lo`
    /// giving 0; `range` overrides the default range.
    pub fn densities(&self, range: Option<(f64, f64)>) -> Result<Densities> {
        let (lo, hi) = match range {
            Some(r) => {
                self.stats()?;
                r
            }
            None => self.default_range()?,
        };
        let n = self.samples.len();
        let mut data = Vec::new();
        data.try_reserve_exact(n).map_err(|_| {
            FileError::new(
                &self.path,
                format!("cannot allocate densities for {n} voxels"),
            )
        })?;
        let scale = if hi > lo { 1.0 / (hi - lo) } else { 0.0 };
        self.samples
            .for_each(|v| data.push(((v - lo) * scale).clamp(0.0, 1.0) as f32));
        Ok(Densities {
            dims: self.dims,
            data,
        })
    }

    /// What [`read_header`] says of a file, for a volume in memory.
    pub fn header(&self) -> Header {
        Header {
            dims: self.dims,
            voxel_type: self.voxel_type(),
            extent: self.extent,
            spacing: self.spacing,
            // An array in memory declares no orientation.
            orientation: None,
        }
    }

    /// Voxels `[lo, hi)` of a volume in memory, as [`read_volume_box`]
    /// gives them of a file: a copy with the whole volume's spacing and
    /// extent; a box that is empty or reaches outside the dims is an error
    /// naming the volume.
    pub fn sub_volume(&self, lo: [usize; 3], hi: [usize; 3]) -> Result<SubVolume> {
        if (0..3).any(|a| lo[a] >= hi[a] || hi[a] > self.dims[a]) {
            return Err(FileError::new(
                &self.path,
                format!(
                    "voxels {lo:?}..{hi:?} are not a box inside dims {:?}",
                    self.dims
                ),
            ));
        }
        let [nx, ny, _] = self.dims;
        macro_rules! rows {
            ($v:expr) => {
                (lo[2]..hi[2])
                    .flat_map(|k| (lo[1]..hi[1]).map(move |j| nx * (j + ny * k)))
                    .flat_map(|row| $v[row + lo[0]..row + hi[0]].iter().copied())
                    .collect()
            };
        }
        let samples = match &self.samples {
            Samples::U8(v) => Samples::U8(rows!(v)),
            Samples::I8(v) => Samples::I8(rows!(v)),
            Samples::U16(v) => Samples::U16(rows!(v)),
            Samples::I16(v) => Samples::I16(rows!(v)),
            Samples::U32(v) => Samples::U32(rows!(v)),
            Samples::I32(v) => Samples::I32(rows!(v)),
            Samples::F32(v) => Samples::F32(rows!(v)),
            Samples::F64(v) => Samples::F64(rows!(v)),
        };
        Ok(SubVolume {
            volume: Volume {
                dims: std::array::from_fn(|a| hi[a] - lo[a]),
                spacing: self.spacing,
                extent: self.extent,
                samples,
                path: self.path.clone(),
            },
            full_dims: self.dims,
            origin: lo,
        })
    }

    /// Mirrors the volume along z (`flipped` in the seed's config).
    pub fn flip_z(&mut self) {
        self.flip(2);
    }

    /// Mirrors the volume along voxel axis `axis` (0, 1, 2: x, y, z):
    /// voxel `i` of that axis becomes voxel `n − 1 − i`.
    pub fn flip(&mut self, axis: usize) {
        let [nx, ny, nz] = self.dims;
        each_samples!(&mut self.samples, v => match axis {
            0 => {
                for row in v.chunks_exact_mut(nx.max(1)) {
                    row.reverse();
                }
            }
            1 => {
                for slab in v.chunks_exact_mut((nx * ny).max(1)) {
                    for j in 0..ny / 2 {
                        let (a, b) = slab.split_at_mut((ny - 1 - j) * nx);
                        a[j * nx..(j + 1) * nx].swap_with_slice(&mut b[..nx]);
                    }
                }
            }
            _ => {
                let slab = nx * ny;
                for k in 0..nz / 2 {
                    let (a, b) = v.split_at_mut((nz - 1 - k) * slab);
                    a[k * slab..(k + 1) * slab].swap_with_slice(&mut b[..slab]);
                }
            }
        });
    }

    /// Physical size `s`, scaled so that `max(s) = 1` (docs/design.md: the box is
    /// `[−s/2, s/2]`).
    pub fn normalised_size(&self) -> [f64; 3] {
        let m = self.extent.iter().cloned().fold(0.0f64, f64::max);
        if m > 0.0 {
            [self.extent[0] / m, self.extent[1] / m, self.extent[2] / m]
        } else {
            [1.0, 1.0, 1.0]
        }
    }
}

/// A grid's physical size, `dims × spacing`.
pub(crate) fn extent_of(dims: [usize; 3], spacing: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|a| dims[a] as f64 * spacing[a])
}

/// `nx·ny·nz`, or an error naming `path` when a dim is zero or the product
/// overflows or exceeds what can be allocated.
pub fn voxel_count(dims: [usize; 3], path: &Path) -> Result<usize> {
    if dims.contains(&0) {
        return Err(FileError::new(
            path,
            format!("dims {}x{}x{} have a zero", dims[0], dims[1], dims[2]),
        ));
    }
    dims[0]
        .checked_mul(dims[1])
        .and_then(|v| v.checked_mul(dims[2]))
        .filter(|&n| n <= (isize::MAX as usize) / 8)
        .ok_or_else(|| {
            FileError::new(
                path,
                format!(
                    "dims {}x{}x{} are too large to allocate",
                    dims[0], dims[1], dims[2]
                ),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vol(samples: Samples) -> Volume {
        Volume::from_samples([2, 1, 3], [1.0, 1.0, 2.0], samples, "t").unwrap()
    }

    #[test]
    fn u8_densities_are_v_over_255() {
        let v = vol(Samples::U8(vec![0, 51, 255, 10, 20, 30]));
        let d = v.densities(None).unwrap();
        assert_eq!(d.data[1], 0.2);
        assert_eq!(d.data[2], 1.0);
    }

    #[test]
    fn other_types_map_min_max() {
        let v = vol(Samples::I16(vec![-100, 0, 100, -100, -100, -100]));
        let d = v.densities(None).unwrap();
        assert_eq!(d.data[0], 0.0);
        assert_eq!(d.data[1], 0.5);
        assert_eq!(d.data[2], 1.0);
        let d = v.densities(Some((0.0, 50.0))).unwrap();
        assert_eq!(d.data[0], 0.0);
        assert_eq!(d.data[2], 1.0);
        let c = vol(Samples::F32(vec![3.0; 6])).densities(None).unwrap();
        assert!(c.data.iter().all(|&x| x == 0.0));
    }

    #[test]
    fn nan_is_an_error_naming_the_file() {
        let v = vol(Samples::F32(vec![0.0, f32::NAN, 1.0, 1.0, 1.0, 1.0]));
        let e = v.densities(None).unwrap_err();
        assert_eq!(e.path, PathBuf::from("t"));
    }

    #[test]
    fn flip_mirrors_z() {
        let mut v = vol(Samples::U8(vec![1, 2, 3, 4, 5, 6]));
        v.flip_z();
        assert_eq!(v.samples, Samples::U8(vec![5, 6, 3, 4, 1, 2]));
        assert_eq!(v.normalised_size(), [1.0 / 3.0, 1.0 / 6.0, 1.0]);
    }

    #[test]
    fn flip_mirrors_each_axis_against_the_index_formula() {
        let dims = [3usize, 4, 5];
        let n = dims.iter().product::<usize>();
        let orig: Vec<u16> = (0..n as u16).collect();
        for axis in 0..3 {
            let mut v = Volume {
                dims,
                spacing: [1.0; 3],
                extent: [3.0, 4.0, 5.0],
                samples: Samples::U16(orig.clone()),
                path: PathBuf::from("t"),
            };
            v.flip(axis);
            let Samples::U16(got) = &v.samples else {
                unreachable!()
            };
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let mut src = [i, j, k];
                        src[axis] = dims[axis] - 1 - src[axis];
                        let at = |p: [usize; 3]| p[0] + dims[0] * (p[1] + dims[1] * p[2]);
                        assert_eq!(got[at([i, j, k])], orig[at(src)], "axis {axis}");
                    }
                }
            }
            v.flip(axis);
            assert_eq!(v.samples, Samples::U16(orig.clone()));
        }
    }

    #[test]
    fn a_box_in_memory_is_the_box_of_the_grid() {
        let v = vol(Samples::U16((0..6).collect()));
        let b = v.sub_volume([1, 0, 1], [2, 1, 3]).unwrap();
        assert_eq!(b.volume.samples, Samples::U16(vec![3, 5]));
        assert_eq!((b.full_dims, b.origin), ([2, 1, 3], [1, 0, 1]));
        assert_eq!(b.volume.extent, v.extent);
        assert!(v.sub_volume([0, 0, 0], [3, 1, 3]).is_err());
        assert!(v.sub_volume([1, 0, 0], [1, 1, 3]).is_err());
        assert_eq!(v.header().dims, [2, 1, 3]);
    }

    #[test]
    fn huge_dims_are_refused() {
        let e = voxel_count([1 << 30, 1 << 30, 1 << 30], Path::new("big")).unwrap_err();
        assert!(e.message.contains("too large"));
    }
}
