//! `translucentvr._tvr`, the Rust half of the Python package: volumes from
//! numpy arrays or files, transfer functions, scenes, and a renderer that
//! keeps a volume prepared. Everything renders through `tvr-engine`'s
//! `start` and `tvr_frame::frame` with one rank — the code `tvr render`
//! runs — so a frame equals the binary's bit for bit. The Python layer
//! (`python/translucentvr`) adds the picture type and the keyword API.

mod errors;
mod render;
mod scene;
mod settings;
mod transfer;
mod volume;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _tvr(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<volume::PyVolume>()?;
    m.add_class::<transfer::PyTransfer>()?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<render::PyRenderer>()?;
    m.add_function(wrap_pyfunction!(volume::read, m)?)?;
    m.add_function(wrap_pyfunction!(render::to_rgb8, m)?)?;
    m.add_function(wrap_pyfunction!(render::png_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(render::save_image, m)?)?;
    Ok(())
}
