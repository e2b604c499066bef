//! `Renderer`: a volume prepared once (`tvr-engine`'s `start`: the
//! backend chosen, the threads set, the memory checked, the densities
//! normalised and handed to the renderer), then frames by
//! `tvr_frame::frame` with one rank, as `tvr render` draws them. A frame
//! runs on its own thread with the GIL released, while the calling thread
//! watches for Ctrl-C and stops the frame through the renderers'
//! frame-cancel switch.

use crate::errors::IntoPy;
use crate::scene::{PyScene, Settings};
use crate::settings::{overrides, PREPARE, VIEW};
use crate::transfer::PyTransfer;
use crate::volume::PyVolume;
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tvr_composite::{Compositor, Image, LocalComm};
use tvr_frame::{FrameStats, RankData};
use tvr_scene::{Scene, TransferSource};

/// What a prepared renderer keeps.
struct State {
    /// The scene as prepared; each frame's settings override it.
    base: Scene,
    data: RankData,
    renderer: tvr_engine::Renderer,
}

/// One frame at a time in this process: the frame-cancel switch is the
/// process's, so a Ctrl-C must only ever stop the frame it was meant for.
static FRAME: Mutex<()> = Mutex::new(());

/// Where a frame's worker thread is, as its caller sees it.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for [`FRAME`].
    Waiting,
    /// Rendering: a cancel now reaches this frame only.
    Running,
    /// Returned.
    Done,
    /// The caller gave up before it ran.
    Abandoned,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A frame that panicked leaves nothing half-changed behind a lock.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `f` (a frame) on a worker thread while this thread, with the GIL
/// released, waits for it and checks for signals every 20 ms; on
/// KeyboardInterrupt (or any exception a signal handler raises) the
/// frame is cancelled between slice blocks and the exception raised.
fn interruptible<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    let phase = (Mutex::new(Phase::Waiting), Condvar::new());
    let set = |p| {
        *lock(&phase.0) = p;
        phase.1.notify_all();
    };
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let _one = lock(&FRAME);
            {
                let mut ph = lock(&phase.0);
                if *ph == Phase::Abandoned {
                    return None;
                }
                tvr_frame::clear_cancel();
                *ph = Phase::Running;
            }
            let out = f();
            set(Phase::Done);
            Some(out)
        });
        loop {
            let done = py.detach(|| {
                let ph = lock(&phase.0);
                let (ph, _) = phase
                    .1
                    .wait_timeout_while(ph, Duration::from_millis(20), |p| *p != Phase::Done)
                    .unwrap_or_else(|e| e.into_inner());
                *ph == Phase::Done
            });
            if done {
                break;
            }
            if let Err(e) = py.check_signals() {
                {
                    let mut ph = lock(&phase.0);
                    match *ph {
                        Phase::Waiting => *ph = Phase::Abandoned,
                        // Under the phase lock, so this frame is still the one running.
                        Phase::Running => tvr_frame::cancel_frame(),
                        Phase::Done | Phase::Abandoned => {}
                    }
                }
                let _ = py.detach(|| worker.join());
                return Err(e);
            }
        }
        match py.detach(|| worker.join()) {
            Ok(Some(out)) => Ok(out),
            Ok(None) => Err(PyRuntimeError::new_err("the frame was abandoned")),
            Err(p) => {
                let why = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                Err(PyRuntimeError::new_err(format!(
                    "the renderer failed: {why}"
                )))
            }
        }
    })
}

/// An image as the `(H, W, 4)` float32 array of premultiplied RGBA, row
/// 0 the top (the bytes of `tvr render -o x.npy` after its header).
fn to_array<'py>(py: Python<'py>, img: Image) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let (w, h) = (img.width, img.height);
    // [f32; 4] to f32 in place: no copy of the pixels.
    let flat: Vec<f32> = bytemuck::allocation::cast_vec(img.pixels);
    PyArray1::from_vec(py, flat).reshape([h, w, 4])
}

