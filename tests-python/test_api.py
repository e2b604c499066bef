"""The rest of the API: reading, statistics, curves, the Renderer, PNGs."""

import json

import numpy as np
import pytest

import translucentvr as tvr
from conftest import data_file, same, tvr, tvr_npy  # noqa: F811

tvr_cli = tvr
import translucentvr as tvr  # noqa: E402,F811


def test_read_matches_tvr_info():
    import conftest

    for rel in ["fuel/fuel.nii.gz", "headsq_quarter/headsq_quarter.nhdr"]:
        path = data_file(rel, "test_read_matches_tvr_info")
        info = json.loads(conftest.tvr("info", path, "--json").stdout)
        v = tvr.read(path)
        assert list(v.dims) == info["dims"]
        assert v.shape == tuple(reversed(info["dims"]))
        assert str(v.dtype) == info.get("type", info.get("voxel_type", str(v.dtype)))
        for k in ("min", "max", "mean"):
            assert getattr(v, k) == pytest.approx(info[k], rel=1e-12) if k in info else True
        assert v.array.shape == v.shape and not v.array.flags.writeable
        h = v.histogram(64)
        assert h.sum() == np.prod(v.dims)


def test_transfer_functions_round_trip(tmp_path):
    import conftest

    cfg = data_file("seed_format/cthead/cthead.cfg", "test_transfer_functions_round_trip")
    tf = tvr.TransferFunction.read(cfg)
    assert isinstance(tf, tvr.TransferFunction) and len(tf.alpha) >= 1
    files = tf.save(tmp_path / "Copy")
    assert [p.name if hasattr(p, "name") else str(p).split("/")[-1] for p in files] == [
        "CopyRed.curve", "CopyGreen.curve", "CopyBlue.curve", "CopyAlpha.curve"]
    assert tvr.TransferFunction.read(files) == tf
    # The same curves given in code render the config's picture.
    flags = ["--width", 48, "--height", 48, "--slices", 32, "--shadow-res", 48]
    want = tvr_npy(tmp_path, cfg, *flags)
    again = tvr.TransferFunction(tf.red, tf.green, tf.blue, tf.alpha)
    got = tvr.render(tvr.Scene.read(cfg), again, width=48, height=48, slices=32, shadow_res=48, backend="cpu")
    assert same(got, want)
    assert tf(0.5) == again(0.5)
    cm = tvr.TransferFunction.from_colormap(np.array([[0, 0, 1], [1, 1, 0], [1, 0, 0]]), opacity=[(0.2, 0), (1, 0.5)])
    assert cm.red == [(0.0, 0.0), (0.5, 1.0), (1.0, 1.0)] and cm.alpha == [(0.2, 0.0), (1.0, 0.5)]
    with pytest.raises(ValueError):
        tvr.TransferFunction.from_colormap(np.zeros((4, 2)))


def test_renderer_orbit_and_stats(tmp_path):
    path = data_file("fuel/fuel.nii.gz", "test_renderer_orbit_and_stats")
    vol = tvr.read(path)
    # Its NIfTI sform declares RAS: read keeps it, so the frames below are
    # tvr render's of the file, superior up, facing anterior.
    assert vol.orientation == "RAS"
    r = tvr.Renderer(vol, width=40, height=40, slices=24, shadow_res=40, backend="cpu")
    assert r.backend == "cpu" and r.last_stats is None and r.dims == vol.dims
    frames = list(r.orbit(3, elevation=10))
    assert len(frames) == 3
    for i, f in enumerate(frames):
        want = tvr_npy(tmp_path, path, "--width", 40, "--height", 40, "--slices", 24, "--shadow-res", 40,
                       "--elevation", 10, "--azimuth", 120 * i)
        assert same(f, want), i
    s = r.last_stats
    assert s["samples"] > 0 and s["frame_ms"] > 0 and set(s) >= {"pass1_ms", "pass2_ms", "pass3_ms"}
    # A later frame may change the slices; the prepared volume stays.
    assert same(r.render(slices=31), tvr_npy(tmp_path, path, "--width", 40, "--height", 40, "--slices", 31,
                                               "--shadow-res", 40))
    with pytest.raises(ValueError, match="range is fixed"):
        r.render(range=(0, 10))


