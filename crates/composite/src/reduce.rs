//! The baseline: every rank expands its framelet to a whole frame and a
//! reduction (`MPI_Reduce` under MPI) composites the frames with the
//! non-commutative [`crate::OVER`] along the eye order. Transparent pixels
//! travel too.

use crate::{from_bytes, to_bytes, Comm, Framelet, Image, OVER};

pub(crate) fn composite(
    comm: &dyn Comm,
    framelet: Framelet,
    eye_order: &[usize],
    width: usize,
    height: usize,
) -> Option<Image> {
    let mut frame = Image::transparent(width, height);
    frame.over_framelet_below(&framelet);
    let out = comm.reduce(to_bytes(&frame.pixels).to_vec(), eye_order, OVER)?;
    Some(Image {
        width,
        height,
        pixels: from_bytes(&out).expect("a reduced frame of whole pixels"),
    })
}
