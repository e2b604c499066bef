#!/usr/bin/env bash
# Launcher tests on a real one-node SLURM cluster on this host (as root).
#
#   tests-slurm/run.sh [CONFIG]
#
# Starts the cluster (start-cluster.sh), then checks:
#   - an Open MPI C program under `srun --mpi=pmix` in an allocation gets
#     ranks 0..2 of 3, and so does `mpirun` inside `salloc`;
#   - the real tvr through scripts/translucentVR.sh -r 2 -cf CONFIG inside
#     salloc (srun path), outside (salloc path) and with TVR_LAUNCH=mpirun:
#       * `render {cfg} -o X.npy --width 64 --height 64` with
#         --decomposition objdiv --ambient 1 --diffuse 0 (no shadows) and with
#         --decomposition halfvecdiv (shadows, default ambient/diffuse) gives
#         the single-process picture (plain `tvr render`, no mpirun) within
#         1e-5 max abs difference (.npy read with python3's standard library);
#       * `bench {cfg} --frames 1 --json` reports "ranks": 3;
#       * the default command (no TVR-ARGS) writes translucentVR.png;
#   - a rank killed mid-frame (kill -9 of rank 1 of
#     `render synthetic:160x160x160 --slices 3000 ...`, ~3 s after the start):
#     the whole job ends within 10 s with a non-zero exit, stderr names the
#     failed task/rank, and no picture is written (srun, salloc, mpirun paths);
#   - an MPI rank that exits while the others wait in a barrier makes the
#     launcher exit non-zero, without a hang;
#   - usage errors exit non-zero with the usage on stderr.
#
# CONFIG defaults to seed_format/nucleon/nucleon.cfg of TVR_DATA (default
# ../shared/data beside the checkout), else to the carried
# data/headsq_quarter/headsq_quarter.nhdr. TVR defaults to this checkout's
# target/release/tvr (build it first: cargo build --release); it is copied
# into the work folder so that a rebuild during the run cannot mix two
# binaries.
# TVR_SLURM_FAKE=1 (or TVR=.../fake-tvr.sh) tests the launcher with the
# stand-in fake-tvr.sh instead (it reports its rank and writes the output on
# rank 0; no pictures are compared and no rank is killed).
# TVR_SLURM_KILL_ARGS replaces the extra render arguments of the kill check
# (default "--threads 1 --width 2048 --height 2048", with 12000 slices, which keeps the frame
# running for many seconds on fast machines too).
# TVR_SLURM_KEEP=1 leaves the cluster running if this script started it.
# Ends with `N passed, N failed`; exits non-zero on any failure.
set -uo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
launcher=$root/scripts/translucentVR.sh
step_timeout=${TVR_SLURM_STEP_TIMEOUT:-120}
t_begin=$SECONDS

passed=0
failed=0
ok() { passed=$((passed + 1)); printf 'ok   %s\n' "$*"; }
bad() { failed=$((failed + 1)); printf 'FAIL %s\n' "$*"; }
indent() { sed 's/^/     /' "$@"; }
finish() {
    echo "run.sh: logs in ${work:-?}; $((SECONDS - t_begin)) s"
    echo "$passed passed, $failed failed"
    [ "$failed" = 0 ]
    exit
}

[ "$(id -u)" -eq 0 ] || { echo "run.sh: must run as root (it starts slurmctld/slurmd/munged)" >&2; echo "0 passed, 1 failed"; exit 1; }

# --- 0. What is tested ------------------------------------------------------
if [ "${TVR_SLURM_FAKE:-0}" = 1 ] || [ "$(basename "${TVR:-}")" = fake-tvr.sh ]; then
    real=0
    tvr_src=$here/fake-tvr.sh
