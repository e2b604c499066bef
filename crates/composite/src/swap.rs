//! Binary swap with folding, radix 2 of radix-k, for any rank count. In eye
//! order, the first `N − P` pairs (`P` the largest power of two ≤ `N`) fold:
//! the back one sends its framelet to the front one. The `P` that remain
//! swap halves of their rows in `log2 P` rounds, each compositing its half
//! with the partner's (the block nearer the eye in front), so each ends
//! with `1/P` of the rows finished; those go to rank 0. Only the rectangle
//! of non-transparent pixels of each half travels.

use crate::direct::gather_rows;
use crate::{unpack, Comm, Framelet, Image, Rect};

pub(crate) fn composite(
    comm: &dyn Comm,
    framelet: Framelet,
    eye_order: &[usize],
    width: usize,
    height: usize,
) -> Option<Image> {
    let n = comm.size();
    let me = comm.rank();
    let pos = eye_order
        .iter()
        .position(|&r| r == me)
        .expect("rank in eye order");
    let p = 1usize << (usize::BITS - 1 - n.leading_zeros());
    let extra = n - p;
    let mut img = Image::transparent(width, height);
    img.over_framelet_below(&framelet);
    let mut active = framelet.rect;
    // Folding: positions 2i + 1 < 2·extra hand their framelet to 2i.
    let index = if pos < 2 * extra {
        if pos % 2 == 1 {
            comm.send(&framelet.to_bytes(), eye_order[pos - 1]);
            // Out of the swap; nothing of the frame stays here.
            return gather_rows(comm, img, Rect::default(), height);
        }
        let behind = unpack(&comm.recv(eye_order[pos + 1]));
        active = active.union(&behind.rect);
        img.over_framelet_below(&behind);
        pos / 2
    } else {
        pos - extra
    };
    // The swapping ranks by their index, in eye order.
    let swapper = |q: usize| {
        if q < extra {
            eye_order[2 * q]
        } else {
            eye_order[q + extra]
        }
    };
    let (mut y0, mut y1) = (0usize, height);
    let mut bit = 1;
    while bit < p {
        let partner = index ^ bit;
        let mid = (y0 + y1) / 2;
        let (keep, give) = if index & bit == 0 {
            ((y0, mid), (mid, y1))
        } else {
            ((mid, y1), (y0, mid))
        };
        let out = img.framelet(active.rows(give.0, give.1));
        let got = unpack(&comm.send_recv(&out.to_bytes(), swapper(partner), swapper(partner)));
        if partner < index {
            img.over_framelet_above(&got);
        } else {
            img.over_framelet_below(&got);
        }
        active = active.rows(keep.0, keep.1).union(&got.rect);
        (y0, y1) = keep;
        bit <<= 1;
    }
    gather_rows(comm, img, active.rows(y0, y1), height)
}
