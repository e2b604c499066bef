//! Keyword settings, named as the command line's flags are (`shadow_res`
//! for `--shadow-res`), into the scene overrides the binary builds from
//! its flags; the scene then checks them with the binary's messages.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tvr_scene::{Backend, DVec3, LightDir, Overrides, Up, VoxelLayout};

/// Settings a frame may change: the camera, the light, the slices.
pub const VIEW: &[&str] = &[
    "width",
    "height",
    "azimuth",
    "elevation",
    "distance",
    "fov",
    "up",
    "slices",
    "shadow_res",
    "light_camera",
    "light_world",
    "ambient",
    "diffuse",
    "scattering",
    "background",
];

/// Settings fixed once the volume is prepared.
pub const PREPARE: &[&str] = &["range", "threads", "backend", "gpu", "voxel_layout"];

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

fn number(key: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    v.extract::<f64>().map_err(|_| {
        PyTypeError::new_err(format!("{key}: expected a number, got {}", type_name(v)))
    })
}

fn count(key: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n = v.extract::<i64>().map_err(|_| {
        PyTypeError::new_err(format!("{key}: expected an integer, got {}", type_name(v)))
    })?;
    usize::try_from(n)
        .map_err(|_| PyValueError::new_err(format!("{key} {n}: must not be negative")))
}

fn numbers<const N: usize>(key: &str, v: &Bound<'_, PyAny>) -> PyResult<[f64; N]> {
    let bad = || {
        PyTypeError::new_err(format!(
            "{key}: expected {N} numbers, got {}",
            v.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    };
    let xs: Vec<f64> = v.extract().map_err(|_| bad())?;
    xs.try_into().map_err(|_| bad())
}

fn word<T>(key: &str, v: &Bound<'_, PyAny>, parse: fn(&str) -> Result<T, String>) -> PyResult<T> {
    let s: String = v.extract().map_err(|_| {
        PyTypeError::new_err(format!("{key}: expected a string, got {}", type_name(v)))
    })?;
    parse(&s).map_err(|m| PyValueError::new_err(format!("{key}: {m}")))
}

/// The overrides `kw` names (a value of `None` names nothing). `what`
/// is the callable, for the unknown-keyword error; `fixed` lets the
/// [`PREPARE`] settings through (else they are an error saying why).
pub fn overrides(what: &str, kw: Option<&Bound<'_, PyDict>>, fixed: bool) -> PyResult<Overrides> {
    let mut o = Overrides::default();
    let Some(kw) = kw else {
        return Ok(o);
    };
    let mut light = None;
    for (k, v) in kw.iter() {
        let key: String = k.extract()?;
        if v.is_none() {
            continue;
        }
        if !fixed && PREPARE.contains(&key.as_str()) {
            return Err(PyValueError::new_err(format!(
                "{what}: {key} is fixed when the Renderer prepares the volume; make a new Renderer to change it"
            )));
        }
        match key.as_str() {
            "width" => o.width = Some(count(&key, &v)?),
            "height" => o.height = Some(count(&key, &v)?),
            "azimuth" => o.azimuth = Some(number(&key, &v)?),
            "elevation" => o.elevation = Some(number(&key, &v)?),
            "distance" => o.distance = Some(number(&key, &v)?),
            "fov" => o.fov = Some(number(&key, &v)?),
            "up" => o.up = Some(word(&key, &v, Up::parse)?),
            "slices" => o.slices = Some(count(&key, &v)?),
            "shadow_res" => o.shadow_res = Some(count(&key, &v)?),
            "light_camera" | "light_world" => {
                if light.is_some() {
                    return Err(PyValueError::new_err(format!(
                        "{what}: light_camera and light_world cannot both be given"
                    )));
                }
                let d = DVec3::from(numbers::<3>(&key, &v)?);
                light = Some(if key == "light_camera" {
                    LightDir::Camera(d)
                } else {
                    LightDir::World(d)
                });
            }
            "ambient" => o.ambient = Some(number(&key, &v)?),
            "diffuse" => o.diffuse = Some(number(&key, &v)?),
            "scattering" => o.scattering = Some(number(&key, &v)?),
            "background" => o.background = Some(numbers::<3>(&key, &v)?),
            "range" => {
                let [lo, hi] = numbers::<2>(&key, &v)?;
                o.range = Some((lo, hi));
            }
            "threads" => o.threads = Some(count(&key, &v)?),
            "backend" => o.backend = Some(word::<Backend>(&key, &v, Backend::parse)?),
            "gpu" => o.gpu = Some(count(&key, &v)?),
            "voxel_layout" => {
                o.voxel_layout = Some(word::<VoxelLayout>(&key, &v, VoxelLayout::parse)?)
            }
            _ => {
                return Err(PyTypeError::new_err(format!(
                    "{what}() got an unexpected keyword argument '{key}'"
                )))
            }
        }
    }
    o.light = light;
    if let Some(w) = o.clamp_elevation() {
        // The command line's warning, as a Python warning.
        let py = kw.py();
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyUserWarning>(),
            &std::ffi::CString::new(w)?,
            1,
        )?;
    }
    Ok(o)
}