else
    real=1
    tvr_src=${TVR:-$root/target/release/tvr}
    if [ ! -x "$tvr_src" ]; then
        echo "run.sh: tvr binary '$tvr_src' is missing or not executable; build it first (cargo build --release) or set TVR" >&2
        echo "0 passed, 1 failed"
        exit 1
    fi
    if [ $# -ge 1 ]; then config=$1
    else
        config=${TVR_DATA:-$root/../shared/data}/seed_format/nucleon/nucleon.cfg
        # Without the data folder: the VTK quarter head the repository
        # carries (data/headsq_quarter); under CI=true the nucleon must be there.
        if [ ! -f "$config" ] && [ "${CI:-}" != true ]; then
            echo "run.sh: no $config (TVR_DATA): the launcher is tested on the carried data/headsq_quarter" >&2
            config=$root/data/headsq_quarter/headsq_quarter.nhdr
        fi
    fi
    case "$config" in
        synthetic:*) ;;
        *) [ -f "$config" ] || { echo "run.sh: config '$config' does not exist (the real data sets are in TVR_DATA, default ../shared/data beside the checkout)" >&2; echo "0 passed, 1 failed"; exit 1; }
           config=$(cd "$(dirname "$config")" && pwd)/$(basename "$config") ;;
    esac
fi

was_up=0
if [ -f /run/tvr-slurm/slurmctld.pid ] && kill -0 "$(cat /run/tvr-slurm/slurmctld.pid)" 2>/dev/null; then
    was_up=1
fi
"$here/start-cluster.sh" || { echo "run.sh: the cluster did not start" >&2; echo "0 passed, 1 failed"; exit 1; }
if [ "$was_up" = 0 ] && [ "${TVR_SLURM_KEEP:-0}" != 1 ]; then
    trap '"$here/stop-cluster.sh"' EXIT
fi

# Open MPI for the C check and the mpirun path; python3 to read .npy files.
need=()
command -v mpicc >/dev/null 2>&1 || need+=(libopenmpi-dev build-essential)
command -v mpirun >/dev/null 2>&1 || need+=(openmpi-bin)
command -v python3 >/dev/null 2>&1 || need+=(python3)
if [ ${#need[@]} -gt 0 ]; then
    echo "run.sh: installing ${need[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        "${need[@]}" >/tmp/tvr-slurm-apt-mpi.log 2>&1 \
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
    else bad "$1: rc=$3, output:"; indent "$2"; fi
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
if [ "$real" = 1 ]; then
    # A private copy: others may rebuild target/release/tvr during the run.
    cp "$tvr_src" "$work/tvr" || { bad "cannot copy $tvr_src"; finish; }
    export TVR=$work/tvr
    echo "run.sh: TVR=$TVR (copy of $tvr_src, $($TVR --version 2>/dev/null || echo '?')) CONFIG=$config"
else
    export TVR=$tvr_src
    if [ $# -ge 1 ]; then config=$1; else config=$work/test.cfg; printf 'stand-in config\n' >"$config"; fi
    echo "run.sh: TVR=$TVR (stand-in) CONFIG=$config"
fi

# run_launcher PATH LOG ARGS...: the launcher on PATH srun (inside salloc -n 3),
# salloc (outside an allocation) or mpirun (TVR_LAUNCH=mpirun); returns its rc.
run_launcher() {
    local path=$1 log=$2
    shift 2
    case "$path" in
        srun) timeout "$step_timeout" salloc -n 3 "$launcher" "$@" >"$log" 2>&1 ;;
        salloc) timeout "$step_timeout" "$launcher" "$@" >"$log" 2>&1 ;;
        mpirun) TVR_LAUNCH=mpirun timeout "$step_timeout" "$launcher" "$@" >"$log" 2>&1 ;;
    esac
}
path_name() {
    case "$1" in
        srun) echo "inside salloc -n 3 (srun path)" ;;
        salloc) echo "outside (salloc path)" ;;
        mpirun) echo "TVR_LAUNCH=mpirun (mpirun path)" ;;
    esac
}
launcher_line_ok() { # LOG PATH: the launcher chose PATH and 3 ranks
    grep -q "translucentVR.sh: 3 ranks (2 renderers + display): $2 " "$1"
}

# The .npy comparison: python3's standard library only.
cat >npydiff.py <<'EOF'
"""npydiff.py A.npy B.npy TOL: max |A - B| over two little-endian float32
.npy files of the same shape; exit 0 when it is at most TOL (and finite)."""
import math, re, struct, sys

