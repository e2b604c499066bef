//! Compositing for translucentvr: premultiplied RGBA images and framelets
//! (a screen rectangle and its pixels: the sparse form that travels between
//! ranks), the *over* and transmittance-*multiply* operators, and the
//! [`Comm`] trait the compositing algorithms are written against, with the
//! in-process one-rank [`LocalComm`]. It knows nothing of volumes.

mod image;
pub use image::{over, Framelet, Image, Rect, Rgba};

/// What a frame needs from the ranks that render it. A single-process run
/// uses [`LocalComm`]; an MPI run implements the same calls over MPI.
pub trait Comm {
    /// This rank, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Exclusive scan with elementwise multiplication along `light_order`
    /// (ranks front first): on return, `map` holds the product of the maps
    /// of all ranks before this one (all ones for the first).
    fn exscan_multiply(&self, map: &mut [f32], light_order: &[usize]);
    /// Composites every rank's framelet with *over* in `eye_order` (front
    /// first) into a `width × height` image, returned on rank 0 only.
    fn composite_over(
        &self,
        framelet: Framelet,
        eye_order: &[usize],
        width: usize,
        height: usize,
    ) -> Option<Image>;
}

/// The one-rank communicator: every collective is a local copy.
#[derive(Debug, Default, Clone, Copy)]
pub struct LocalComm;

impl Comm for LocalComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn exscan_multiply(&self, map: &mut [f32], _light_order: &[usize]) {
        map.fill(1.0);
    }
    fn composite_over(
        &self,
        framelet: Framelet,
        _eye_order: &[usize],
        width: usize,
        height: usize,
    ) -> Option<Image> {
        let mut img = Image::transparent(width, height);
        img.over_framelet_below(&framelet);
        Some(img)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_comm_is_identity() {
        let c = LocalComm;
        let mut m = vec![0.3f32; 4];
        c.exscan_multiply(&mut m, &[0]);
        assert_eq!(m, vec![1.0; 4]);
        let f = Framelet {
            rect: Rect {
                x: 1,
                y: 0,
                w: 1,
                h: 2,
            },
            pixels: vec![[0.1, 0.2, 0.3, 0.5], [0.0, 0.0, 0.0, 0.25]],
        };
        let img = c.composite_over(f, &[0], 3, 2).unwrap();
        assert_eq!(img.get(1, 0), [0.1, 0.2, 0.3, 0.5]);
        assert_eq!(img.get(1, 1), [0.0, 0.0, 0.0, 0.25]);
        assert_eq!(img.get(0, 0), [0.0; 4]);
    }
}
