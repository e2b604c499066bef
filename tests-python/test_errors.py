"""Bad input raises the right exception with the command line's message;
the interpreter lives on."""

import numpy as np
import pytest

import translucentvr as tvr
from conftest import data_file, same, tvr_error, tvr_npy


def test_bad_arrays():
    with pytest.raises(ValueError, match=r"shape \(4, 5\) \(2 dimensions\); a volume has 3"):
        tvr.Volume(np.zeros((4, 5), np.uint8))
    with pytest.raises(ValueError, match="4 dimensions"):
        tvr.Volume(np.zeros((2, 3, 4, 5), np.uint8))
    for dt in (np.complex64, np.bool_, np.float16, object):
        with pytest.raises(TypeError, match="is not a voxel type"):
            tvr.Volume(np.zeros((2, 3, 4), dt))
    with pytest.raises(TypeError, match="expected a numpy array, got list"):
        tvr.Volume([[[1, 2]]])
    a = np.ones((3, 4, 5), np.float32)
    a[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match="numpy array: holds a NaN or infinite voxel value"):
        tvr.Volume(a)
    a[1, 2, 3] = np.inf
    with pytest.raises(ValueError, match="NaN or infinite"):
        tvr.Volume(a.astype(np.float64))
    with pytest.raises(ValueError, match="axes"):
        tvr.Volume(np.zeros((2, 3, 4), np.uint8), axes="zzy")
    with pytest.raises(ValueError, match="spacing"):
        tvr.Volume(np.zeros((2, 3, 4), np.uint8), spacing=(1, 0, 1))
    with pytest.raises(ValueError, match="have a zero"):
        tvr.Volume(np.zeros((0, 3, 4), np.uint8))
    with pytest.raises(ValueError, match="range"):
        tvr.Volume(np.zeros((2, 3, 4), np.uint8), range=(5, 5))


def test_bad_curves():
    ok = [(0, 0), (1, 1)]
    with pytest.raises(ValueError, match="red: a curve needs at least one control point"):
        tvr.TransferFunction([], ok, ok, ok)
    with pytest.raises(ValueError, match="alpha: control point 2 has x = 0.5, not greater than the previous x = 0.5"):
        tvr.TransferFunction(ok, ok, ok, [(0.5, 0), (0.5, 1)])
    with pytest.raises(ValueError, match="outside"):
        tvr.TransferFunction(ok, [(0, 2)], ok, ok)


def test_missing_files_and_bad_files_name_file_and_line(tmp_path):
    missing = tmp_path / "nothere.nrrd"
    with pytest.raises(FileNotFoundError) as e:
        tvr.read(missing)
    assert str(e.value) == tvr_error("info", missing)
    with pytest.raises(FileNotFoundError):
        tvr.Scene.read(tmp_path / "nothere.cfg")
    # A config whose volume is missing: traced to its line 1, as tvr says.
    cfg = tmp_path / "bad.cfg"
    cfg.write_text("gone.volume\nR.curve\nG.curve\nB.curve\nA.curve\n30\n64\nnot flipped\nobjdiv\n")
    with pytest.raises(FileNotFoundError) as e:
        tvr.render(tvr.Scene.read(cfg), backend="cpu")
    assert f"{cfg}:1:" in str(e.value)
    assert str(e.value) == tvr_error("render", cfg, "-o", tmp_path / "x.npy", "--backend", "cpu")
    # A config line that is wrong: ValueError naming file and line.
    cfg.write_text("gone.volume\nR.curve\nG.curve\nB.curve\nA.curve\nmany\n64\nnot flipped\nobjdiv\n")
    with pytest.raises(ValueError) as e:
        tvr.Scene.read(cfg)
    assert str(e.value) == tvr_error("render", cfg, "-o", tmp_path / "x.npy")
    assert f"{cfg}:6:" in str(e.value)
    # A curve file that is wrong.
    bad = tmp_path / "bad.curve"
    bad.write_text("0 0\n0.5 x\n")
    with pytest.raises(ValueError, match=f"{bad}:2:"):
        tvr.TransferFunction.read([bad] * 4)


def test_bad_settings_say_what_the_flag_says(tmp_path):
    vol = tvr.Volume(np.arange(60, dtype=np.uint8).reshape(3, 4, 5))
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        tvr.render(vol, colour=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        tvr.Renderer(vol, colour=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        tvr.Renderer(vol, backend="cpu").render(colour=1)
    nrrd = data_file("headsq_quarter/headsq_quarter.nhdr", "test_bad_settings_say_what_the_flag_says")
    for kw, flags in [
        (dict(width=0), ["--width", "0"]),
        (dict(slices=0), ["--slices", "0"]),
        (dict(shadow_res=100000), ["--shadow-res", "100000"]),
        (dict(ambient=-1.0), ["--ambient=-1"]),
    ]:
        with pytest.raises(ValueError) as e:
            tvr.render(tvr.Scene.read(nrrd), **kw)
        if flags:
            assert str(e.value) == tvr_error("render", nrrd, "-o", tmp_path / "x.npy", *flags)
    # Beyond ±89.9° the elevation is clamped with the command line's warning.
    with pytest.warns(UserWarning, match=r"--elevation 95 is beyond ±89.9°; using 89.9"):
        img = tvr.render(tvr.Scene.read(nrrd), elevation=95, width=24, height=24, slices=20, backend="cpu")
    want = tvr_npy(tmp_path, nrrd, "--elevation", 95, "--width", 24, "--height", 24, "--slices", 20)
    assert same(img, want)
    with pytest.raises(ValueError, match="up"):
        tvr.render(vol, up="sideways")
    with pytest.raises(ValueError, match="backend"):
        tvr.render(vol, backend="cuda")
    with pytest.raises(TypeError, match="width: expected an integer"):
        tvr.render(vol, width="wide")
    with pytest.raises(ValueError, match="light_camera and light_world"):
        tvr.render(vol, light_camera=(0, 0, 1), light_world=(0, 1, 0))
    with pytest.raises(TypeError, match="expected a Volume or a Scene"):
        tvr.render(np.zeros((2, 2, 2)))
    # And the interpreter lives on: a frame still renders.
    img = tvr.render(vol, width=8, height=8, backend="cpu")
    assert img.shape == (8, 8, 4)
