//! The ranks of this run: the MPI world when a launcher (`mpirun`, `srun`)
//! started this process, else one in-process rank.

use tvr_composite::{Comm, LocalComm};

/// The communicator of this run.
pub enum World {
    /// One process, no MPI.
    Local(LocalComm),
    /// MPI ranks.
    Mpi(tvr_mpi::MpiComm),
}

impl World {
    /// MPI when a launcher started us (OpenMPI, PMIx or PMI variables),
    /// else one local rank.
    pub fn new() -> World {
        let launched = ["OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"]
            .iter()
            .any(|v| std::env::var_os(v).is_some());
        if launched {
            if let Some(c) = tvr_mpi::MpiComm::init() {
                return World::Mpi(c);
            }
        }
        World::Local(LocalComm)
    }

    /// As the trait object the frame code takes.
    pub fn comm(&self) -> &dyn Comm {
        match self {
            World::Local(c) => c,
            World::Mpi(c) => c,
        }
    }
}
