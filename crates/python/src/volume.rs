//! `Volume`: a voxel grid from a numpy array or read from a file (every
//! format `tvr info` reads), kept as stored (`i`, i.e. x, fastest) with
//! its statistics, which is what a scene renders from.

use crate::errors::IntoPy;
use numpy::ndarray::{ArrayView3, Axis};
use numpy::{
    Element, PyArray1, PyArray3, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;
use tvr_volume::{Samples, Stats, Volume};

/// What messages call a volume made from an array.
const ARRAY_NAME: &str = "numpy array";

/// A volume: the stored values, their spacing and statistics, and the
/// normalisation range it renders with.
#[pyclass(module = "translucentvr._tvr", name = "Volume", frozen)]
pub struct PyVolume {
    /// The voxels, shared with the scenes that render them.
    pub vol: Arc<Volume>,
    /// The normalisation range in stored units; `None`: the default.
    pub range: Option<(f64, f64)>,
    /// What the file it was read from declares about its axes (an array
    /// declares nothing), so that it renders with the file's default view.
    pub orientation: Option<tvr_volume::Orientation>,
    stats: Stats,
}

impl PyVolume {
    fn new_checked(vol: Volume, range: Option<(f64, f64)>) -> PyResult<PyVolume> {
        // A NaN or infinite voxel is refused here, naming the volume.
        let stats = vol.stats().py()?;
        if let Some((lo, hi)) = range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(PyValueError::new_err(format!(
                    "range {lo},{hi}: needs finite lo < hi"
                )));
            }
        }
        Ok(PyVolume {
            vol: Arc::new(vol),
            range,
            orientation: None,
            stats,
        })
    }
}

/// Which array axis holds x, y and z, from `axes` (`"zyx"`: the array's
/// axis 0 is z; `"xyz"`: axis 0 is x).
fn axes_of(axes: &str) -> PyResult<[usize; 3]> {
    let lower = axes.to_ascii_lowercase();
    let at = |c| lower.find(c);
    match (lower.len(), at('x'), at('y'), at('z')) {
        (3, Some(x), Some(y), Some(z)) => Ok([x, y, z]),
        _ => Err(PyValueError::new_err(format!(
            "axes {axes:?}: expected the letters x, y and z once each, e.g. \"zyx\" (numpy, scikit-image, SimpleITK) or \"xyz\" (nibabel)"
        ))),
    }
}

/// The voxels of a 3-D array as stored values, x fastest: the array read
/// once in the order x, y, z name (a straight copy when it is already
/// laid out so, e.g. C-order `zyx` or Fortran-order `xyz`).
fn gather<T: Element + Copy>(a: ArrayView3<'_, T>, [x, y, z]: [usize; 3]) -> ([usize; 3], Vec<T>) {
    let v = a.permuted_axes([z, y, x]);
    let dims = [v.len_of(Axis(2)), v.len_of(Axis(1)), v.len_of(Axis(0))];
    let data = match v.as_slice() {
        Some(s) => s.to_vec(),
        None => v.iter().copied().collect(),
    };
    (dims, data)
}

fn samples_of(
    arr: &Bound<'_, PyUntypedArray>,
    axes: [usize; 3],
) -> PyResult<Option<([usize; 3], Samples)>> {
    macro_rules! try_type {
        ($t:ty, $variant:ident) => {
            if let Ok(a) = arr.cast::<PyArray3<$t>>() {
                let ro = a
                    .try_readonly()
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                let (dims, data) = gather(ro.as_array(), axes);
                return Ok(Some((dims, Samples::$variant(data))));
            }
        };
    }
    try_type!(u8, U8);
    try_type!(i8, I8);
    try_type!(u16, U16);
    try_type!(i16, I16);
    try_type!(u32, U32);
    try_type!(i32, I32);
    try_type!(f32, F32);
    try_type!(f64, F64);
    Ok(None)
}

