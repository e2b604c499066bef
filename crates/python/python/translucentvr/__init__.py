"""translucentvr: volumes with volumetric shadows and translucency by
half-angle slicing, from Python.

numpy volumes in, shadowed pictures out::

    import nibabel as nib, translucentvr as tvr
    img = nib.load("head.nii.gz")
    vol = tvr.Volume(img.dataobj.get_unscaled(), spacing=img.header.get_zooms()[:3], axes="xyz")
    tvr.render(vol, up="+z", azimuth=30)          # shows itself in Jupyter

Every picture comes from the same code as ``tvr render`` (one rank of the
distributed frame), so ``render(Scene.read(cfg))`` equals
``tvr render cfg -o x.npy`` bit for bit. Keyword names are the command
line's flags with ``_`` for ``-`` (``shadow_res`` for ``--shadow-res``),
and their defaults are the command line's.
"""

from __future__ import annotations

from typing import Iterator, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tvr
from ._tvr import Scene, Volume, read

__all__ = [
    "Image",
    "Renderer",
    "Scene",
    "TransferFunction",
    "Volume",
    "read",
    "render",
    "save_png",
    "to_rgb8",
]

Point = Tuple[float, float]
RGB = Tuple[float, float, float]


class Image(np.ndarray):
    """A rendered frame: an ``(H, W, 4)`` float32 numpy array of
    premultiplied RGBA, row 0 the top (what ``tvr render -o x.npy``
    writes), that shows itself as a picture in Jupyter (``_repr_png_``:
    the PNG ``tvr render -o x.png`` writes, over :attr:`background`).

    ``np.asarray(image)`` is the plain array, without a copy.
    """

    #: The background the picture is shown over (the render's).
    background: RGB = (0.0, 0.0, 0.0)
    #: The renderer's figures for this frame (see Renderer.last_stats).
    stats: Optional[dict] = None

    def __array_finalize__(self, obj) -> None:
        if obj is not None:
            self.background = getattr(obj, "background", (0.0, 0.0, 0.0))
            self.stats = getattr(obj, "stats", None)

    def _is_frame(self) -> bool:
        return self.ndim == 3 and self.shape[2] == 4 and self.dtype == np.float32

    def _repr_png_(self) -> Optional[bytes]:
        """The PNG bytes, for IPython's rich display (None for a slice
        that is no longer a frame)."""
        if not self._is_frame():
            return None
        return _tvr.png_bytes(np.asarray(self), tuple(self.background))

    def to_rgb8(self, background: Optional[Sequence[float]] = None) -> np.ndarray:
        """The PNG's pixels: ``(H, W, 3)`` uint8 over ``background``
        (default: this frame's)."""
        return to_rgb8(self, background)

    def save(self, path, background: Optional[Sequence[float]] = None) -> None:
        """Writes ``.png`` (over ``background``, default this frame's) or
        ``.npy``, chosen by the extension, as ``tvr render -o``."""
        bg = self.background if background is None else background
        _tvr.save_image(np.asarray(self), path, tuple(bg))


def _frame(array: np.ndarray, background, stats) -> Image:
    img = array.view(Image)
    img.background = tuple(float(b) for b in background)
    img.stats = stats
    return img