/// An `(H, W, 4)` float32 array as an image.
fn from_array(a: &Bound<'_, PyAny>) -> PyResult<Image> {
    let a: PyReadonlyArray3<'_, f32> = a.extract().map_err(|_| {
        PyTypeError::new_err("expected an (H, W, 4) float32 array (a rendered image)")
    })?;
    let &[h, w, c] = a.shape() else {
        unreachable!("a 3-D array")
    };
    if c != 4 {
        return Err(PyValueError::new_err(format!(
            "expected an (H, W, 4) image, got shape ({h}, {w}, {c})"
        )));
    }
    let v = a.as_array();
    let mut pixels = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            pixels.push(std::array::from_fn(|i| v[[y, x, i]]));
        }
    }
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}

/// A volume prepared for many frames.
#[pyclass(module = "translucentvr._tvr", name = "Renderer", frozen, subclass)]
pub struct PyRenderer {
    state: Mutex<State>,
    backend: String,
    note: Option<String>,
    last: Mutex<Option<(FrameStats, f64)>>,
}

#[pymethods]
impl PyRenderer {
    /// Renderer(source, tf=None, **settings)
    ///
    /// Prepares `source` — a Volume, or a Scene (Scene.read) — to render
    /// with transfer function `tf` (None: the scene's curves, or for a
    /// volume the automatic curves `tvr render` gives a bare volume file).
    /// `settings` are `render`'s keywords; `range`, `threads`, `backend`
    /// and `gpu` are fixed here, the others are defaults that each
    /// `render` call may override.
    #[new]
    #[pyo3(signature = (source, tf = None, **settings))]
    fn py_new(
        py: Python<'_>,
        source: &Bound<'_, PyAny>,
        tf: Option<&Bound<'_, PyAny>>,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyRenderer> {
        let mut scene = if let Ok(s) = source.cast::<PyScene>() {
            s.get().scene.clone()
        } else if let Ok(v) = source.cast::<PyVolume>() {
            let v = v.get();
            let mut s = Scene::for_memory(v.vol.clone());
            s.range = v.range;
            // A volume read from a file keeps that file's default view.
            s.set_orientation(v.orientation);
            s
        } else {
            return Err(PyTypeError::new_err(format!(
                "expected a Volume or a Scene to render, got {}",
                source.get_type().name()?
            )));
        };
        if let Some(tf) = tf.filter(|t| !t.is_none()) {
            let tf = tf
                .cast::<PyTransfer>()
                .map_err(|_| PyTypeError::new_err("tf: expected a TransferFunction or None"))?;
            scene.transfer = TransferSource::Inline(tf.get().tf.clone());
        }
        let o = overrides("Renderer", settings, true)?;
        scene.apply(&o).py()?;
        let (renderer, data, note) =
            interruptible(py, || tvr_engine::start_quietly(&scene, &LocalComm))?.py()?;
        Ok(PyRenderer {
            backend: renderer.describe(),
            note,
            state: Mutex::new(State {
                base: scene,
                data,
                renderer,
            }),
            last: Mutex::new(None),
        })
    }

