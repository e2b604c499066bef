#!/usr/bin/env bash
# The Python package's tests: makes a venv in tests-python/.venv (ignored),
# installs the package from ./crates/python (pip builds it with maturin,
# a release build sharing the workspace's target/) and the test tools
# (pytest, numpy, nibabel, pynrrd, SimpleITK), and runs pytest against the
# real binary (TVR, default target/release/tvr). Ends with one line
# `N passed, N failed` (scripts/test.sh adds it to its counts).
set -uo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
cd "$root"
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
fail() {
    echo "tests-python: $*" >&2
    echo "0 passed, 1 failed"
    exit 1
}
venv=$here/.venv
py=$venv/bin/python
if [ ! -x "$py" ]; then
    python3 -m venv "$venv" || fail "python3 -m venv failed (scripts/setup.sh installs python3-venv)"
fi
# The tools only when missing, so a warm run asks PyPI nothing for them.
if ! "$py" -c "import pytest, numpy, nibabel, nrrd, SimpleITK" 2>/dev/null; then
    "$py" -m pip install -q --disable-pip-version-check pytest numpy nibabel pynrrd SimpleITK ||
        fail "pip could not install pytest numpy nibabel pynrrd SimpleITK"
fi
# Always reinstalled: cargo rebuilds only what changed.
"$py" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps ./crates/python ||
    fail "pip install ./crates/python failed"
export TVR=${TVR:-$root/target/release/tvr}
if [ ! -x "$TVR" ]; then
    cargo build --release -p tvr >/dev/null 2>&1 || fail "the tvr binary $TVR is missing and does not build"
fi
log=$(mktemp)
# From the tests' folder, so `import translucentvr` is the installed package.
(cd "$here" && "$py" -m pytest -q -p no:cacheprovider -rs .) 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
summary=$(grep -E '^=*\s*[0-9]+ (passed|failed|skipped|error)' "$log" | tail -1)
[ -n "$summary" ] || summary=$(tail -1 "$log")
count() { echo "$summary" | grep -oE "[0-9]+ $1" | grep -oE '^[0-9]+' || echo 0; }
passed=$(count passed)
failed=$(( $(count failed) + $(count error) ))
rm -f "$log"
# pytest failed without saying which test (a collection error): one failure.
[ "$status" -ne 0 ] && [ "$failed" -eq 0 ] && failed=1
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
