//! The transport between the ranks of a frame: bytes, nothing else. What
//! travels (framelets, light maps, settings, statistics) is encoded by the
//! code that sends it; the [`Comm`] only moves it, counts it, and folds it
//! with an operation the caller names.

/// An operation that folds one rank's elements into another's, element by
/// element: `inout[i] = input[i] ∘ inout[i]`, where `input` comes from the
/// rank earlier in the order (nearer the eye, or nearer the light). It must
/// be associative; it need not commute (*over* does not).
#[derive(Debug, Clone, Copy)]
pub struct ByteOp {
    /// Bytes of one element; no element is ever split between calls.
    pub unit: usize,
    /// The fold, over whole elements (`input.len() == inout.len()`, a
    /// multiple of `unit`).
    pub apply: fn(input: &[u8], inout: &mut [u8]),
}

/// What the ranks of a frame can do together: move bytes. A single process
/// uses [`LocalComm`]; the MPI communicator (crate `tvr-mpi`) and the
/// threads of [`crate::ThreadComm`] implement the same calls. The provided
/// methods are written once over `send`/`recv`/`exchange`; a transport may
/// replace them with its own collectives.
pub trait Comm {
    /// This rank, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Sends `data` to rank `to` (blocking until it can be reused).
    fn send(&self, data: &[u8], to: usize);
    /// Receives what rank `from` sends next.
    fn recv(&self, from: usize) -> Vec<u8>;
    /// Sends `data` to rank `to` and receives from rank `from` at once (no
    /// deadlock when two ranks swap).
    fn send_recv(&self, data: &[u8], to: usize, from: usize) -> Vec<u8>;
    /// Sends `outgoing[r]` to every rank `r` (its own included) and returns
    /// what each rank sent to this one, indexed by sender. Collective.
    fn exchange(&self, outgoing: Vec<Vec<u8>>) -> Vec<Vec<u8>>;
    /// Waits until every rank has called it. Collective.
    fn barrier(&self);
    /// Ends every rank of the job with exit status `code`.
    fn abort(&self, code: i32) -> !;
    /// Bytes this rank has sent to other ranks since the last call.
    fn take_bytes_sent(&self) -> u64;

    /// Every rank's `data`, indexed by rank, on every rank. Collective.
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        self.exchange(vec![data.to_vec(); self.size()])
    }

    /// Exclusive scan along `order` (ranks, first first): returns the fold
    /// by `op` of the data of every rank before this one in `order`, `None`
    /// for the first. A pipeline: each rank waits for the fold of those
    /// before it and passes on the fold with its own data. Collective over
    /// the ranks in `order`.
    fn exscan(&self, data: &[u8], order: &[usize], op: ByteOp) -> Option<Vec<u8>> {
        let pos = position(order, self.rank());
        let before = (pos > 0).then(|| self.recv(order[pos - 1]));
        if pos + 1 < order.len() {
            let mut next = data.to_vec();
            if let Some(b) = &before {
                (op.apply)(b, &mut next);
            }
            self.send(&next, order[pos + 1]);
        }
        before
    }

    /// Reduction along `order` (ranks, first first): rank 0 gets
    /// `d[order[0]] ∘ d[order[1]] ∘ …`, the others `None`. Collective.
    fn reduce(&self, data: Vec<u8>, order: &[usize], op: ByteOp) -> Option<Vec<u8>> {
        if self.rank() != 0 {
            self.send(&data, 0);
            return None;
        }
        let mut all: Vec<Option<Vec<u8>>> = (0..self.size()).map(|_| None).collect();
        all[0] = Some(data);
        for (r, slot) in all.iter_mut().enumerate().skip(1) {
            *slot = Some(self.recv(r));
        }
        // Folded from the back: `inout` always holds what lies behind.
        let mut it = order.iter().rev();
        let mut acc = all[*it.next()?].take()?;
        for &r in it {
            let front = all[r].take()?;
            (op.apply)(&front, &mut acc);
        }
        Some(acc)
    }
}

/// Where `rank` stands in `order`; every rank of a collective is in it.
pub(crate) fn position(order: &[usize], rank: usize) -> usize {
    order
        .iter()
        .position(|&r| r == rank)
        .expect("every rank of a collective is in its order")
}

/// The one-rank communicator: a rank alone never sends, and every
/// collective is a local copy.
#[derive(Debug, Default, Clone, Copy)]
pub struct LocalComm;

impl Comm for LocalComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn send(&self, _data: &[u8], _to: usize) {
        unreachable!("one rank never sends")
    }
    fn recv(&self, _from: usize) -> Vec<u8> {
        unreachable!("one rank never receives")
    }
    fn send_recv(&self, data: &[u8], _to: usize, _from: usize) -> Vec<u8> {
        data.to_vec()
    }
    fn exchange(&self, outgoing: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        outgoing
    }
    fn barrier(&self) {}
    fn abort(&self, code: i32) -> ! {
        std::process::exit(code)
    }
    fn take_bytes_sent(&self) -> u64 {
        0
    }
}

/// The bytes of a slice of plain numbers (no copy), as they travel.
pub fn to_bytes<T: bytemuck::Pod>(v: &[T]) -> &[u8] {
    bytemuck::cast_slice(v)
}

/// Plain numbers from bytes that [`to_bytes`] made (one copy: received
/// bytes carry no alignment). `None` if the length is not a whole number
/// of them.
pub fn from_bytes<T: bytemuck::Pod>(b: &[u8]) -> Option<Vec<T>> {
    b.len()
        .is_multiple_of(std::mem::size_of::<T>())
        .then(|| bytemuck::pod_collect_to_vec(b))
}
