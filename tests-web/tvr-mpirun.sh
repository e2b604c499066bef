#!/usr/bin/env bash
# `tvr` under `mpirun -np ${TVR_RANKS:-2}`, for `node tests-web/bench.js
# --tvr tests-web/tvr-mpirun.sh`: rank 0 serves, all ranks render.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1
exec mpirun -np "${TVR_RANKS:-2}" --oversubscribe "${TVR:-$root/target/release/tvr}" "$@"
