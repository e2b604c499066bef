//! The baseline: every rank expands its framelet to a whole frame and
//! `MPI_Reduce` composites the frames with a non-commutative *over* on a
//! communicator ordered front to back. Transparent pixels travel too.

use crate::{Comm, Framelet, Image};

pub(crate) fn composite(
    comm: &dyn Comm,
    framelet: Framelet,
    eye_order: &[usize],
    width: usize,
    height: usize,
) -> Option<Image> {
    let mut frame = Image::transparent(width, height);
    frame.over_framelet_below(&framelet);
    let flat: Vec<f32> = frame.pixels.iter().flatten().copied().collect();
    let out = comm.reduce_over(flat, eye_order)?;
    Some(Image {
        width,
        height,
        pixels: out
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
    })
}
