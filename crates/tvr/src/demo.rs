//! The demo's embedded default (its volume is `synthetic:128x128x128`): the synthetic volume (made in code: a
//! Kniss-style noise cloud around a dense torus) with built-in curves, so
//! `tvr demo` needs no files at all.

use tvr_transfer::{Curve, TransferFunction};

/// Edge length of the demo volume in voxels.
pub const DEMO_SIZE: usize = 128;

/// Built-in curves: a bluish translucent cloud, an opaque warm torus.
pub fn demo_transfer() -> TransferFunction {
    let c = |p: &[(f64, f64)]| Curve::new(p.to_vec()).expect("valid demo curve");
    TransferFunction {
        curves: [
            c(&[(0.0, 0.55), (0.5, 0.75), (0.8, 1.0), (1.0, 1.0)]),
            c(&[(0.0, 0.7), (0.5, 0.8), (0.8, 0.55), (1.0, 0.5)]),
            c(&[(0.0, 1.0), (0.5, 0.95), (0.8, 0.25), (1.0, 0.2)]),
            c(&[
                (0.0, 0.0),
                (0.06, 0.0),
                (0.3, 0.025),
                (0.6, 0.05),
                (0.8, 0.5),
                (1.0, 0.6),
            ]),
        ],
    }
}
