//! [`Comm`] over MPI (the `mpi` crate, over the system's OpenMPI or MPICH).

use mpi::collective::UnsafeUserOperation;
use mpi::datatype::{MutView, UserDatatype, View};
use mpi::environment::Universe;
use mpi::ffi::MPI_Datatype;
use mpi::topology::{Color, SimpleCommunicator};
use mpi::traits::*;
use std::cell::Cell;
use std::os::raw::{c_int, c_void};
use std::sync::Mutex;
use tvr_composite::{ByteOp, Comm};

/// The MPI world as a [`Comm`]. Dropping it finalises MPI.
pub struct MpiComm {
    world: SimpleCommunicator,
    sent: Cell<u64>,
    // Last, so MPI is finalised after the communicator is gone.
    _universe: Universe,
}

impl MpiComm {
    /// Initialises MPI; `None` if it was initialised already.
    pub fn init() -> Option<MpiComm> {
        let universe = mpi::initialize()?;
        let world = universe.world();
        Some(MpiComm {
            world,
            sent: Cell::new(0),
            _universe: universe,
        })
    }

    fn count(&self, bytes: usize) {
        self.sent.set(self.sent.get() + bytes as u64);
    }
}

/// The operation of the reduction in progress. MPI calls a user operation
/// through a bare C function with no room for context, so the one that
/// [`MpiComm::reduce`] was given waits here while it runs (one reduction
/// at a time: the ranks run one thread of MPI calls).
static CURRENT_OP: Mutex<Option<ByteOp>> = Mutex::new(None);

/// MPI's side of [`CURRENT_OP`]: `inout = in ∘ inout` over `len` elements
/// of `unit` bytes; MPI hands the partial result of the lower ranks (nearer
/// the front of the order) as `in`.
unsafe extern "C" fn byte_op(
    invec: *mut c_void,
    inoutvec: *mut c_void,
    len: *mut c_int,
    _datatype: *mut MPI_Datatype,
) {
    let op = CURRENT_OP
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .expect("a reduction is in progress");
    // SAFETY: MPI passes a valid count and two distinct buffers of `len`
    // elements of the contiguous `unit`-byte datatype the reduction was
    // started with.
    let (a, b) = unsafe {
        let n = *len as usize * op.unit;
        (
            std::slice::from_raw_parts(invec as *const u8, n),
            std::slice::from_raw_parts_mut(inoutvec as *mut u8, n),
        )
    };
    (op.apply)(a, b);
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn send(&self, data: &[u8], to: usize) {
        self.count(data.len());
        self.world.process_at_rank(to as i32).send(data);
    }

    fn recv(&self, from: usize) -> Vec<u8> {
        self.world
            .process_at_rank(from as i32)
            .receive_vec::<u8>()
            .0
    }

    fn send_recv(&self, data: &[u8], to: usize, from: usize) -> Vec<u8> {
        self.count(data.len());
        mpi::request::scope(|scope| {
            let q = self
                .world
                .process_at_rank(to as i32)
                .immediate_send(scope, data);
            let got = self
                .world
                .process_at_rank(from as i32)
                .receive_vec::<u8>()
                .0;
            q.wait();
            got
        })
    }

    fn exchange(&self, mut outgoing: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let me = self.rank();
        let n = self.size();
        let own = std::mem::take(&mut outgoing[me]);
        let mut incoming: Vec<Vec<u8>> = vec![Vec::new(); n];
        mpi::request::scope(|scope| {
            let mut requests = Vec::new();
            for (r, data) in outgoing.iter().enumerate() {
                if r != me {
                    self.count(data.len());
                    requests.push(
                        self.world
                            .process_at_rank(r as i32)
                            .immediate_send(scope, &data[..]),
                    );
                }
            }
            for (r, slot) in incoming.iter_mut().enumerate() {
                if r != me {
                    *slot = self.world.process_at_rank(r as i32).receive_vec::<u8>().0;
                }
            }
            for q in requests {
                q.wait();
            }
        });
        incoming[me] = own;
        incoming
    }

    fn barrier(&self) {
        self.world.barrier();
    }

    fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    fn take_bytes_sent(&self) -> u64 {
        self.sent.replace(0)
    }

    /// `MPI_Reduce` on a communicator ordered by `order`, elements as a
    /// contiguous datatype of `op.unit` bytes so MPI never splits one.
    fn reduce(&self, data: Vec<u8>, order: &[usize], op: ByteOp) -> Option<Vec<u8>> {
        let me = self.rank();
        let key = order
            .iter()
            .position(|&r| r == me)
            .expect("rank in the order");
        let ordered = self
            .world
            .split_by_color_with_key(Color::with_value(0), key as i32)
            .expect("every rank is in the ordered communicator");
        // World rank 0 gets the result; in the ordered communicator it is
        // at its position in the order.
        let root = order
            .iter()
            .position(|&r| r == 0)
            .expect("rank 0 in the order") as i32;
        let element = UserDatatype::contiguous(op.unit as i32, &u8::equivalent_datatype());
        let count = (data.len() / op.unit) as i32;
        *CURRENT_OP.lock().unwrap_or_else(|e| e.into_inner()) = Some(op);
        // SAFETY: `byte_op` reads and writes `len` whole elements of the
        // datatype it is given, as MPI requires of a user operation.
        let mpi_op = unsafe { UnsafeUserOperation::associative(byte_op) };
        self.count(data.len());
        // SAFETY: `count` elements of `op.unit` bytes lie in `data`.
        let send = unsafe { View::with_count_and_datatype(&data[..], count, &element) };
        let out = if me == 0 {
            let mut out = vec![0u8; data.len()];
            {
                // SAFETY: `out` is as long as `data`.
                let mut recv =
                    unsafe { MutView::with_count_and_datatype(&mut out[..], count, &element) };
                ordered
                    .process_at_rank(root)
                    .reduce_into_root(&send, &mut recv, &mpi_op);
            }
            Some(out)
        } else {
            ordered.process_at_rank(root).reduce_into(&send, &mpi_op);
            None
        };
        *CURRENT_OP.lock().unwrap_or_else(|e| e.into_inner()) = None;
        out
    }
}
