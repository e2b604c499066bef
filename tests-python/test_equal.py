"""The package's frames equal `tvr render`'s .npy bit for bit: scenes,
arrays from nibabel, pynrrd and SimpleITK, every dtype and memory order."""

import glob

import numpy as np
import pytest

import translucentvr as tvr
from conftest import data_dir, data_file, same, tvr_npy

# Small and few slices: these run on the CPU in CI.
SMALL = dict(width=64, height=48, slices=40, shadow_res=64, backend="cpu")
SMALL_FLAGS = ["--width", 64, "--height", 48, "--slices", 40, "--shadow-res", 64]


def seed_configs():
    cfgs = sorted(glob.glob(str(data_dir() / "seed_format/*/*.cfg")))
    return cfgs or ["seed_format/<none>/<none>.cfg"]


@pytest.mark.parametrize("cfg", seed_configs(), ids=lambda p: p.split("/")[-1])
def test_seed_config_equals_tvr_render(cfg, tmp_path):
    if "<none>" in cfg:
        data_file("seed_format/cthead/cthead.cfg", "test_seed_config_equals_tvr_render")
    img = tvr.render(tvr.Scene.read(cfg), **SMALL)
    assert isinstance(img, tvr.Image) and img.shape == (48, 64, 4) and img.dtype == np.float32
    want = tvr_npy(tmp_path, cfg, *SMALL_FLAGS)
    assert np.asarray(img).any(), "an empty picture proves nothing"
    assert same(img, want)


def test_every_flag_equals_tvr_render(tmp_path):
    cfg = data_file("seed_format/nucleon/nucleon.cfg", "test_every_flag_equals_tvr_render")
    kw = dict(azimuth=40, elevation=-25, distance=2.2, fov=35, up="+z", light_world=(1, 0.5, -0.2),
              ambient=0.2, diffuse=0.7, scattering=0.5, background=(0.1, 0.2, 0.3))
    img = tvr.render(tvr.Scene.read(cfg), **SMALL, **kw)
    want = tvr_npy(tmp_path, cfg, *SMALL_FLAGS, "--azimuth", 40, "--elevation", -25, "--distance", 2.2,
                   "--fov", 35, "--up", "+z", "--light-world", "1,0.5,-0.2", "--ambient", 0.2,
                   "--diffuse", 0.7, "--scattering", 0.5, "--background", "0.1,0.2,0.3")
    assert same(img, want)
    assert img.background == (0.1, 0.2, 0.3)


def test_toml_scene_equals_tvr_render(tmp_path):
    nii = data_file("fuel/fuel.nii.gz", "test_toml_scene_equals_tvr_render")
    scene = tmp_path / "fuel.toml"
    scene.write_text(f'''volume = "{nii}"
range = [10, 200]
[transfer]
red = [[0, 1], [1, 0.8]]
green = [[0, 0.4], [1, 1]]
blue = [[0, 0.1], [0.5, 0.6], [1, 1]]
alpha = [[0, 0], [0.1, 0], [1, 0.6]]
[camera]
width = 50
height = 40
azimuth = 30
elevation = 15
[light]
camera = [0.3, 0.8, 0.5]
ambient = 0.1
[render]
slices = 48
shadow_res = 96
backend = "cpu"
''')
    img = tvr.render(tvr.Scene.read(scene))
    assert img.shape == (40, 50, 4)
    assert same(img, tvr_npy(tmp_path, scene))
    # Overrides as flags.
    img = tvr.render(tvr.Scene.read(scene), azimuth=200, slices=30)
    assert same(img, tvr_npy(tmp_path, scene, "--azimuth", 200, "--slices", 30))


def volume_cases():
    return ["seg3d_mr_head/MR.nii.gz", "fuel/fuel.nii.gz"]


@pytest.mark.parametrize("rel", volume_cases())
def test_nibabel_array_equals_tvr_render_of_the_file(rel, tmp_path):
    nib = pytest.importorskip("nibabel")
    path = data_file(rel, "test_nibabel_array_equals_tvr_render_of_the_file")
    img = nib.load(str(path))
    # Stored values, before any scl_slope: as tvr reads them.
    array = np.asanyarray(img.dataobj.get_unscaled())
    vol = tvr.Volume(array, spacing=tuple(float(z) for z in img.header.get_zooms()[:3]), axes="xyz")
    assert vol.dims == array.shape
    want = tvr_npy(tmp_path, path, *SMALL_FLAGS, "--up", "+z")
    assert same(tvr.render(vol, **SMALL, up="+z"), want)  # the automatic curves
    assert same(tvr.render(vol, tvr.TransferFunction.auto(vol), **SMALL, up="+z"), want)