class TransferFunction(_tvr.TransferFunction):
    """Four piecewise-linear curves over densities in [0, 1]: red, green,
    blue and alpha (the opacity of one sample a voxel apart).

    ``TransferFunction(red=[(x, y), ...], green=..., blue=..., alpha=...)``:
    each a list of points with ``x`` strictly increasing, both in [0, 1];
    a curve is constant beyond its first and last point.
    """

    @classmethod
    def _of(cls, tf: _tvr.TransferFunction) -> "TransferFunction":
        return cls(tf.red, tf.green, tf.blue, tf.alpha)

    @classmethod
    def read(cls, source) -> "TransferFunction":
        """The curves a seed config or TOML scene names (a path), or four
        ``.curve`` files (a list of paths: red, green, blue, alpha)."""
        return cls._of(_tvr.TransferFunction.read(source))

    @classmethod
    def auto(cls, volume: Volume) -> "TransferFunction":
        """The automatic curves ``tvr render`` gives a volume without
        curves (from the histogram of its densities)."""
        return cls._of(_tvr.TransferFunction.auto(volume))

    @classmethod
    def from_colormap(
        cls,
        colormap: Union[str, np.ndarray, Sequence[Sequence[float]]],
        opacity: Sequence[Point] = ((0.0, 0.0), (1.0, 0.3)),
        points: int = 33,
    ) -> "TransferFunction":
        """Colour from a colormap over densities 0..1, opacity from the
        ``(x, a)`` points ``opacity`` (default: a ramp from 0 to 0.3).

        ``colormap`` is a matplotlib colormap name (needs matplotlib) or an
        ``N × 3`` array of RGB in [0, 1], spread evenly over 0..1. A named
        colormap is sampled at ``points`` evenly spaced densities.
        """
        if isinstance(colormap, str):
            try:
                import matplotlib
            except ImportError as e:
                raise ImportError(
                    "TransferFunction.from_colormap: a colormap name needs matplotlib "
                    "(pip install matplotlib), or pass an N x 3 array of RGB"
                ) from e
            try:
                cmap = matplotlib.colormaps[colormap]
            except KeyError as e:
                raise ValueError(f"from_colormap: {colormap!r} is not a matplotlib colormap") from e
            xs = np.linspace(0.0, 1.0, max(int(points), 2))
            rgb = np.asarray(cmap(xs))[:, :3]
        else:
            rgb = np.asarray(colormap, dtype=np.float64)
            if rgb.ndim != 2 or rgb.shape[1] != 3 or rgb.shape[0] < 1:
                raise ValueError(
                    f"from_colormap: expected an N x 3 array of RGB, got shape {rgb.shape}"
                )
            n = rgb.shape[0]
            xs = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
        curves = [[(float(x), float(c)) for x, c in zip(xs, rgb[:, i])] for i in range(3)]
        return cls(curves[0], curves[1], curves[2], [(float(x), float(a)) for x, a in opacity])


class Renderer(_tvr.Renderer):
    """A volume prepared once — normalised, bricked, on the GPU where
    that backend runs — for many fast frames.

    ``Renderer(source, tf=None, **settings)``: ``source`` is a
    :class:`Volume` or a :class:`Scene`; ``tf`` a :class:`TransferFunction`
    (None: the scene's curves, or a volume's automatic curves).
    ``settings`` are :func:`render`'s keywords; ``range``, ``threads``,
    ``backend``, ``gpu`` and ``voxel_layout`` are fixed here, the others
    are the defaults of each frame. One frame runs at a time in a process.
    """

    def render(self, **settings) -> Image:
        """One frame as an :class:`Image`; ``settings`` (camera, light,
        slices, background) override the renderer's for this frame only.
        Ctrl-C stops it within a block of slices (KeyboardInterrupt)."""
        array = super().render(**settings)
        bg = settings.get("background") or self.settings["background"]
        return _frame(array, bg, self.last_stats)

    def orbit(self, n: int, **settings) -> Iterator[Image]:
        """``n`` frames around the azimuth, as ``tvr render --orbit n``:
        frame ``i`` at ``azimuth + 360·i/n`` (the given azimuth, else the
        renderer's)."""
        if int(n) < 1:
            raise ValueError("--orbit must be at least 1")
        az = settings.pop("azimuth", None)
        if az is None:
            az = self.settings["azimuth"]
        for i in range(int(n)):
            yield self.render(azimuth=az + 360.0 * i / int(n), **settings)