def load(path):
    b = open(path, 'rb').read()
    if b[:6] != b'\x93NUMPY':
        sys.exit(f"{path}: not an .npy file (magic {b[:6]!r})")
    if b[6] == 1:
        hlen, off = struct.unpack_from('<H', b, 8)[0], 10
    else:
        hlen, off = struct.unpack_from('<I', b, 8)[0], 12
    header = b[off:off + hlen].decode('latin1')
    if not re.search(r"'descr':\s*'<f4'", header):
        sys.exit(f"{path}: dtype is not <f4: {header.strip()}")
    if re.search(r"'fortran_order':\s*True", header):
        sys.exit(f"{path}: fortran order")
    shape = re.search(r"'shape':\s*\(([^)]*)\)", header).group(1).replace(' ', '')
    data = b[off + hlen:]
    dims = [int(x) for x in shape.split(',') if x]
    n = math.prod(dims)
    if len(data) != 4 * n:
        sys.exit(f"{path}: {len(data)} data bytes for shape ({shape})")
    return shape, struct.unpack(f'<{n}f', data)

(sa, a), (sb, b) = load(sys.argv[1]), load(sys.argv[2])
if sa != sb:
    sys.exit(f"shapes differ: ({sa}) vs ({sb})")
diff = 0.0
for x, y in zip(a, b):
    d = abs(x - y)
    if not d <= diff:          # also catches NaN
        diff = d
nonzero = sum(1 for x in b if x != 0.0)
print(f"shape ({sa}), {nonzero} of {len(b)} reference values non-zero, max abs diff {diff:.3g}")
sys.exit(0 if nonzero > 0 and diff <= float(sys.argv[3]) else 1)
EOF

if [ "$real" = 1 ]; then
    # 2a. Distributed pictures = the single-process picture.
    tol=1e-5
    for variant in objdiv halfvecdiv; do
        case "$variant" in
            objdiv) flags=(--width 64 --height 64 --decomposition objdiv --ambient 1 --diffuse 0); what="objdiv, no shadows (--ambient 1 --diffuse 0)" ;;
            halfvecdiv) flags=(--width 64 --height 64 --decomposition halfvecdiv); what="halfvecdiv, shadows (default ambient/diffuse)" ;;
        esac
        rm -f "ONE-$variant.npy"
        "$TVR" render "$config" -o "ONE-$variant.npy" "${flags[@]}" >"one-$variant.log" 2>&1
        rc=$?
        if [ "$rc" != 0 ] || [ ! -s "ONE-$variant.npy" ]; then
            bad "single-process tvr render ($what): rc=$rc, no ONE-$variant.npy; log:"; indent "one-$variant.log"
            continue
        fi
        for path in srun salloc mpirun; do
            out=OUT-$variant-$path.npy
            rm -f "$out"
            run_launcher "$path" "r-$variant-$path.log" -r 2 -cf "$config" -- render '{cfg}' -o "$out" "${flags[@]}"
            rc=$?
            name="$(path_name "$path"): render $what = single process"
            if [ "$rc" != 0 ] || [ ! -s "$out" ]; then
                bad "$name: rc=$rc, output $out missing; log:"; indent "r-$variant-$path.log"
            elif ! launcher_line_ok "r-$variant-$path.log" "$path"; then
                bad "$name: the launcher did not run 3 ranks via $path; log:"; indent "r-$variant-$path.log"
            elif cmp=$(python3 npydiff.py "$out" "ONE-$variant.npy" "$tol" 2>&1); then
                ok "$name: $cmp (tolerance $tol)"
            else
                bad "$name: $cmp (tolerance $tol)"
            fi
        done
    done

    # 2b. Three ranks really ran: tvr bench --json on rank 0 reports them.
    for path in srun salloc mpirun; do
        run_launcher "$path" "b-$path.log" -r 2 -cf "$config" -- bench '{cfg}' --frames 1 --json --width 64 --height 64
        rc=$?
        got=$(python3 - "b-$path.log" <<'EOF' 2>&1
import json, sys
text = open(sys.argv[1]).read()
start, end = text.find('{'), text.rfind('}')
if start < 0 or end < start:
    sys.exit("no JSON in the output")
j = json.loads(text[start:end + 1])
print(f'"ranks": {j["ranks"]}, decomposition {j.get("decomposition")!r}, '
      f'{len(j.get("peak_memory_kib_per_rank", []))} per-rank memory figures')
sys.exit(0 if j["ranks"] == 3 and len(j.get("peak_memory_kib_per_rank", [])) == 3 else 1)
EOF
)
        pyrc=$?
        name="$(path_name "$path"): tvr bench --frames 1 --json"
        if [ "$rc" = 0 ] && [ "$pyrc" = 0 ]; then ok "$name: $got"
        else bad "$name: rc=$rc, $got; log:"; indent "b-$path.log"; fi
    done

    # 2c. The default command (no TVR-ARGS) writes translucentVR.png.
    for path in srun salloc; do
        rm -f translucentVR.png
        run_launcher "$path" "d-$path.log" -r 2 -cf "$config"
        rc=$?
        name="$(path_name "$path"): translucentVR.sh -r 2 -cf CONFIG (default command)"
        if [ "$rc" != 0 ]; then bad "$name: rc=$rc; log:"; indent "d-$path.log"
        elif [ "$(head -c 8 translucentVR.png 2>/dev/null | od -An -tx1 | tr -d ' \n')" != 89504e470d0a1a0a ]; then
            bad "$name: translucentVR.png missing or not a PNG; log:"; indent "d-$path.log"
        elif ! launcher_line_ok "d-$path.log" "$path"; then
            bad "$name: the launcher did not run 3 ranks via $path; log:"; indent "d-$path.log"
        else ok "$name: translucentVR.png written ($(stat -c %s translucentVR.png) bytes)"; fi
    done
