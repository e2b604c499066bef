//! `Scene`: a seed config, TOML scene or bare volume file, read as
//! `tvr render` reads it.

use crate::errors::IntoPy;
use pyo3::prelude::*;
use std::path::PathBuf;
use tvr_scene::{LightDir, Scene};

/// A scene file as `tvr render` reads it: the volume, the curves, the
/// camera, the light and the settings (flags are given to `render`).
#[pyclass(module = "translucentvr._tvr", name = "Scene", frozen)]
pub struct PyScene {
    /// The scene.
    pub scene: Scene,
}

#[pymethods]
impl PyScene {
    /// Scene.read(path)
    ///
    /// Reads a seed 9-line config, a TOML scene, or a bare volume file
    /// (automatic curves); the volume itself is read when it renders.
    #[staticmethod]
    fn read(py: Python<'_>, path: PathBuf) -> PyResult<PyScene> {
        let scene = py.detach(|| Scene::load(&path)).py()?;
        Ok(PyScene { scene })
    }

    /// The scene file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.scene.path.clone()
    }

    /// The volume file it names.
    #[getter]
    fn volume(&self) -> PathBuf {
        self.scene.volume.clone()
    }

    /// The scene's settings, named as `render`'s keywords (None: the
    /// default, e.g. slices ⌈1.5·max dim⌉).
    #[getter]
    fn settings(&self) -> Settings {
        Settings::of(&self.scene)
    }

    fn __repr__(&self) -> String {
        format!("Scene.read({:?})", self.scene.path)
    }
}

/// A scene's settings as `render`'s keywords.
#[derive(IntoPyObject)]
pub struct Settings {
    width: usize,
    height: usize,
    azimuth: f64,
    elevation: f64,
    distance: f64,
    fov: f64,
    up: &'static str,
    slices: Option<usize>,
    shadow_res: usize,
    light_camera: Option<[f64; 3]>,
    light_world: Option<[f64; 3]>,
    ambient: f64,
    diffuse: f64,
    scattering: f64,
    background: [f64; 3],
    range: Option<(f64, f64)>,
    flipped: bool,
}

impl Settings {
    /// The settings of `s`.
    pub fn of(s: &Scene) -> Settings {
        let c = &s.camera;
        let (light_camera, light_world) = match s.light.dir {
            LightDir::Camera(v) => (Some(v.to_array()), None),
            LightDir::World(v) => (None, Some(v.to_array())),
        };
        Settings {
            width: c.width,
            height: c.height,
            azimuth: c.azimuth,
            elevation: c.elevation,
            distance: c.distance,
            fov: c.fov_y,
            up: c.up.name(),
            slices: s.render.slices,
            shadow_res: s.render.shadow_res,
            light_camera,
            light_world,
            ambient: s.light.ambient,
            diffuse: s.light.diffuse,
            scattering: s.light.scattering,
            background: s.render.background,
            range: s.range,
            flipped: s.flipped,
        }
    }
}
