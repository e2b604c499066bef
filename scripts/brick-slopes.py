#!/usr/bin/env python3
"""How many of a scene's non-empty bricks could be sampled in `f32`.

An analysis behind docs/performance.md ("Why the CT head misses 10 fps on
Zen 3"), not part of the renderer: interpolation in `f32` moves a density
by up to about 6·2⁻²⁴ (3.6e-7), so a sample's opacity moves by the alpha
curve's slope times that times the opacity exponent `e`, and a pixel by
at most the sum over its samples. Within the 1e-5 contract, a brick may
take `f32` only where the steepest alpha segment its min..max range
touches is below THRESHOLD (default 0.08: 1e-5 over 300 slices, `e`
about 1.4, 3.6e-7 a sample). This prints, over the 8³ bricks with their
one-voxel apron (as the renderer's min/max grid), how many are empty (zero
opacity throughout), how many are non-empty, and how many of those stay
below THRESHOLD.

    scripts/brick-slopes.py CONFIG [THRESHOLD]

CONFIG is a seed config file (9 lines) whose volume descriptor holds
unsigned-char or unsigned-short data. Needs numpy.
"""
import os
import sys

import numpy as np

BRICK = 8


def fail(msg):
    print(f"brick-slopes.py: {msg}", file=sys.stderr)
    sys.exit(2)


def curve(path):
    xs, ys = [], []
    try:
        lines = open(path).read().splitlines()
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    for n, line in enumerate(lines, 1):
        line = line.split("#")[0].strip()
        if not line:
            continue
        try:
            x, y = (float(t) for t in line.split())
        except ValueError:
            fail(f"{path}:{n}: expected two numbers 'x y', found '{line}'")
        if xs and x <= xs[-1]:
            fail(f"{path}:{n}: x must increase, {x} follows {xs[-1]}")
        xs.append(x)
        ys.append(y)
    if not xs:
        fail(f"{path}: no control points")
    return xs, ys


def volume(path):
    keys, files = {}, []
    try:
        lines = open(path).read().splitlines()
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    for line in lines:
        line = line.split("#")[0].strip()
        if "=" in line:
            k, v = line.split("=", 1)
            keys[k.strip()] = v.strip()
        elif line:
            files.append(os.path.join(os.path.dirname(path), line))
    for k in ("width", "height", "depth", "voxeltype"):
        if k not in keys:
            fail(f"{path}: no '{k}=' line")
    if keys.get("endian", "little") != "little":
        fail(f"{path}: only little-endian data is read here")
    types = {"unsigned-char": "u1", "unsigned-short": "<u2"}
    if keys.get("voxeltype") not in types:
        fail(f"{path}: voxeltype must be one of {', '.join(types)}")
    try:
        dims = [int(keys[k]) for k in ("width", "height", "depth")]
    except ValueError:
        fail(f"{path}: width, height and depth must be integers")
    raw = b""
    for f in files:
        try:
            raw += open(f, "rb").read()
        except OSError as e:
            fail(f"{f} (named in {path}): {e.strerror}")
    v = np.frombuffer(raw, dtype=types[keys["voxeltype"]])
    if v.size < np.prod(dims):
        fail(f"{path}: the data files hold {v.size} voxels, not {np.prod(dims)}")
    v = v[: np.prod(dims)].reshape(dims[2], dims[1], dims[0]).astype(np.float64)
    if keys["voxeltype"] == "unsigned-char":
        return v / 255.0
    lo, hi = v.min(), v.max()
    return np.zeros_like(v) if hi == lo else (v - lo) / (hi - lo)


def main():
    if len(sys.argv) not in (2, 3):
        fail("usage: brick-slopes.py CONFIG [THRESHOLD]")
    cfg = sys.argv[1]
    try:
        threshold = float(sys.argv[2]) if len(sys.argv) == 3 else 0.08
    except ValueError:
        fail(f"THRESHOLD must be a number, not '{sys.argv[2]}'")
    try:
        lines = [ln.strip() for ln in open(cfg).read().splitlines()]
    except OSError as e:
        fail(f"{cfg}: {e.strerror}")
    if len(lines) < 9:
        fail(f"{cfg}: a seed config has 9 lines, this one {len(lines)}")
    at = lambda p: os.path.join(os.path.dirname(cfg), p)  # noqa: E731
    d = volume(at(lines[0]))
    if lines[7] == "flipped":
        d = d[::-1]
    xs, ys = curve(at(lines[4]))
    seg = [
        (xs[i], xs[i + 1], abs((ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])))
        for i in range(len(xs) - 1)
    ]
    nz, ny, nx = d.shape
    empty = shown = safe = 0
    for bz in range(0, nz, BRICK):
        for by in range(0, ny, BRICK):
            for bx in range(0, nx, BRICK):
                b = d[bz : bz + BRICK + 1, by : by + BRICK + 1, bx : bx + BRICK + 1]
                lo, hi = b.min(), b.max()
                # A piecewise-linear curve's maximum over [lo, hi] is at an
                # end or at a control point inside.
                pts = [lo, hi] + [x for x in xs if lo < x < hi]
                if max(np.interp(pts, xs, ys)) <= 0.0:
                    empty += 1
                    continue
                shown += 1
                steep = max((s for a, z, s in seg if z > lo and a < hi), default=0.0)
                safe += steep <= threshold
    print(f"{cfg}: {empty} empty bricks, {shown} non-empty; of these {safe} "
          f"({100.0 * safe / max(shown, 1):.1f} %) touch no alpha segment steeper than {threshold}")


if __name__ == "__main__":
    main()