else
    # The stand-in: each rank reports its rank; rank 0 writes the output.
    check_fake() { # NAME LOGFILE RC OUTFILE PATH
        local name=$1 log=$2 rc=$3 out=$4 path=$5 why="" ranks
        [ "$rc" = 0 ] || why="exit status $rc"
        [ -z "$why" ] && { [ -s "$out" ] || why="no output file $out"; }
        [ -z "$why" ] && { launcher_line_ok "$log" "$path" || why="the launcher did not run 3 ranks via $path"; }
        if [ -z "$why" ]; then
            ranks=$(sed -n 's/^fake-tvr rank=\([0-9]*\) size=3 .*/\1/p' "$log" | sort | tr '\n' ' ')
            [ "$ranks" = "0 1 2 " ] || why="stand-in saw ranks '$ranks', wanted 0 1 2 of 3"
        fi
        if [ -z "$why" ]; then ok "$name"; else bad "$name: $why; log:"; indent "$log"; fi
    }
    for path in srun salloc; do
        rm -f translucentVR.png
        run_launcher "$path" "l-$path.log" -r 2 -cf "$config"
        check_fake "$(path_name "$path"): translucentVR.sh -r 2 -cf CONFIG" "l-$path.log" $? translucentVR.png "$path"
    done
    rm -f mpirun.png
    run_launcher mpirun l-mpirun.log -r 2 -cf "$config" -- render '{cfg}' -o mpirun.png
    check_fake "$(path_name mpirun): translucentVR.sh -r 2 -cf CONFIG -- render {cfg} -o mpirun.png" l-mpirun.log $? mpirun.png mpirun
    for path in salloc mpirun; do
        FAKE_TVR_FAIL_RANK=1 TVR_LAUNCH=$path timeout 60 "$launcher" -r 2 -cf "$config" >f.log 2>&1
        rc=$?
        if [ "$rc" != 0 ] && [ "$rc" != 124 ]; then ok "$path path: stand-in rank 1 exits 7 -> launcher exits $rc"
        else bad "$path path: stand-in rank 1 exits 7 -> rc=$rc"; indent f.log; fi
    done
fi

