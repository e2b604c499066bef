//! `TransferFunction`: the four curves, from points, `.curve` files or a
//! scene, the automatic curves of a volume, and `.curve` files written.

use crate::errors::IntoPy;
use crate::volume::PyVolume;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use tvr_scene::{density_histogram, Scene, TransferSource};
use tvr_transfer::{Curve, TransferFunction, CHANNELS};

/// Four piecewise-linear curves, red, green, blue and alpha, over
/// densities in [0, 1].
#[pyclass(
    module = "translucentvr._tvr",
    name = "TransferFunction",
    frozen,
    subclass
)]
pub struct PyTransfer {
    /// The curves.
    pub tf: TransferFunction,
}

fn curve(name: &str, points: Vec<(f64, f64)>) -> PyResult<Curve> {
    Curve::new(points).map_err(|m| PyValueError::new_err(format!("{name}: {m}")))
}

fn points(c: &Curve) -> Vec<(f64, f64)> {
    c.points().to_vec()
}

#[pymethods]
impl PyTransfer {
    /// TransferFunction(red, green, blue, alpha)
    ///
    /// Each curve is a list of `(x, y)` points, `x` strictly increasing,
    /// both in [0, 1]; a curve is constant beyond its first and last
    /// point. `alpha` is the opacity of one sample a voxel apart.
    #[new]
    #[pyo3(signature = (red, green, blue, alpha))]
    fn py_new(
        red: Vec<(f64, f64)>,
        green: Vec<(f64, f64)>,
        blue: Vec<(f64, f64)>,
        alpha: Vec<(f64, f64)>,
    ) -> PyResult<PyTransfer> {
        Ok(PyTransfer {
            tf: TransferFunction {
                curves: [
                    curve("red", red)?,
                    curve("green", green)?,
                    curve("blue", blue)?,
                    curve("alpha", alpha)?,
                ],
            },
        })
    }

    /// TransferFunction.read(source)
    ///
    /// The curves of a seed config or TOML scene (a path), or of four
    /// `.curve` files (a list of paths: red, green, blue, alpha); errors
    /// name the file and line as `tvr` does.
    #[staticmethod]
    fn read(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<PyTransfer> {
        if let Ok(path) = source.extract::<PathBuf>() {
            let tf = py.detach(|| -> PyResult<TransferFunction> {
                let scene = Scene::load(&path).py()?;
                if matches!(scene.transfer, TransferSource::Auto) {
                    return Err(PyValueError::new_err(format!(
                        "{}: names no transfer curves (TransferFunction.auto(volume) gives the automatic ones)",
                        path.display()
                    )));
                }
                scene.transfer_function(Vec::new).py()
            })?;
            return Ok(PyTransfer { tf });
        }
        let paths: Vec<PathBuf> = source.extract().map_err(|_| {
            PyTypeError::new_err(
                "TransferFunction.read: expected a scene path or a list of four .curve paths",
            )
        })?;
        let paths: [PathBuf; 4] = paths.try_into().map_err(|p: Vec<PathBuf>| {
            PyValueError::new_err(format!(
                "TransferFunction.read: expected four .curve paths (red, green, blue, alpha), got {}",
                p.len()
            ))
        })?;
        let mut curves = Vec::with_capacity(4);
        for p in &paths {
            curves.push(Curve::read(p).py()?);
        }
        Ok(PyTransfer {
            tf: TransferFunction {
                curves: curves.try_into().expect("four curves"),
            },
        })
    }

    /// TransferFunction.auto(volume)
    ///
    /// The automatic curves `tvr render` gives a volume without curves:
    /// from the 256-bin histogram of its densities (its range, else the
    /// default one).
    #[staticmethod]
    fn auto(py: Python<'_>, volume: &PyVolume) -> PyResult<PyTransfer> {
        let (vol, range) = (volume.vol.clone(), volume.range);
        let tf = py.detach(move || -> tvr_error::Result<TransferFunction> {
            let d = vol.densities(range)?;
            Ok(TransferFunction::automatic(&density_histogram(&d.data)))
        });
        Ok(PyTransfer { tf: tf.py()? })
    }

    /// save(prefix) -> list of paths
    ///
    /// Writes the four `.curve` files `{prefix}Red.curve`,
    /// `{prefix}Green.curve`, `{prefix}Blue.curve`, `{prefix}Alpha.curve`
    /// (as the viewer names them), each read back exactly.
    fn save(&self, prefix: PathBuf) -> PyResult<Vec<PathBuf>> {
        let p = prefix.to_string_lossy().into_owned();
        let mut out = Vec::with_capacity(4);
        for (c, name) in self.tf.curves.iter().zip(CHANNELS) {
            let path = PathBuf::from(format!("{p}{name}.curve"));
            tvr_engine::output::write_atomic(Path::new(&path), c.to_text(name).as_bytes()).py()?;
            out.push(path);
        }
        Ok(out)
    }

    /// The red curve's points.
    #[getter]
    fn red(&self) -> Vec<(f64, f64)> {
        points(&self.tf.curves[0])
    }

    /// The green curve's points.
    #[getter]
    fn green(&self) -> Vec<(f64, f64)> {
        points(&self.tf.curves[1])
    }

    /// The blue curve's points.
    #[getter]
    fn blue(&self) -> Vec<(f64, f64)> {
        points(&self.tf.curves[2])
    }

    /// The alpha curve's points.
    #[getter]
    fn alpha(&self) -> Vec<(f64, f64)> {
        points(&self.tf.curves[3])
    }

    /// tf(d) -> (r, g, b, a): the curves at density `d`.
    fn __call__(&self, d: f64) -> (f64, f64, f64, f64) {
        let [r, g, b, a] = self.tf.eval(d);
        (r, g, b, a)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyTransfer>()
            .is_ok_and(|o| o.get().tf == self.tf)
    }

    fn __repr__(&self) -> String {
        let c = &self.tf.curves;
        format!(
            "TransferFunction(red={:?}, green={:?}, blue={:?}, alpha={:?})",
            c[0].points(),
            c[1].points(),
            c[2].points(),
            c[3].points()
        )
    }
}