def test_png_is_the_binarys(tmp_path):
    import conftest

    cfg = data_file("seed_format/nucleon/nucleon.cfg", "test_png_is_the_binarys")
    img = tvr.render(tvr.Scene.read(cfg), width=40, height=30, slices=30, background=(0.2, 0.3, 0.4), backend="cpu")
    png = tmp_path / "tvr.png"
    conftest.tvr("render", cfg, "-o", png, "--width", 40, "--height", 30, "--slices", 30,
                 "--background", "0.2,0.3,0.4", "--backend", "cpu")
    mine = tmp_path / "mine.png"
    tvr.save_png(img, mine)
    assert mine.read_bytes() == png.read_bytes()
    assert img._repr_png_() == png.read_bytes()
    rgb = tvr.to_rgb8(img)
    assert rgb.shape == (30, 40, 3) and rgb.dtype == np.uint8
    # np.asarray is the plain array, no copy.
    a = np.asarray(img)
    assert type(a) is np.ndarray and np.shares_memory(a, img)
    assert img[0]._repr_png_() is None  # a row is no longer a frame


def test_gpu_backend_draws_the_cpu_picture(tmp_path):
    """backend="gpu" (lavapipe here) draws the CPU's picture within the
    bound the Rust tests hold it to (1e-3), frame after frame."""
    import os

    path = data_file("headsq_quarter/headsq_quarter.nhdr", "test_gpu_backend_draws_the_cpu_picture")
    vol = tvr.read(path)
    kw = dict(width=48, height=40, slices=40, shadow_res=48)
    try:
        gpu = tvr.Renderer(vol, backend="gpu", **kw)
    except ValueError as e:
        if "adapter" not in str(e) and "Vulkan" not in str(e):
            raise
        if os.environ.get("CI") == "true":
            pytest.fail(f"no Vulkan adapter under CI=true: {e}")
        pytest.skip(f"no Vulkan adapter: {e}")
    assert gpu.backend.startswith("gpu: ")
    cpu = tvr.Renderer(vol, backend="cpu", **kw)
    for az in (0, 100):
        g, c = np.asarray(gpu.render(azimuth=az)), np.asarray(cpu.render(azimuth=az))
        assert c.any() and np.abs(g - c).max() <= 1e-3, (az, np.abs(g - c).max())


def test_colormap_by_name():
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        with pytest.raises(ImportError, match="needs matplotlib"):
            tvr.TransferFunction.from_colormap("viridis")
        return
    tf = tvr.TransferFunction.from_colormap("viridis", opacity=[(0, 0), (1, 0.4)], points=5)
    assert len(tf.red) == 5 and tf.alpha == [(0.0, 0.0), (1.0, 0.4)]
    with pytest.raises(ValueError, match="not a matplotlib colormap"):
        tvr.TransferFunction.from_colormap("no-such-map")


def test_voxel_layout_rows_renders_the_cli_picture(tmp_path):
    # A 16-bit CT head in rows, in bricks and by the binary: the same bits.
    path = data_file("headsq_quarter/headsq_quarter.nhdr", "test_voxel_layout_rows_renders_the_cli_picture")
    flags = ["--width", 40, "--height", 36, "--slices", 30, "--shadow-res", 32]
    want = tvr_npy(tmp_path, path, *flags, "--voxel-layout", "bricks")
    vol = tvr.read(path)
    for layout in ("rows", "bricks", "auto"):
        got = tvr.render(vol, width=40, height=36, slices=30, shadow_res=32, backend="cpu", voxel_layout=layout)
        assert same(got, want), layout
    assert np.asarray(want)[..., 3].max() > 0.05
    with pytest.raises(ValueError, match="`auto`, `bricks` or `rows`"):
        tvr.render(vol, width=8, height=8, backend="cpu", voxel_layout="tiles")