# --- 3. A rank killed mid-frame (real binary) ---------------------------------
# Each run carries a unique TVR_SLURM_TEST_TAG in its environment (srun and
# mpirun pass the environment on), so only this run's tvr processes are
# looked at, never another user's.
tagged_tvr() { # TAG: pids of live tvr processes whose environment has TAG
    local p c
    for p in /proc/[0-9]*; do
        p=${p#/proc/}
        c=""
        read -r c 2>/dev/null <"/proc/$p/comm"
        [ "$c" = tvr ] || continue
        tr '\0' '\n' 2>/dev/null <"/proc/$p/environ" | grep -qxF "TVR_SLURM_TEST_TAG=$1" && echo "$p"
    done
}
rank_of() { # PID: its MPI rank from SLURM_PROCID, PMIX_RANK or OMPI_COMM_WORLD_RANK
    tr '\0' '\n' 2>/dev/null <"/proc/$1/environ" \
        | sed -n 's/^\(SLURM_PROCID\|PMIX_RANK\|OMPI_COMM_WORLD_RANK\)=//p' | head -1
}
env_of() { # PID VAR
    tr '\0' '\n' 2>/dev/null <"/proc/$1/environ" | sed -n "s/^$2=//p" | head -1
}
now() { echo "${EPOCHREALTIME/,/.}"; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
before() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a < b) }'; } # A < B

kill_case() { # PATH
    local path=$1 name tag pid t0 t_kill t_end victim="" pids p r ntasks="" jobid="" rc alive why=""
    name="$(path_name "$path"): rank 1 killed (kill -9) mid-frame"
    tag=tvr-kill-$$-$path-$RANDOM
    # shellcheck disable=SC2206
    local extra=(${TVR_SLURM_KILL_ARGS:---threads 1 --width 2048 --height 2048})
    local args=(-r 2 -cf synthetic:160x160x160 -- render '{cfg}' -o KILL.png --slices 12000 "${extra[@]}")
    rm -f KILL.png
    t0=$(now)
    case "$path" in
        srun) TVR_SLURM_TEST_TAG=$tag timeout 60 salloc -n 3 "$launcher" "${args[@]}" >k.out 2>k.err & ;;
        salloc) TVR_SLURM_TEST_TAG=$tag timeout 60 "$launcher" "${args[@]}" >k.out 2>k.err & ;;
        mpirun) TVR_SLURM_TEST_TAG=$tag TVR_LAUNCH=mpirun timeout 60 "$launcher" "${args[@]}" >k.out 2>k.err & ;;
    esac
    pid=$!
    # Wait (at most 30 s) for the 3 ranks, then until ~3 s after the start.
    local deadline
    deadline=$(awk -v t="$t0" 'BEGIN { printf "%.3f", t + 30 }')
    while kill -0 "$pid" 2>/dev/null && before "$(now)" "$deadline"; do
        mapfile -t pids < <(tagged_tvr "$tag")
        if [ ${#pids[@]} -ge 3 ]; then
            for p in "${pids[@]}"; do
                r=$(rank_of "$p")
                [ "$r" = 1 ] && victim=$p
            done
            [ -n "$victim" ] && break
        fi
        sleep 0.1
    done
    if [ -n "$victim" ]; then
        ntasks=$(env_of "$victim" SLURM_NTASKS)
        jobid=$(env_of "$victim" SLURM_JOB_ID)
        local wait_s
        wait_s=$(awk -v t="$t0" -v n="$(now)" 'BEGIN { w = t + 3 - n; printf "%.2f", (w > 0 ? w : 0) }')
        sleep "$wait_s"
    fi
    if [ -z "$victim" ]; then
        why="no tvr process of rank 1 appeared (tagged processes: ${#pids[@]})"
    elif ! kill -0 "$pid" 2>/dev/null || ! kill -0 "$victim" 2>/dev/null; then
        why="the job ended before the kill, $(elapsed "$t0" "$(now)") s after the start (make the frame longer with TVR_SLURM_KILL_ARGS)"
    fi
    if [ -n "$why" ]; then
        kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
        for p in $(tagged_tvr "$tag"); do kill -9 "$p" 2>/dev/null; done
        bad "$name: $why; stdout/stderr:"; indent k.out k.err
        return
    fi
    t_kill=$(now)
    kill -9 "$victim"
    # The whole job must end within 10 s: the launcher and every rank.
    deadline=$(awk -v t="$t_kill" 'BEGIN { printf "%.3f", t + 10 }')
    while before "$(now)" "$deadline"; do
        if ! kill -0 "$pid" 2>/dev/null && [ -z "$(tagged_tvr "$tag")" ]; then break; fi
        sleep 0.05
    done
    t_end=$(now)
    alive=$(tagged_tvr "$tag" | tr '\n' ' ')
    if kill -0 "$pid" 2>/dev/null; then
        why="the launcher still runs 10 s after the kill (ranks left: ${alive:-none})"
        kill "$pid" 2>/dev/null
        for p in $alive; do kill -9 "$p" 2>/dev/null; done
        wait "$pid" 2>/dev/null
        rc=timeout
    else
        wait "$pid"
        rc=$?
        if [ -n "$alive" ]; then
            why="the launcher exited but tvr processes $alive still run 10 s after the kill"
            for p in $alive; do kill -9 "$p" 2>/dev/null; done
        fi
    fi
    local took
    took=$(elapsed "$t_kill" "$t_end")
    if [ -z "$why" ]; then
        if [ "$rc" = 0 ]; then why="exit status 0"
        elif [ "$rc" = 124 ]; then why="exit status 124 (timeout: a hang)"; fi
    fi
    if [ -z "$why" ]; then
        case "$path" in
            mpirun) grep -Eq 'rank 1 .*exited on signal 9' k.err || why="stderr does not say that rank 1 exited on signal 9" ;;
            *) grep -Eq 'task 1: Killed' k.err || why="stderr does not say 'task 1: Killed'"
               [ -n "$why" ] || [ "$ntasks" = 3 ] || why="the ranks saw SLURM_NTASKS='$ntasks', not 3" ;;
        esac
    fi
    [ -n "$why" ] || [ ! -e KILL.png ] || why="KILL.png was written"
    local detail
    detail="killed pid $victim at $(elapsed "$t0" "$t_kill") s${jobid:+ (job $jobid, SLURM_NTASKS=$ntasks)}; job ended ${took} s after the kill, exit $rc, no KILL.png; stderr: $(grep -E 'task 1|rank 1' k.err | head -1 | sed 's/^ *//')"
    if [ -z "$why" ]; then ok "$name: $detail"
    else bad "$name: $why (ended $took s after the kill, exit $rc); stdout/stderr:"; indent k.out k.err; fi
}
if [ "$real" = 1 ]; then
    for path in srun salloc mpirun; do kill_case "$path"; done