    /// render(**settings) -> (H, W, 4) float32 array
    ///
    /// One frame: premultiplied RGBA, row 0 the top, before the
    /// background (as `tvr render -o x.npy`). `settings` override the
    /// camera, light and slices for this frame only.
    #[pyo3(signature = (**settings))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        settings: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let o = overrides("render", settings, false)?;
        let (img, stats, ms) = interruptible(py, || -> tvr_error::Result<_> {
            let mut st = lock(&self.state);
            let mut scene = st.base.clone();
            scene.apply(&o)?;
            st.data.slices = scene.slice_count(st.data.held.global);
            let t = Instant::now();
            let (img, stats) = tvr_frame::frame(
                &scene,
                &st.data,
                &st.renderer,
                &LocalComm,
                Compositor::Direct,
            );
            Ok((img, stats, t.elapsed().as_secs_f64() * 1e3))
        })?
        .py()?;
        let img = img.ok_or_else(|| PyRuntimeError::new_err("one rank got no image"))?;
        *lock(&self.last) = Some((stats, ms));
        to_array(py, img)
    }

    /// The renderer: "cpu", or "gpu: <adapter> (<type>)".
    #[getter]
    fn backend(&self) -> String {
        self.backend.clone()
    }

    /// Why this backend, when `auto` chose (the line `tvr` prints), else None.
    #[getter]
    fn note(&self) -> Option<String> {
        self.note.clone()
    }

    /// The settings frames start from, as `render`'s keywords.
    #[getter]
    fn settings(&self, py: Python<'_>) -> Settings {
        let st = py.detach(|| Settings::of(&lock(&self.state).base));
        st
    }

    /// Voxels along x, y, z of the prepared volume.
    #[getter]
    fn dims(&self, py: Python<'_>) -> (usize, usize, usize) {
        let [x, y, z] = py.detach(|| lock(&self.state).data.held.global);
        (x, y, z)
    }

    /// The last frame's figures: milliseconds in each pass (`pass1_ms`:
    /// light, `pass2_ms`: eye, `pass3_ms`: compositing) and in all
    /// (`frame_ms`), and `samples` evaluated; None before the first.
    #[getter]
    fn last_stats<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some((s, ms)) = *lock(&self.last) else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("pass1_ms", s.pass1_ms)?;
        d.set_item("pass2_ms", s.pass2_ms)?;
        d.set_item("pass3_ms", s.pass3_ms)?;
        d.set_item("frame_ms", ms)?;
        d.set_item("samples", s.samples)?;
        Ok(Some(d))
    }

    /// The keywords `render` takes, and those only a Renderer takes.
    #[classattr]
    fn keywords() -> (Vec<&'static str>, Vec<&'static str>) {
        (VIEW.to_vec(), PREPARE.to_vec())
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let [x, y, z] = py.detach(|| lock(&self.state).data.held.global);
        format!("<Renderer {x}x{y}x{z} on {}>", self.backend)
    }
}

/// to_rgb8(image, background=(0, 0, 0)) -> (H, W, 3) uint8 array
///
/// The pixels of the PNG `tvr render -o x.png` writes: the premultiplied
/// image over `background`, rounded to 8 bits.
#[pyfunction]
#[pyo3(signature = (image, background = (0.0, 0.0, 0.0)))]
pub fn to_rgb8<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    background: (f64, f64, f64),
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let img = from_array(image)?;
    let rgb = img.to_rgb8([background.0, background.1, background.2]);
    PyArray1::from_vec(py, rgb).reshape([img.height, img.width, 3])
}

/// png_bytes(image, background=(0, 0, 0)) -> bytes: the PNG file's bytes.
#[pyfunction]
#[pyo3(signature = (image, background = (0.0, 0.0, 0.0)))]
pub fn png_bytes<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    background: (f64, f64, f64),
) -> PyResult<Bound<'py, PyBytes>> {
    let img = from_array(image)?;
    let b = tvr_engine::output::png_bytes(&img, [background.0, background.1, background.2]);
    Ok(PyBytes::new(py, &b))
}

/// save_image(image, path, background=(0, 0, 0)): writes `.png` (over
/// the background) or `.npy`, by the extension, as `tvr render -o` does
/// (a temporary file renamed into place).
#[pyfunction]
#[pyo3(signature = (image, path, background = (0.0, 0.0, 0.0)))]
pub fn save_image(
    image: &Bound<'_, PyAny>,
    path: PathBuf,
    background: (f64, f64, f64),
) -> PyResult<()> {
    tvr_engine::output::check_writable(&path).py()?;
    let img = from_array(image)?;
    tvr_engine::output::write_image(&path, &img, [background.0, background.1, background.2]).py()
}