@pytest.mark.parametrize("rel", ["headsq_quarter/headsq_quarter.nhdr", "tooth/tooth.nrrd", "cthead_unc/CThead.nhdr"])
def test_pynrrd_and_simpleitk_arrays_equal_tvr_render_of_the_file(rel, tmp_path):
    nrrd = pytest.importorskip("nrrd")
    sitk = pytest.importorskip("SimpleITK")
    path = data_file(rel, "test_pynrrd_and_simpleitk_arrays_equal_tvr_render_of_the_file")
    # An array declares no orientation: both sides name the up axis (the
    # file's own default view is tvr.read's, tested apart).
    want = tvr_npy(tmp_path, path, *SMALL_FLAGS, "--azimuth", 70, "--up", "+z")

    data, header = nrrd.read(str(path), index_order="C")  # z, y, x
    if "spacings" in header:
        spacing = tuple(float(s) for s in header["spacings"])
    else:
        spacing = tuple(float(np.linalg.norm(d)) for d in header["space directions"])
    vol = tvr.Volume(data, spacing=spacing, axes="zyx")
    assert same(tvr.render(vol, **SMALL, azimuth=70, up="+z"), want)

    image = sitk.ReadImage(str(path))
    array = sitk.GetArrayViewFromImage(image)  # z, y, x
    vol = tvr.Volume(array, spacing=image.GetSpacing(), axes="zyx")
    assert vol.dims == image.GetSize()
    assert same(tvr.render(vol, **SMALL, azimuth=70, up="+z"), want)


def blob(shape_zyx, dtype):
    """A smooth, lopsided blob of values in dtype's range (not all the same)."""
    z, y, x = np.meshgrid(*[np.linspace(-1, 1, n) for n in shape_zyx], indexing="ij")
    f = np.exp(-3 * ((x - 0.2) ** 2 + (y + 0.1) ** 2 + 1.5 * z ** 2)) + 0.3 * (x > 0.5)
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        lo, hi = max(info.min, -20000), min(info.max, 60000)
        return (lo + (hi - lo) * f / f.max()).astype(dtype)
    return (f * 1000 - 200).astype(dtype)


DTYPES = ["uint8", "uint16", "int16", "int32", "float32", "float64"]


@pytest.mark.parametrize("dtype", DTYPES)
def test_every_dtype_and_order_equals_tvr_render(dtype, tmp_path):
    zyx = blob((12, 16, 20), np.dtype(dtype))
    raw = tmp_path / f"blob_20x16x12_{dtype}.raw"
    raw.write_bytes(zyx.astype(zyx.dtype.newbyteorder("<")).tobytes())  # x fastest, little-endian
    flags = ["--width", 40, "--height", 32, "--slices", 30, "--shadow-res", 48, "--azimuth", 25]
    want = tvr_npy(tmp_path, raw, *flags)
    assert np.asarray(want).any()
    kw = dict(width=40, height=32, slices=30, shadow_res=48, azimuth=25, backend="cpu")
    big = np.zeros((24, 18, 60), dtype=zyx.dtype)
    big[::2, 1:-1, ::3] = zyx
    arrays = {
        "C zyx": (zyx, "zyx"),
        "Fortran zyx": (np.asfortranarray(zyx), "zyx"),
        "nibabel-like xyz": (np.asfortranarray(zyx.T), "xyz"),
        "C xyz": (np.ascontiguousarray(zyx.T), "xyz"),
        "strided view": (big[::2, 1:-1, ::3], "zyx"),
        "yxz": (zyx.transpose(1, 2, 0), "yxz"),
        "big-endian": (zyx.astype(zyx.dtype.newbyteorder(">")), "zyx"),
    }
    for name, (a, axes) in arrays.items():
        vol = tvr.Volume(a, axes=axes)
        assert vol.dims == (20, 16, 12) and vol.dtype == np.dtype(dtype), name
        assert same(vol.array, zyx), name
        assert same(tvr.render(vol, **kw), want), f"{dtype} {name}"
    # A volume read from the file renders the same.
    assert same(tvr.render(tvr.read(raw), **kw), want)
