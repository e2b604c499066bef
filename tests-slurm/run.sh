#!/usr/bin/env bash
# Launcher tests on a real one-node SLURM cluster on this host (as root).
#
#   tests-slurm/run.sh [CONFIG]
#
# Starts the cluster (start-cluster.sh), then checks:
#   - an Open MPI C program under `srun --mpi=pmix` in an allocation gets
#     ranks 0..2 of 3, and so does `mpirun` inside `salloc`;
#   - scripts/translucentVR.sh -r 2 -cf CONFIG inside salloc (srun path),
#     outside (salloc path) and with TVR_LAUNCH=mpirun: exit 0, 3 ranks, the
#     output file appears;
#   - a rank that fails makes the launcher exit non-zero, without a hang;
#   - usage errors exit non-zero with the usage on stderr.
#
# TVR unset: a stand-in (fake-tvr.sh) that reports its rank and writes the
# output on rank 0. TVR=path/to/tvr: the real binary; CONFIG then defaults to
# synthetic:48x48x48 and the output must be a PNG.
# TVR_SLURM_KEEP=1 leaves the cluster running if this script started it.
set -uo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
launcher=$root/scripts/translucentVR.sh
step_timeout=${TVR_SLURM_STEP_TIMEOUT:-180}

passed=0
failed=0
ok() { passed=$((passed + 1)); printf 'ok   %s\n' "$*"; }
bad() { failed=$((failed + 1)); printf 'FAIL %s\n' "$*"; }

[ "$(id -u)" -eq 0 ] || { echo "run.sh: must run as root (it starts slurmctld/slurmd/munged)" >&2; exit 1; }

was_up=0
if [ -f /run/tvr-slurm/slurmctld.pid ] && kill -0 "$(cat /run/tvr-slurm/slurmctld.pid)" 2>/dev/null; then
    was_up=1
fi
"$here/start-cluster.sh" || { echo "run.sh: the cluster did not start" >&2; echo "0 passed, 1 failed"; exit 1; }
if [ "$was_up" = 0 ] && [ "${TVR_SLURM_KEEP:-0}" != 1 ]; then
    trap '"$here/stop-cluster.sh"' EXIT
fi

# Open MPI for the C check and the mpirun path.
if ! command -v mpicc >/dev/null 2>&1 || ! command -v mpirun >/dev/null 2>&1; then
    echo "run.sh: installing openmpi-bin libopenmpi-dev"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        openmpi-bin libopenmpi-dev build-essential >/tmp/tvr-slurm-apt-mpi.log 2>&1 \
        || { tail -20 /tmp/tvr-slurm-apt-mpi.log; echo "0 passed, 1 failed"; exit 1; }
fi

work=$(mktemp -d /tmp/tvr-slurm-test.XXXXXX)
cd "$work" || exit 1
echo "run.sh: working in $work"