def render(
    source: Union[Volume, Scene],
    tf: Optional[TransferFunction] = None,
    *,
    width: Optional[int] = None,
    height: Optional[int] = None,
    azimuth: Optional[float] = None,
    elevation: Optional[float] = None,
    distance: Optional[float] = None,
    fov: Optional[float] = None,
    up: Optional[str] = None,
    slices: Optional[int] = None,
    shadow_res: Optional[int] = None,
    light_camera: Optional[Sequence[float]] = None,
    light_world: Optional[Sequence[float]] = None,
    ambient: Optional[float] = None,
    diffuse: Optional[float] = None,
    scattering: Optional[float] = None,
    background: Optional[Sequence[float]] = None,
    range: Optional[Tuple[float, float]] = None,
    backend: Optional[str] = None,
    threads: Optional[int] = None,
    gpu: Optional[int] = None,
    voxel_layout: Optional[str] = None,
) -> Image:
    """Renders one frame of a :class:`Volume` (with ``tf``, default its
    automatic curves) or a :class:`Scene` (``tf`` replaces its curves),
    as ``tvr render SOURCE -o x.npy`` with the same flags would.

    Returns an :class:`Image`: ``(H, W, 4)`` float32 premultiplied RGBA,
    row 0 the top. A keyword left None keeps the scene's value, else the
    command line's default:

    - ``width``, ``height``: 512 × 512 pixels;
    - ``azimuth`` 0 (looking down −z), ``elevation`` 0 (within ±89.9),
      degrees; ``distance`` 2.5 from the centre; ``fov`` 30° vertical;
    - ``up``: "+y" — the axis the orbit turns about and the view keeps up
      ("+x", "-x", "+y", "-y", "+z", "-z"; CT and MRI usually want "+z");
    - ``slices``: ⌈1.5·max dim⌉ (or the config's); ``shadow_res``: 512
      (or the config's), the light buffer's side;
    - ``light_camera``: (-0.4, 0.6, 1), the direction toward the light in
      camera coordinates; or ``light_world`` in world coordinates;
    - ``ambient`` (k_a) 0, ``diffuse`` (k_d) 1, ``scattering`` 0;
    - ``background``: (0, 0, 0), used by the PNG and the display only;
    - ``range``: the normalisation range in stored units (a Volume's own
      ``range`` otherwise; default 0..255 for uint8, else min..max);
    - ``backend``: "auto" (a hardware GPU if Vulkan finds one, else the
      CPU), "cpu" or "gpu"; ``gpu``: the adapter index;
    - ``threads``: all cores; set once per process (the first render that
      names it), as the command line sets it once;
    - ``voxel_layout``: "auto", "bricks" or "rows", how the CPU renderer
      keeps the voxels (``--voxel-layout``): "rows" holds only the stored
      bytes (1 a voxel for uint8) for frames 5–20 % slower, the same
      picture.

    The GIL is released while it renders; Ctrl-C raises KeyboardInterrupt
    within a block of slices. Bad settings raise ValueError or TypeError
    with the command line's message (it names the flag).
    """
    given = dict(
        width=width, height=height, azimuth=azimuth, elevation=elevation, distance=distance,
        fov=fov, up=up, slices=slices, shadow_res=shadow_res, light_camera=light_camera,
        light_world=light_world, ambient=ambient, diffuse=diffuse, scattering=scattering,
        background=background, range=range, backend=backend, threads=threads, gpu=gpu,
        voxel_layout=voxel_layout,
    )
    settings = {k: v for k, v in given.items() if v is not None}
    return Renderer(source, tf, **settings).render()


def to_rgb8(image: np.ndarray, background: Optional[Sequence[float]] = None) -> np.ndarray:
    """The pixels of the PNG ``tvr render -o x.png`` writes: the
    premultiplied ``(H, W, 4)`` image over ``background`` (default: the
    image's own, else black) as ``(H, W, 3)`` uint8."""
    if background is None:
        background = getattr(image, "background", (0.0, 0.0, 0.0))
    return _tvr.to_rgb8(np.asarray(image), tuple(float(b) for b in background))


def save_png(image: np.ndarray, path, background: Optional[Sequence[float]] = None) -> None:
    """Writes the image as ``tvr render -o`` does: a ``.png`` over
    ``background`` (default: the image's own, else black), or ``.npy``
    when the path says so. Errors (a missing folder) raise OSError."""
    if background is None:
        background = getattr(image, "background", (0.0, 0.0, 0.0))
    _tvr.save_image(np.asarray(image), path, tuple(float(b) for b in background))