fn shape_words(shape: &[usize]) -> String {
    let s: Vec<String> = shape.iter().map(|n| n.to_string()).collect();
    format!("({})", s.join(", "))
}

#[pymethods]
impl PyVolume {
    /// Volume(array, spacing=(1, 1, 1), axes="zyx", range=None)
    ///
    /// A volume from a 3-D numpy array of uint8, int8, uint16, int16,
    /// uint32, int32, float32 or float64, in any memory order (C, Fortran,
    /// a strided view). `axes` names the array's axes: `"zyx"` (numpy,
    /// scikit-image, SimpleITK, pynrrd with index_order="C") or `"xyz"`
    /// (nibabel, pynrrd's default). `spacing` is (x, y, z). `range` is the
    /// normalisation range in stored units (the CLI's `--range`; default
    /// 0..255 for uint8, else the data's min..max). The values are copied
    /// once, into the x-fastest order the renderer reads.
    #[new]
    #[pyo3(signature = (array, spacing = (1.0, 1.0, 1.0), axes = "zyx", range = None))]
    fn py_new(
        array: &Bound<'_, PyAny>,
        spacing: (f64, f64, f64),
        axes: &str,
        range: Option<(f64, f64)>,
    ) -> PyResult<PyVolume> {
        let arr = array.cast::<PyUntypedArray>().map_err(|_| {
            PyTypeError::new_err(format!(
                "Volume: expected a numpy array, got {}",
                array
                    .get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
        if arr.ndim() != 3 {
            return Err(PyValueError::new_err(format!(
                "Volume: the array has shape {} ({} dimensions); a volume has 3",
                shape_words(arr.shape()),
                arr.ndim()
            )));
        }
        let axes = axes_of(axes)?;
        let sp = [spacing.0, spacing.1, spacing.2];
        if !sp.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(PyValueError::new_err(format!(
                "spacing {:?}: each must be a positive finite number",
                sp
            )));
        }
        let mut got = samples_of(arr, axes)?;
        let dtype = arr.dtype();
        if got.is_none() && dtype.is_native_byteorder() == Some(false) {
            // A byte-swapped array (">f4" on this machine) of a type we
            // take: read its values in native order.
            let kw = PyDict::new(arr.py());
            kw.set_item("copy", true)?;
            let native = arr.call_method(
                "astype",
                (dtype.call_method1("newbyteorder", ("=",))?,),
                Some(&kw),
            )?;
            got = samples_of(native.cast::<PyUntypedArray>()?, axes)?;
        }
        let Some((dims, samples)) = got else {
            return Err(PyTypeError::new_err(format!(
                "Volume: the array's dtype {} is not a voxel type; expected uint8, int8, uint16, int16, uint32, int32, float32 or float64",
                dtype.str()?
            )));
        };
        let vol = Volume::from_samples(dims, sp, samples, ARRAY_NAME).py()?;
        PyVolume::new_checked(vol, range)
    }

    /// The array's shape, `(z, y, x)`, as [`Volume.array`] has it.
    #[getter]
    fn shape(&self) -> (usize, usize, usize) {
        let [x, y, z] = self.vol.dims;
        (z, y, x)
    }

    /// Voxels along x, y, z (what `tvr info` calls dims).
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        let [x, y, z] = self.vol.dims;
        (x, y, z)
    }

    /// The stored type, as a numpy dtype.
    #[getter]
    fn dtype<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("numpy")?
            .getattr("dtype")?
            .call1((self.vol.voxel_type().name(),))
    }

    /// Where the voxel axes point, as the file read declares it: axis
    /// codes such as "RAS" or "LPS" (nibabel's aff2axcodes), or None (an
    /// array, or a file that declares nothing). `tvr info`'s orientation.
    #[getter]
    fn orientation(&self) -> Option<String> {
        self.orientation.and_then(|o| o.snap()).map(|s| s.code())
    }

    /// Spacing between voxel centres along x, y, z.
    #[getter]
    fn spacing(&self) -> (f64, f64, f64) {
        let s = self.vol.spacing;
        (s[0], s[1], s[2])
    }

    /// Smallest stored value.
    #[getter]
    fn min(&self) -> f64 {
        self.stats.min
    }

    /// Largest stored value.
    #[getter]
    fn max(&self) -> f64 {
        self.stats.max
    }

    /// Mean of the stored values.
    #[getter]
    fn mean(&self) -> f64 {
        self.stats.mean
    }

    /// The normalisation range given, or None (the default range).
    #[getter]
    fn range(&self) -> Option<(f64, f64)> {
        self.range
    }

    /// The file it was read from (or "numpy array").
    #[getter]
    fn path(&self) -> PathBuf {
        self.vol.path.clone()
    }

    /// histogram(bins=256): counts of the stored values over [min, max]
    /// in `bins` equal bins (as `tvr info`), a uint64 array.
    #[pyo3(signature = (bins = 256))]
    fn histogram<'py>(&self, py: Python<'py>, bins: usize) -> PyResult<Bound<'py, PyArray1<u64>>> {
        if bins == 0 {
            return Err(PyValueError::new_err("histogram: bins must be at least 1"));
        }
        let vol = self.vol.clone();
        let h = py.detach(move || vol.histogram(bins)).py()?;
        Ok(PyArray1::from_vec(py, h))
    }

    /// The stored values as a read-only numpy view, shape `(z, y, x)`
    /// (C order, x fastest), whatever order the volume was made from.
    #[getter]
    fn array<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let v = slf.get().vol.clone();
        let [nx, ny, nz] = v.dims;
        macro_rules! view {
            ($d:expr) => {{
                let a = ArrayView3::from_shape((nz, ny, nx), &$d[..])
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                // SAFETY: the voxels live in `slf`'s Arc<Volume>, which the
                // view's base object (`slf`) keeps alive, and a Volume's
                // samples are never changed or reallocated once made; the
                // view is made read-only below, so Python cannot write them.
                unsafe { PyArray3::borrow_from_array(&a, slf.clone().into_any()) }.into_any()
            }};
        }
        let arr = match &v.samples {
            Samples::U8(d) => view!(d),
            Samples::I8(d) => view!(d),
            Samples::U16(d) => view!(d),
            Samples::I16(d) => view!(d),
            Samples::U32(d) => view!(d),
            Samples::I32(d) => view!(d),
            Samples::F32(d) => view!(d),
            Samples::F64(d) => view!(d),
        };
        let kw = PyDict::new(py);
        kw.set_item("write", false)?;
        arr.call_method("setflags", (), Some(&kw))?;
        Ok(arr)
    }

    fn __repr__(&self) -> String {
        let [x, y, z] = self.vol.dims;
        let s = self.vol.spacing;
        format!(
            "Volume(dims={x}x{y}x{z}, dtype={}, spacing=({}, {}, {}), min={}, max={}, mean={:.6}, path={:?})",
            self.vol.voxel_type().name(),
            s[0],
            s[1],
            s[2],
            self.stats.min,
            self.stats.max,
            self.stats.mean,
            self.vol.path
        )
    }
}

/// read(path) -> Volume
///
/// Reads a volume file: a seed descriptor (.volume), NRRD (.nrrd, .nhdr),
/// MetaImage (.mhd, .mha), VTK image data (.vti), NIfTI-1 (.nii,
/// .nii.gz), raw data named name_WxHxD_type.raw, or "synthetic:WxHxD" —
/// every format `tvr info` reads, by the same readers.
#[pyfunction]
pub fn read(py: Python<'_>, path: PathBuf) -> PyResult<PyVolume> {
    let (vol, header) = py
        .detach(|| {
            Ok::<_, tvr_error::FileError>((
                tvr_volume::read_volume(&path)?,
                tvr_volume::read_header(&path)?,
            ))
        })
        .py()?;
    let mut v = PyVolume::new_checked(vol, None)?;
    v.orientation = header.orientation;
    Ok(v)
}