# --- 1. Open MPI under SLURM, without the launcher -------------------------
cat >hello.c <<'EOF'
#include <mpi.h>
#include <stdio.h>
int main(int argc, char **argv) {
    int rank, size, sum = 0;
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    MPI_Allreduce(&rank, &sum, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
    printf("hello rank %d of %d sum %d\n", rank, size, sum);
    MPI_Finalize();
    return 0;
}
EOF
check_hello() { # NAME LOGFILE RC
    local want got
    want=$'hello rank 0 of 3 sum 3\nhello rank 1 of 3 sum 3\nhello rank 2 of 3 sum 3'
    got=$(grep '^hello rank' "$2" | sort)
    if [ "$3" = 0 ] && [ "$got" = "$want" ]; then ok "$1: ranks 0..2 of 3"
    else bad "$1: rc=$3, output:"; sed 's/^/     /' "$2"; fi
}
if mpicc -o hello hello.c >mpicc.log 2>&1; then
    timeout "$step_timeout" salloc -n 3 srun --mpi=pmix ./hello >h1.log 2>&1
    check_hello "salloc -n 3 srun --mpi=pmix hello" h1.log $?
    timeout "$step_timeout" salloc -n 3 mpirun --allow-run-as-root ./hello >h2.log 2>&1
    check_hello "salloc -n 3 mpirun hello" h2.log $?
else
    bad "mpicc hello.c:"; cat mpicc.log
fi

# --- 2. The launcher ---------------------------------------------------------
if [ -n "${TVR:-}" ]; then
    real=1
    config=${1:-synthetic:48x48x48}
    export TVR
else
    real=0
    export TVR=$here/fake-tvr.sh
    if [ $# -ge 1 ]; then config=$1; else config=$work/test.cfg; printf 'stand-in config\n' >"$config"; fi
fi
echo "run.sh: TVR=$TVR CONFIG=$config"

check_run() { # NAME LOGFILE RC OUTFILE WANT-LAUNCHER
    local name=$1 log=$2 rc=$3 out=$4 want=$5 why=""
    [ "$rc" = 0 ] || why="exit status $rc"
    [ -z "$why" ] && { [ -s "$out" ] || why="no output file $out"; }
    if [ -z "$why" ] && [ "$real" = 1 ]; then
        [ "$(head -c 4 "$out" | od -An -tx1 | tr -d ' \n')" = 89504e47 ] || why="$out is not a PNG"
    fi
    if [ -z "$why" ]; then
        grep -q "translucentVR.sh: 3 ranks (2 renderers + display): $want " "$log" || why="launcher line does not start with '$want'"
    fi
    if [ -z "$why" ] && [ "$real" = 0 ]; then
        local ranks
        ranks=$(sed -n 's/^fake-tvr rank=\([0-9]*\) size=3 .*/\1/p' "$log" | sort | tr '\n' ' ')
        [ "$ranks" = "0 1 2 " ] || why="stand-in saw ranks '$ranks', wanted 0 1 2 of 3"
    fi
    if [ -z "$why" ]; then ok "$name"; else bad "$name: $why; log:"; sed 's/^/     /' "$log"; fi
}

rm -f translucentVR.png
timeout "$step_timeout" salloc -n 3 "$launcher" -r 2 -cf "$config" >l1.log 2>&1
check_run "inside salloc: translucentVR.sh -r 2 -cf CONFIG (srun path)" l1.log $? translucentVR.png srun

rm -f translucentVR.png
timeout "$step_timeout" "$launcher" -r 2 -cf "$config" >l2.log 2>&1
check_run "outside: translucentVR.sh -r 2 -cf CONFIG (salloc path)" l2.log $? translucentVR.png salloc

rm -f mpirun.png
TVR_LAUNCH=mpirun timeout "$step_timeout" "$launcher" -r 2 -cf "$config" -- render '{cfg}' -o mpirun.png >l3.log 2>&1
check_run "TVR_LAUNCH=mpirun translucentVR.sh -r 2 -cf CONFIG -- render {cfg} -o mpirun.png" l3.log $? mpirun.png mpirun

# A rank that fails: the launcher's status is non-zero. die.c is a real MPI
# program whose rank 1 exits(5) while the others wait in MPI_Barrier, so this
# also shows that the job ends instead of hanging (timeout's 124 = a hang).
cat >die.c <<'EOF'
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv) {
    int rank;
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    if (rank == 1) { fprintf(stderr, "die: rank 1 exits 5\n"); exit(5); }
    MPI_Barrier(MPI_COMM_WORLD);
    MPI_Finalize();
    return 0;
}
EOF
mpicc -o die die.c >>mpicc.log 2>&1 || bad "mpicc die.c"
for path in salloc mpirun; do
    if [ "$real" = 0 ]; then
        FAKE_TVR_FAIL_RANK=1 TVR_LAUNCH=$path timeout 60 "$launcher" -r 2 -cf "$config" >f.log 2>&1
        rc=$?
        if [ "$rc" != 0 ] && [ "$rc" != 124 ]; then ok "$path path: stand-in rank 1 exits 7 -> launcher exits $rc"
        else bad "$path path: stand-in rank 1 exits 7 -> rc=$rc"; sed 's/^/     /' f.log; fi
    fi
    if [ -x die ]; then
        TVR=$work/die TVR_LAUNCH=$path timeout 60 "$launcher" -r 2 -cf "$config" >d.log 2>&1
        rc=$?
        if [ "$rc" != 0 ] && [ "$rc" != 124 ]; then ok "$path path: MPI rank 1 dies, others in a barrier -> launcher exits $rc, no hang"
        else bad "$path path: MPI rank 1 dies -> rc=$rc (124 = hang)"; sed 's/^/     /' d.log; fi
    fi
done

# --- 3. Usage errors -----------------------------------------------------------
usage_case() { # NAME ARGS...
    local name=$1
    shift
    "$launcher" "$@" >u.out 2>u.err
    local rc=$?
    if [ "$rc" != 0 ] && grep -q '^usage: translucentVR.sh' u.err && [ ! -s u.out ]; then
        ok "usage error ($name): exit $rc, usage on stderr"
    else
        bad "usage error ($name): rc=$rc"; sed 's/^/     /' u.out u.err
    fi
}
usage_case "no -cf" -r 2
usage_case "-r abc" -r abc -cf "$config"
usage_case "unknown option" -x -cf "$config"
"$launcher" -r 2 -cf /nonexistent/cfg >u.out 2>u.err
rc=$?
if [ "$rc" != 0 ] && grep -q "/nonexistent/cfg" u.err; then ok "missing config file: exit $rc, names the file"
else bad "missing config file: rc=$rc"; cat u.err; fi

echo "run.sh: logs in $work"
echo "$passed passed, $failed failed"
[ "$failed" = 0 ]
