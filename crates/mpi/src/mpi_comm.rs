//! [`Comm`] over MPI (the `mpi` crate, over the system's OpenMPI or MPICH).

use mpi::collective::{SystemOperation, UnsafeUserOperation};
use mpi::datatype::{MutView, UserDatatype, View};
use mpi::environment::Universe;
use mpi::ffi::MPI_Datatype;
use mpi::topology::{Color, SimpleCommunicator};
use mpi::traits::*;
use std::cell::Cell;
use std::os::raw::{c_int, c_void};
use tvr_composite::{over, Comm};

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

    /// Ends every rank of the job with `code` (`MPI_Abort`).
    pub fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    fn count(&self, floats: usize) {
        self.sent.set(self.sent.get() + 4 * floats as u64);
    }
}

/// `inout = in over inout`, pixel by pixel: MPI hands the operation the
/// partial result of the lower ranks (nearer the eye) as `in`.
unsafe extern "C" fn over_op(
    invec: *mut c_void,
    inoutvec: *mut c_void,
    len: *mut c_int,
    _datatype: *mut MPI_Datatype,
) {
    // SAFETY: MPI passes `len` elements of the 4-float pixel datatype.
    let n = unsafe { *len } as usize * 4;
    let a = unsafe { std::slice::from_raw_parts(invec as *const f32, n) };
    let b = unsafe { std::slice::from_raw_parts_mut(inoutvec as *mut f32, n) };
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact_mut(4)) {
        let o = over([x[0], x[1], x[2], x[3]], [y[0], y[1], y[2], y[3]]);
        y.copy_from_slice(&o);
    }
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn exchange(&self, mut outgoing: Vec<Vec<f32>>) -> Vec<Vec<f32>> {
        let me = self.rank();
        let n = self.size();
        let own = std::mem::take(&mut outgoing[me]);
        let mut incoming: Vec<Vec<f32>> = vec![Vec::new(); n];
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
                    *slot = self.world.process_at_rank(r as i32).receive_vec::<f32>().0;
                }
            }
            for q in requests {
                q.wait();
            }
        });
        incoming[me] = own;
        incoming
    }

    fn send(&self, data: &[f32], to: usize) {
        self.count(data.len());
        self.world.process_at_rank(to as i32).send(data);
    }

    fn recv(&self, from: usize) -> Vec<f32> {
        self.world
            .process_at_rank(from as i32)
            .receive_vec::<f32>()
            .0
    }

    fn send_recv(&self, data: &[f32], to: usize, from: usize) -> Vec<f32> {
        self.count(data.len());
        mpi::request::scope(|scope| {
            let q = self
                .world
                .process_at_rank(to as i32)
                .immediate_send(scope, data);
            let got = self
                .world
                .process_at_rank(from as i32)
                .receive_vec::<f32>()
                .0;
            q.wait();
            got
        })
    }

    fn reduce_over(&self, frame: Vec<f32>, eye_order: &[usize]) -> Option<Vec<f32>> {
        let me = self.rank();
        let key = eye_order
            .iter()
            .position(|&r| r == me)
            .expect("rank in eye order");
        let ordered = self
            .world
            .split_by_color_with_key(Color::with_value(0), key as i32)
            .expect("every rank is in the ordered communicator");
        // World rank 0 gets the result; in the ordered communicator it is
        // at its position in the eye order.
        let root = eye_order
            .iter()
            .position(|&r| r == 0)
            .expect("rank 0 in eye order") as i32;
        let pixel = UserDatatype::contiguous(4, &f32::equivalent_datatype());
        let count = (frame.len() / 4) as i32;
        // SAFETY: `over_op` reads and writes `len` whole pixels.
        let op = unsafe { UnsafeUserOperation::associative(over_op) };
        self.count(frame.len());
        // SAFETY: `count` pixels of 4 floats lie in `frame` (and `out`).
        let send = unsafe { View::with_count_and_datatype(&frame[..], count, &pixel) };
        if me == 0 {
            let mut out = vec![0.0f32; frame.len()];
            {
                let mut recv =
                    unsafe { MutView::with_count_and_datatype(&mut out[..], count, &pixel) };
                ordered
                    .process_at_rank(root)
                    .reduce_into_root(&send, &mut recv, &op);
            }
            Some(out)
        } else {
            ordered.process_at_rank(root).reduce_into(&send, &op);
            None
        }
    }

    fn all_min_max(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (mut a, mut b) = (0.0f64, 0.0f64);
        self.world
            .all_reduce_into(&lo, &mut a, SystemOperation::min());
        self.world
            .all_reduce_into(&hi, &mut b, SystemOperation::max());
        (a, b)
    }

    fn all_sum(&self, v: &mut [u64]) {
        let mine = v.to_vec();
        self.world
            .all_reduce_into(&mine[..], v, SystemOperation::sum());
    }

    fn gather(&self, v: &[f64]) -> Option<Vec<Vec<f64>>> {
        if self.rank() != 0 {
            self.world.process_at_rank(0).send(v);
            return None;
        }
        let mut all = vec![v.to_vec()];
        for r in 1..self.size() {
            all.push(self.world.process_at_rank(r as i32).receive_vec::<f64>().0);
        }
        Some(all)
    }

    fn take_bytes_sent(&self) -> u64 {
        self.sent.replace(0)
    }
}
