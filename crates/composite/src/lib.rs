//! Compositing for translucentvr: premultiplied RGBA images and framelets
//! (a screen rectangle and its pixels: the sparse form that travels between
//! ranks), the *over* operator, and the compositing algorithms, one per file
//! behind [`composite`], written against the small [`Comm`] trait. It knows
//! nothing of volumes.

mod direct;
mod image;
mod reduce;
mod swap;
mod threads;
pub use threads::ThreadComm;

pub use image::{over, Framelet, Image, Rect, Rgba};

/// What the ranks of a frame can do together. A single-process run uses
/// [`LocalComm`]; an MPI run implements the same calls over MPI.
pub trait Comm {
    /// This rank, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Sends `outgoing[r]` to every rank `r` (its own included) and returns
    /// what each rank sent to this one, indexed by sender. Collective.
    fn exchange(&self, outgoing: Vec<Vec<f32>>) -> Vec<Vec<f32>>;
    /// Sends `data` to rank `to` (blocking until it can be reused).
    fn send(&self, data: &[f32], to: usize);
    /// Receives what rank `from` sends.
    fn recv(&self, from: usize) -> Vec<f32>;
    /// Sends `data` to rank `to` and receives from rank `from` at once.
    fn send_recv(&self, data: &[f32], to: usize, from: usize) -> Vec<f32>;
    /// `MPI_Reduce` with premultiplied *over* of whole frames on a
    /// communicator ordered by `eye_order` (front first); rank 0 gets the
    /// result. Collective.
    fn reduce_over(&self, frame: Vec<f32>, eye_order: &[usize]) -> Option<Vec<f32>>;
    /// The smallest `lo` and largest `hi` over all ranks.
    fn all_min_max(&self, lo: f64, hi: f64) -> (f64, f64);
    /// Elementwise sum over all ranks, in place.
    fn all_sum(&self, v: &mut [u64]);
    /// Every rank's `v` on rank 0 (indexed by rank), `None` elsewhere.
    fn gather(&self, v: &[f64]) -> Option<Vec<Vec<f64>>>;
    /// Bytes this rank has sent since the last call.
    fn take_bytes_sent(&self) -> u64;
}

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

/// A framelet as it travels: `[x, y, w, h, pixels…]` (small integers are
/// exact in `f32`).
pub(crate) fn pack(f: &Framelet) -> Vec<f32> {
    let mut v = Vec::with_capacity(4 + 4 * f.pixels.len());
    v.extend([f.rect.x, f.rect.y, f.rect.w, f.rect.h].map(|c| c as f32));
    for p in &f.pixels {
        v.extend_from_slice(p);
    }
    v
}

/// The inverse of [`pack`].
pub(crate) fn unpack(v: &[f32]) -> Framelet {
    let [x, y, w, h] = [v[0], v[1], v[2], v[3]].map(|c| c as usize);
    let pixels = v[4..]
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    Framelet {
        rect: Rect { x, y, w, h },
        pixels,
    }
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
    fn exchange(&self, outgoing: Vec<Vec<f32>>) -> Vec<Vec<f32>> {
        outgoing
    }
    fn send(&self, _data: &[f32], _to: usize) {
        unreachable!("one rank never sends")
    }
    fn recv(&self, _from: usize) -> Vec<f32> {
        unreachable!("one rank never receives")
    }
    fn send_recv(&self, data: &[f32], _to: usize, _from: usize) -> Vec<f32> {
        data.to_vec()
    }
    fn reduce_over(&self, frame: Vec<f32>, _eye_order: &[usize]) -> Option<Vec<f32>> {
        Some(frame)
    }
    fn all_min_max(&self, lo: f64, hi: f64) -> (f64, f64) {
        (lo, hi)
    }
    fn all_sum(&self, _v: &mut [u64]) {}
    fn gather(&self, v: &[f64]) -> Option<Vec<Vec<f64>>> {
        Some(vec![v.to_vec()])
    }
    fn take_bytes_sent(&self) -> u64 {
        0
    }
}

/// Exclusive scan with elementwise multiplication along `light_order`
/// (ranks, front first): on return `map` holds the product of the maps of
/// all ranks before this one (all ones for the first). A pipeline along the
/// order: each rank waits for the product of those before it.
pub fn exscan_multiply(comm: &dyn Comm, map: &mut [f32], light_order: &[usize]) {
    let me = comm.rank();
    let pos = light_order
        .iter()
        .position(|&r| r == me)
        .expect("rank in light order");
    let product = if pos == 0 {
        vec![1.0; map.len()]
    } else {
        comm.recv(light_order[pos - 1])
    };
    if pos + 1 < light_order.len() {
        let next: Vec<f32> = product.iter().zip(map.iter()).map(|(a, b)| a * b).collect();
        comm.send(&next, light_order[pos + 1]);
    }
    map.copy_from_slice(&product);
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
        assert_eq!(unpack(&pack(&f)), f);
        let mut m = vec![0.5f32; 3];
        exscan_multiply(&LocalComm, &mut m, &[0]);
        assert_eq!(m, vec![1.0; 3]);
    }
}
