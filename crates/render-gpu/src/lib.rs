//! The GPU half-angle renderer of one region, on wgpu (Vulkan): the same
//! two passes as `tvr-render-cpu` — pass 1, the region's light
//! transmittance; pass 2, its shadowed framelet — in compute shaders, one
//! dispatch per slice and step, on the same slicing plan, curves evaluated
//! exactly, the same opacity correction, light-buffer update, forward
//! scattering and ownership rule (docs/design.md, "Optical model",
//! "Precision"). [`GpuRenderer`] implements [`tvr_frame::RegionRenderer`],
//! so the frame, `render`, `bench`, `serve` and `demo` run it as they run
//! the CPU renderer.
//!
//! Adapters: [`open`] takes a hardware adapter (discrete, integrated or
//! virtual GPU) or, only when asked to, a software one (lavapipe), the
//! `N`th of [`adapters`] when given an index.

mod adapter;
mod renderer;

pub use adapter::{adapters, open, AdapterSummary, Want};
pub use renderer::{GpuRenderer, VolumeFormat};
