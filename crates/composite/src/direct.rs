//! Direct send: rank `b` owns the band of rows `[⌊b·H/N⌋, ⌊(b+1)·H/N⌋)`;
//! every rank sends each owner the part of its framelet inside that band
//! (only its rectangle travels), the owner composites the parts in eye
//! order, and the bands go to rank 0.

use crate::{unpack, Comm, Framelet, Image, Rect};

/// Rows of band `b` of `n` over `height` rows.
pub(crate) fn band(b: usize, n: usize, height: usize) -> (usize, usize) {
    (b * height / n, (b + 1) * height / n)
}

pub(crate) fn composite(
    comm: &dyn Comm,
    framelet: Framelet,
    eye_order: &[usize],
    width: usize,
    height: usize,
) -> Option<Image> {
    let n = comm.size();
    let outgoing = (0..n)
        .map(|b| {
            let (y0, y1) = band(b, n, height);
            framelet.rows(y0, y1).to_bytes()
        })
        .collect();
    let incoming = comm.exchange(outgoing);
    let (y0, y1) = band(comm.rank(), n, height);
    let mut mine = Image::transparent(width, height);
    let mut active = Rect::default();
    for &r in eye_order {
        let piece = unpack(&incoming[r]);
        active = active.union(&piece.rect);
        mine.over_framelet_below(&piece);
    }
    let active = active.rows(y0, y1);
    gather_rows(comm, mine, active, height)
}

/// Every rank's finished `active` part of `img` to rank 0.
pub(crate) fn gather_rows(
    comm: &dyn Comm,
    img: Image,
    active: Rect,
    height: usize,
) -> Option<Image> {
    let _ = height;
    let part = img.framelet(active);
    if comm.rank() != 0 {
        comm.send(&part.to_bytes(), 0);
        return None;
    }
    let mut out = Image::transparent(img.width, img.height);
    out.over_framelet_below(&part);
    for r in 1..comm.size() {
        out.over_framelet_below(&unpack(&comm.recv(r)));
    }
    Some(out)
}
