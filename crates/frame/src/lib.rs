//! The frame of translucentvr, written once: the seed's three passes
//! ([`render_frame`], [`frame`]) over any number of ranks of a
//! [`tvr_composite::Comm`], the decomposition of the volume over them
//! ([`Layout`]: `objdiv` bricks, `halfvecdiv` slabs, the `auto` cost model;
//! the regions' light and eye orders), each rank's share of the data
//! ([`prepare`]: its held voxels, flipped, normalised over the range all
//! ranks agree on, classified), and the [`RegionRenderer`] trait through
//! which a renderer plugs in. A single-process run is this code with one
//! rank and [`tvr_composite::LocalComm`]. The contracts are in
//! `docs/design.md` ("Distribution", "Conventions").

mod agree;
mod bricks;
mod layout;
mod renderer;
pub mod screen;
mod share;
mod three_pass;

pub use agree::{all_gather_f64, all_min_max, all_sum};
pub use bricks::{balanced_ranges, brick_grid, cut, eye_order, light_order, Brick};
pub use layout::{auto_decomposition, Layout, Split};
pub use renderer::{
    cancel_frame, clear_cancel, frame_cancelled, Held, Job, PassStats, Region, RegionRenderer,
    Shading, EYE_EPSILON, LIGHT_EPSILON,
};
pub use share::{prepare, RankData};
pub use three_pass::{frame, render_frame, FrameStats};
/// The held densities a renderer is prepared with.
pub use tvr_volume::Quantised;
