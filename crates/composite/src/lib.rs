//! Compositing for translucentvr: premultiplied RGBA images and framelets
//! (a screen rectangle and its pixels: the sparse form that travels between
//! ranks), the *over* operator, the [`Comm`] transport between ranks (bytes
//! only), and the compositing algorithms, one per file behind
//! [`composite`], written against it. It knows nothing of volumes. The
//! contracts are in `docs/design.md`.

mod comm;
mod direct;
mod image;
mod reduce;
mod swap;
mod threads;
pub use threads::ThreadComm;

pub use comm::{from_bytes, to_bytes, ByteOp, Comm, LocalComm};
pub use image::{over, Framelet, Image, Rect, Rgba};

/// The compositing algorithms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compositor {
    /// Direct send: each rank owns a band of rows, gets every framelet's
    /// part of it, composites, and sends the band to rank 0.
    Direct,
    /// Binary swap with folding (radix 2 of radix-k) for any rank count.
    RadixK,
    /// `MPI_Reduce` with a non-commutative *over* on whole frames, the
    /// baseline to beat.
    Reduce,
}

impl Compositor {
    /// `direct`, `radixk` or `reduce`.
    pub fn parse(s: &str) -> Result<Compositor, String> {
        match s {
            "direct" => Ok(Compositor::Direct),
            "radixk" | "radix-k" | "binaryswap" => Ok(Compositor::RadixK),
            "reduce" => Ok(Compositor::Reduce),
            w => Err(format!(
                "expected `direct`, `radixk` or `reduce`, found `{w}`"
            )),
        }
    }
}

/// Composites every rank's framelet with *over* in `eye_order` (ranks,
/// front first) into a `width × height` frame, returned on rank 0.
pub fn composite(
    comm: &dyn Comm,
    algorithm: Compositor,
    framelet: Framelet,
    eye_order: &[usize],
    width: usize,
    height: usize,
) -> Option<Image> {
    if comm.size() == 1 {
        let mut img = Image::transparent(width, height);
        img.over_framelet_below(&framelet);
        return Some(img);
    }
    match algorithm {
        Compositor::Direct => direct::composite(comm, framelet, eye_order, width, height),
        Compositor::RadixK => swap::composite(comm, framelet, eye_order, width, height),
        Compositor::Reduce => reduce::composite(comm, framelet, eye_order, width, height),
    }
}

/// A framelet another rank sent; the ranks run one program, so anything
/// else is a bug, not input.
pub(crate) fn unpack(b: &[u8]) -> Framelet {
    Framelet::from_bytes(b).expect("a framelet from another rank")
}

/// `front ∘ back` for pixels as bytes: [`over`], for the reduction.
fn over_bytes(front: &[u8], back: &mut [u8]) {
    for (f, b) in front.chunks_exact(16).zip(back.chunks_exact_mut(16)) {
        let o = over(pixel(f), pixel(b));
        for (c, v) in b.chunks_exact_mut(4).zip(o) {
            c.copy_from_slice(&v.to_ne_bytes());
        }
    }
}

/// Premultiplied *over*, pixel by pixel, as a [`ByteOp`]: what
/// `MPI_Reduce` composites with.
pub const OVER: ByteOp = ByteOp {
    unit: 16,
    apply: over_bytes,
};

/// One pixel from its 16 bytes.
fn pixel(b: &[u8]) -> Rgba {
    std::array::from_fn(|c| {
        f32::from_ne_bytes([b[4 * c], b[4 * c + 1], b[4 * c + 2], b[4 * c + 3]])
    })
}

/// `back = front · back`, element by element over `f32` maps.
fn multiply_bytes(front: &[u8], back: &mut [u8]) {
    for (f, b) in front.chunks_exact(4).zip(back.chunks_exact_mut(4)) {
        let p = f32::from_ne_bytes([f[0], f[1], f[2], f[3]])
            * f32::from_ne_bytes([b[0], b[1], b[2], b[3]]);
        b.copy_from_slice(&p.to_ne_bytes());
    }
}

/// Elementwise multiplication of `f32` transmittance maps, as a
/// [`ByteOp`]: what the light pass scans with.
pub const MULTIPLY: ByteOp = ByteOp {
    unit: 4,
    apply: multiply_bytes,
};

/// Exclusive scan with elementwise multiplication along `light_order`
/// (ranks, front first): on return `map` holds the product of the maps of
/// all ranks before this one (all ones for the first), which is exactly
/// its initial light buffer: light reaches a region only through the
/// regions before it.
pub fn exscan_multiply(comm: &dyn Comm, map: &mut [f32], light_order: &[usize]) {
    match comm.exscan(to_bytes(map), light_order, MULTIPLY) {
        Some(before) => {
            let before: Vec<f32> = from_bytes(&before).expect("a light map of whole floats");
            map.copy_from_slice(&before);
        }
        None => map.fill(1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_comm_composites_its_framelet() {
        let f = Framelet {
            rect: Rect {
                x: 1,
                y: 0,
                w: 1,
                h: 2,
            },
            pixels: vec![[0.1, 0.2, 0.3, 0.5], [0.0, 0.0, 0.0, 0.25]],
        };
        let img = composite(&LocalComm, Compositor::Direct, f.clone(), &[0], 3, 2).unwrap();
        assert_eq!(img.get(1, 0), [0.1, 0.2, 0.3, 0.5]);
        assert_eq!(img.get(1, 1), [0.0, 0.0, 0.0, 0.25]);
        assert_eq!(img.get(0, 0), [0.0; 4]);
        assert_eq!(Framelet::from_bytes(&f.to_bytes()), Some(f.clone()));
        let mut m = vec![0.5f32; 3];
        exscan_multiply(&LocalComm, &mut m, &[0]);
        assert_eq!(m, vec![1.0; 3]);
    }
}
