#!/usr/bin/env bash
# translucentVR.sh -r N -cf CONFIG [-- TVR-ARGS...]
#
# The seed's SLURM startup script (2008 report, section 4.2.1): starts N + 1
# MPI ranks of `tvr` -- N additional render nodes plus the display node (here
# rank 0 renders too and writes the picture).
#
#   inside a SLURM allocation ($SLURM_JOB_ID set):  srun --mpi=pmix -n N+1 tvr ...
#   SLURM present, controller reachable:            salloc -n N+1 srun --mpi=pmix tvr ...
#   no SLURM:                                       mpirun -np N+1 --oversubscribe tvr ...
#
# The exit status is the job's.
set -euo pipefail

prog=$(basename "$0")

usage() {
    cat <<EOF
usage: $prog -r N -cf CONFIG [-- TVR-ARGS...]

  -r N        number of additional render nodes (default 2); N + 1 ranks start
  -cf CONFIG  the config file (seed 9-line config, .toml scene, volume file or
              synthetic:WxHxD); required
  -h, --help  this text

Without TVR-ARGS each rank runs
    tvr render CONFIG -o \${TVR_OUTPUT:-translucentVR.png}
With TVR-ARGS each rank runs \`tvr TVR-ARGS...\`, the token {cfg} replaced by
CONFIG, e.g.  $prog -r 3 -cf head.cfg -- render {cfg} -o head.png --width 1024

Environment:
  TVR              the tvr binary (default: tvr on PATH, else
                   target/release/tvr of this checkout)
  TVR_OUTPUT       the default command's output file (translucentVR.png)
  TVR_LAUNCH       force a launcher: srun, salloc or mpirun (default: chosen)
  TVR_SRUN_MPI     srun's --mpi= value (default: pmix if srun lists it, Open
                   MPI needs PMIx; Debian's Open MPI has no PMI-1/PMI-2 client)
  TVR_SALLOC_ARGS  extra salloc arguments (e.g. "-p debug -t 10")
  TVR_MPIRUN_ARGS  extra mpirun arguments
EOF
}

die_usage() {
    printf '%s: %s\n' "$prog" "$*" >&2
    usage >&2
    exit 2
}

die() {
    printf '%s: error: %s\n' "$prog" "$*" >&2
    exit 1
}

renderers=2
config=""
have_config=0
while [ $# -gt 0 ]; do
    case "$1" in
        -r)
            [ $# -ge 2 ] || die_usage "-r needs a number"
            renderers=$2
            shift 2
            ;;
        -cf)
            [ $# -ge 2 ] || die_usage "-cf needs a file"
            config=$2
            have_config=1
            shift 2
            ;;
        -h | --help)
            usage
            exit 0
            ;;
        --)
            shift
            break
            ;;
        *)
            die_usage "unknown option '$1'"
            ;;
    esac
done

case "$renderers" in
    '' | *[!0-9]*) die_usage "-r wants a non-negative whole number, not '$renderers'" ;;
esac
renderers=$((10#$renderers))
[ "$have_config" = 1 ] || die_usage "no config file given (-cf CONFIG); nothing to render"
[ -n "$config" ] || die_usage "-cf was given an empty name"
case "$config" in
    synthetic:*) ;; # tvr's procedural volume, not a file
    *) [ -f "$config" ] || die "config file '$config' does not exist or is not a file"
       [ -r "$config" ] || die "config file '$config' is not readable" ;;
esac
ranks=$((renderers + 1))

# The tvr binary, as an absolute path (the ranks may start elsewhere).
script_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ -n "${TVR:-}" ]; then
    tvr=$TVR
elif command -v tvr >/dev/null 2>&1; then
    tvr=$(command -v tvr)
else
    tvr=$script_dir/../target/release/tvr
fi
case "$tvr" in
    */*) [ -x "$tvr" ] || die "tvr binary '$tvr' is missing or not executable (build it: cargo build --release -p tvr, or set TVR)"
         tvr=$(cd "$(dirname "$tvr")" && pwd)/$(basename "$tvr") ;;
    *) tvr=$(command -v "$tvr") || die "tvr binary '$TVR' not found on PATH" ;;
esac

# The command each rank runs.
if [ $# -eq 0 ]; then
    cmd=("$tvr" render "$config" -o "${TVR_OUTPUT:-translucentVR.png}")
else
    cmd=("$tvr")
    for a in "$@"; do
        cmd+=("${a//\{cfg\}/$config}")
    done
fi

slurm_reachable() {
    command -v salloc >/dev/null 2>&1 && command -v srun >/dev/null 2>&1 \
        && command -v scontrol >/dev/null 2>&1 || return 1
    # Without a config scontrol retries for a minute; don't ask it then.
    [ -f "${SLURM_CONF:-/etc/slurm/slurm.conf}" ] || return 1
    timeout 15 scontrol ping >/dev/null 2>&1
}

launch=${TVR_LAUNCH:-}
if [ -z "$launch" ]; then
    if [ -n "${SLURM_JOB_ID:-}" ] && command -v srun >/dev/null 2>&1; then
        launch=srun
    elif slurm_reachable; then
        launch=salloc
    else
        launch=mpirun
    fi
fi

srun_args() {
    local mpi=${TVR_SRUN_MPI:-}
    if [ -z "$mpi" ]; then
        if srun --mpi=list 2>&1 | grep -qw pmix; then
            mpi=pmix
        else
            die "srun offers no pmix plugin (srun --mpi=list); Open MPI cannot be direct-launched without it (set TVR_SRUN_MPI to override, or TVR_LAUNCH=mpirun)"
        fi
    fi
    # --kill-on-bad-exit: a rank that dies ends the others instead of leaving
    # them blocked in a collective.
    printf '%s\n' "--mpi=$mpi" -n "$ranks" --kill-on-bad-exit=1
}

case "$launch" in
    srun)
        command -v srun >/dev/null 2>&1 || die "TVR_LAUNCH=srun but srun is not installed"
        mapfile -t sargs < <(srun_args)
        [ ${#sargs[@]} -gt 0 ] || exit 1
        run=(srun "${sargs[@]}" "${cmd[@]}")
        ;;
    salloc)
        command -v salloc >/dev/null 2>&1 || die "TVR_LAUNCH=salloc but salloc is not installed"
        mapfile -t sargs < <(srun_args)
        [ ${#sargs[@]} -gt 0 ] || exit 1
        # shellcheck disable=SC2206  # word splitting of the user's extra args is wanted
        extra=(${TVR_SALLOC_ARGS:-})
        run=(salloc -n "$ranks" "${extra[@]}" srun "${sargs[@]}" "${cmd[@]}")
        ;;
    mpirun)
        command -v mpirun >/dev/null 2>&1 || die "no SLURM and no mpirun: install Open MPI (openmpi-bin) or SLURM"
        margs=(-np "$ranks")
        if mpirun --version 2>/dev/null | grep -qi "open mpi"; then
            margs+=(--oversubscribe)
            [ "$(id -u)" -ne 0 ] || margs+=(--allow-run-as-root)
        fi
        # shellcheck disable=SC2206
        extra=(${TVR_MPIRUN_ARGS:-})
        run=(mpirun "${margs[@]}" "${extra[@]}" "${cmd[@]}")
        ;;
    *)
        die "TVR_LAUNCH must be srun, salloc or mpirun, not '$launch'"
        ;;
esac

plural=s
[ "$ranks" -ne 1 ] || plural=""
printf '%s: %d rank%s (%d renderers + display): %s\n' "$prog" "$ranks" "$plural" "$renderers" "${run[*]}" >&2
exec "${run[@]}"
