//! The MPI transport of translucentvr: [`MpiComm`] moves the bytes of the
//! [`tvr_composite::Comm`] trait between the ranks of an MPI job, and
//! nothing else (the frame, the decomposition and the compositing are
//! written once over `Comm`, in `tvr-frame` and `tvr-composite`).

mod mpi_comm;
pub use mpi_comm::MpiComm;
