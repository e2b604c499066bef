#!/usr/bin/env bash
# Runs every test of translucentvr: the Cargo workspace (unit tests, readers
# on the real data sets, the renderer against its reference, the command
# line, distributed frames under mpirun), the browser viewer in headless
# Chromium (tests-web/run.sh), the Python package (tests-python/run.sh)
# and the launcher on a real one-node SLURM
# cluster started on this host (as root). Ends with one line
# `tests: N passed, N failed`.
#
# The data sets come from TVR_DATA (default ../shared/data beside the
# checkout). Without that folder the core tests still run, on generated
# volumes and the two small ones the repository carries (data/), and each
# test that needs a missing data set says so in one line; those lines are
# listed again at the end. Under CI=true a missing data folder is a failure.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
"$root/scripts/setup.sh" || { echo "tests: 0 passed, 1 failed"; exit 1; }
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
export TVR_DATA=${TVR_DATA:-$root/../shared/data}
case "$TVR_DATA" in /*) ;; *) TVR_DATA=$root/$TVR_DATA ;; esac
if [ ! -d "$TVR_DATA" ]; then
    if [ "${CI:-}" = true ]; then
        echo "test: the data folder $TVR_DATA is missing (TVR_DATA); under CI=true every data set must be there" >&2
        echo "tests: 0 passed, 1 failed"
        exit 1
    fi
    echo "test: no data folder $TVR_DATA (TVR_DATA): the tests that need its data sets are skipped, each saying so" >&2
fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# lavapipe: a fixed thread count (unset, it takes one or two at random) and
# a private runtime folder (else it prints a harmless error line).
export LP_NUM_THREADS=${LP_NUM_THREADS:-2}
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR=$(mktemp -d)
    export XDG_RUNTIME_DIR
fi
# Every skipped test appends one line here (tvr-testdata, tests-web, tests-slurm).
TVR_SKIPPED=$(mktemp)
export TVR_SKIPPED

log=$(mktemp)
cargo test --release --workspace 2>&1 | tee "$log"
cargo_status=${PIPESTATUS[0]}
read -r passed failed < <(awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { print p + 0, f + 0 }' "$log")
[ "$cargo_status" -eq 0 ] || failed=$((failed + 1))

# A suite that ends with a line `N passed, N failed`: its counts join ours.
suite_status=0
suite() {
    "$@" 2>&1 | tee "$log"
    local st=${PIPESTATUS[0]}
    local sp sf
    read -r sp sf < <(grep -E '^[0-9]+ passed, [0-9]+ failed' "$log" | tail -1 | awk '{ print $1, $3 }')
    passed=$((passed + ${sp:-0}))
    failed=$((failed + ${sf:-0}))
    if [ "$st" -ne 0 ]; then
        suite_status=1
        [ "${sf:-0}" -gt 0 ] || failed=$((failed + 1))
    fi
}
cargo build --release -p tvr >/dev/null 2>&1
# The fuzz targets must build (a debug build; running them is
# scripts/fuzz.sh, not CI).
if cargo build --manifest-path "$root/fuzz/Cargo.toml" >"$log" 2>&1; then
    passed=$((passed + 1))
    echo "ok - the fuzz targets build"
else
    failed=$((failed + 1))
    tail -20 "$log"
    echo "FAIL - the fuzz targets do not build"
fi
# The viewer in real headless Chromium (installs chromium and playwright-core).
suite "$root/tests-web/run.sh"
# The Python package against the binary (a venv in tests-python/.venv).
suite env TVR="$root/target/release/tvr" "$root/tests-python/run.sh"
if [ "$(id -u)" -eq 0 ]; then
    # The launcher on a real one-node SLURM cluster started here.
    suite env TVR="$root/target/release/tvr" "$root/tests-slurm/run.sh"
else
    echo "test: not root, so the SLURM cluster tests (tests-slurm/run.sh) were not run" >&2
fi
rm -f "$log"
if [ -s "$TVR_SKIPPED" ]; then
    echo "test: skipped for missing data ($(wc -l <"$TVR_SKIPPED") tests):"
    sort "$TVR_SKIPPED" | sed 's/^/  /'
fi
rm -f "$TVR_SKIPPED"
echo "tests: $passed passed, $failed failed"
[ "$cargo_status" -eq 0 ] && [ "$suite_status" -eq 0 ]