fi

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
if mpicc -o die die.c >>mpicc.log 2>&1; then
    for path in salloc mpirun; do
        TVR=$work/die TVR_LAUNCH=$path timeout 60 "$launcher" -r 2 -cf "$config" >d.log 2>&1
        rc=$?
        if [ "$rc" != 0 ] && [ "$rc" != 124 ]; then ok "$path path: MPI rank 1 exits 5, others in a barrier -> launcher exits $rc, no hang"
        else bad "$path path: MPI rank 1 exits 5 -> rc=$rc (124 = hang)"; indent d.log; fi
    done
else
    bad "mpicc die.c:"; cat mpicc.log
fi

# --- 4. Usage errors -----------------------------------------------------------
usage_case() { # NAME ARGS...
    local name=$1
    shift
    "$launcher" "$@" >u.out 2>u.err
    local rc=$?
    if [ "$rc" != 0 ] && grep -q '^usage: translucentVR.sh' u.err && [ ! -s u.out ]; then
        ok "usage error ($name): exit $rc, usage on stderr"
    else
        bad "usage error ($name): rc=$rc"; indent u.out u.err
    fi
}
usage_case "no -cf" -r 2
usage_case "-r abc" -r abc -cf "$config"
usage_case "unknown option" -x -cf "$config"
"$launcher" -r 2 -cf /nonexistent/cfg >u.out 2>u.err
rc=$?
if [ "$rc" != 0 ] && grep -q "/nonexistent/cfg" u.err; then ok "missing config file: exit $rc, names the file"
else bad "missing config file: rc=$rc"; cat u.err; fi

finish
