"""Shared helpers of the Python package's tests: where the data sets and
the `tvr` binary are, and `tvr render` run for comparison.

Data sets come from TVR_DATA (default ../shared/data beside the
checkout), else from the copies the repository carries (data/). A test
whose data is in neither is skipped with one line (also appended to the
file TVR_SKIPPED names, which scripts/test.sh lists); under CI=true it
fails instead.
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def data_dir() -> Path:
    d = os.environ.get("TVR_DATA")
    return (ROOT / d) if d else ROOT / "../shared/data"


def data_file(rel: str, test: str) -> Path:
    """`rel` from the data folder, else from data/; else skip (CI: fail)."""
    for base in (data_dir(), ROOT / "data"):
        p = base / rel
        if p.exists():
            return p
    line = f"skipped: tests-python {test}: needs {rel} from TVR_DATA ({data_dir()}), which is missing"
    if os.environ.get("CI") == "true":
        pytest.fail(line + "; under CI=true every data set must be there")
    skipped = os.environ.get("TVR_SKIPPED")
    if skipped:
        with open(skipped, "a") as f:
            f.write(line + "\n")
    pytest.skip(line)


def tvr_bin() -> Path:
    return Path(os.environ.get("TVR", ROOT / "target/release/tvr"))


def tvr(*args, check=True) -> subprocess.CompletedProcess:
    """Runs the real binary."""
    r = subprocess.run([str(tvr_bin()), *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"tvr {' '.join(map(str, args))} failed: {r.stderr}")
    return r


def tvr_npy(tmp_path: Path, scene, *flags) -> np.ndarray:
    """`tvr render SCENE -o x.npy FLAGS` (on the CPU), as an array."""
    out = tmp_path / f"tvr-{len(list(tmp_path.iterdir()))}.npy"
    tvr("render", scene, "-o", out, "--backend", "cpu", *flags)
    return np.load(out)


def tvr_error(*args) -> str:
    """The message `tvr` prints for a failing command (after `tvr: error: `)."""
    r = tvr(*args, check=False)
    assert r.returncode != 0, f"tvr {args} should fail"
    lines = [l for l in r.stderr.splitlines() if l.startswith("tvr: error: ")]
    assert len(lines) == 1, r.stderr
    return lines[0][len("tvr: error: "):]


def same(a, b) -> bool:
    """Bit for bit: same shape and the same float32 bits."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def pytest_configure(config):
    assert tvr_bin().exists(), f"{tvr_bin()} is missing: cargo build --release -p tvr (or set TVR)"
