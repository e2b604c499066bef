#!/usr/bin/env bash
# Stand-in for an MPI-enabled `tvr` to test the launcher: prints what each
# rank sees; rank 0 writes the file after -o. FAKE_TVR_FAIL_RANK=K makes rank
# K exit with status 7 (no file written).
set -u
rank=${OMPI_COMM_WORLD_RANK:-${PMIX_RANK:-${SLURM_PROCID:-0}}}
size=${OMPI_COMM_WORLD_SIZE:-${SLURM_NTASKS:-?}}
echo "fake-tvr rank=$rank size=$size OMPI_COMM_WORLD_RANK=${OMPI_COMM_WORLD_RANK:-} PMIX_RANK=${PMIX_RANK:-} SLURM_PROCID=${SLURM_PROCID:-} SLURM_JOB_ID=${SLURM_JOB_ID:-} args=$*"
if [ -n "${FAKE_TVR_FAIL_RANK:-}" ] && [ "$rank" = "$FAKE_TVR_FAIL_RANK" ]; then
    echo "fake-tvr rank=$rank: failing on purpose" >&2
    exit 7
fi
out=""
while [ $# -gt 0 ]; do
    if [ "$1" = -o ] && [ $# -ge 2 ]; then out=$2; shift 2; else shift; fi
done
if [ "$rank" = 0 ] && [ -n "$out" ]; then
    printf 'fake picture from %s ranks\n' "$size" > "$out.tmp" && mv "$out.tmp" "$out"
fi
