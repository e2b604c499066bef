//! The light buffers of pass 2's ring and, per buffer, where it may differ
//! from the newest one (the texels a light update must rewrite).

use crate::context::hull;
use crate::light::LightBuffer;
use std::ops::Range;

/// The light buffers `T_j` of a render pass in a ring of `n` slots: `T_j`
/// in slot `(j − first) mod n`, each slot starting as `T_first`. The light
/// update of slice `k` writes `T_{k+1}` from `T_k`; the eye pass draws a
/// block of slices `[k0, k1)` with `T_{k0}..T_{k1−1}` while the updates of
/// slices `k1 − 1` onward write the next block's buffers into the other
/// half of the ring (taken out of it meanwhile, [`Ring::take`]).
pub(crate) struct Ring {
    first: usize,
    bufs: Vec<LightBuffer>,
    /// Per slot, where its buffer may differ from the newest one.
    stale: Vec<Touched>,
    /// Per slot, the `j` of the `T_j` it holds.
    held: Vec<usize>,
}

/// The ring's buffers, read-only.
#[derive(Clone, Copy)]
pub(crate) struct Buffers<'r> {
    first: usize,
    bufs: &'r [LightBuffer],
}

impl<'r> Buffers<'r> {
    /// `T_j`'s buffer (that slot's).
    pub(crate) fn get(self, j: usize) -> &'r LightBuffer {
        &self.bufs[(j - self.first) % self.bufs.len()]
    }
}

impl Ring {
    /// A ring of the copies `bufs` of `T_first`.
    pub(crate) fn new(bufs: Vec<LightBuffer>, first: usize) -> Ring {
        let (n, res) = (bufs.len(), bufs.first().map_or(0, |b| b.res));
        Ring {
            first,
            bufs,
            stale: vec![Touched::none(res); n],
            held: vec![first; n],
        }
    }

    /// The slot of `T_j`, as a function that holds no borrow of the ring.
    pub(crate) fn slots(&self) -> impl Fn(usize) -> usize + Copy + Send + Sync {
        let (first, n) = (self.first, self.bufs.len());
        move |j| (j - first) % n
    }

    /// The slots of `T_j`, `j` in `js`, taken out of the ring (empty
    /// buffers left in their place), to be written and [`Ring::put`] back.
    pub(crate) fn take(&mut self, js: Range<usize>) -> Vec<LightBuffer> {
        let slot = self.slots();
        js.map(|j| {
            let b = &mut self.bufs[slot(j)];
            let res = b.res;
            std::mem::replace(b, LightBuffer { res, t: Vec::new() })
        })
        .collect()
    }

    /// `bufs` back into the slots of `T_{j0}, T_{j0+1}, …`, as those.
    pub(crate) fn put(&mut self, j0: usize, bufs: Vec<LightBuffer>) {
        let slot = self.slots();
        for (i, b) in bufs.into_iter().enumerate() {
            self.bufs[slot(j0 + i)] = b;
            self.held[slot(j0 + i)] = j0 + i;
        }
    }

    /// The buffers, to read, and every slot's stale texels, to update.
    pub(crate) fn parts(&mut self) -> (Buffers<'_>, &mut [Touched]) {
        let view = Buffers {
            first: self.first,
            bufs: &self.bufs,
        };
        (view, &mut self.stale)
    }

    /// Each slot's buffer with the `j` of the `T_j` it holds.
    pub(crate) fn into_held(self) -> Vec<(usize, LightBuffer)> {
        self.held.into_iter().zip(self.bufs).collect()
    }
}

/// Per light-buffer row, the texels where a buffer of the ring may differ
/// from the newest light buffer (`None`: none), and the rows that holds
/// (`y0 > y1`: none). [`Ctx::light_slice`] leaves in it the texels the
/// update wrote.
#[derive(Clone)]
pub(crate) struct Touched {
    pub(crate) cols: Vec<Option<(usize, usize)>>,
    pub(crate) rows: (usize, usize),
}

impl Touched {
    /// No texel.
    pub(crate) fn none(res: usize) -> Touched {
        Touched {
            cols: vec![None; res],
            rows: (1, 0),
        }
    }

    /// Every texel: after a blur every texel may have changed.
    pub(crate) fn all(res: usize) -> Touched {
        Touched {
            cols: vec![Some((0, res - 1)); res],
            rows: (0, res - 1),
        }
    }

    /// Grows each row's columns to cover `other`'s too.
    pub(crate) fn add(&mut self, other: &Touched) {
        let (y0, y1) = other.rows;
        if y0 > y1 {
            return;
        }
        for (mine, &theirs) in self.cols[y0..=y1].iter_mut().zip(&other.cols[y0..=y1]) {
            *mine = hull(*mine, theirs);
        }
        let mine = Some(self.rows).filter(|r| r.0 <= r.1);
        self.rows = hull(mine, Some((y0, y1))).unwrap_or((1, 0));
    }
}
