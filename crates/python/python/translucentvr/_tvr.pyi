"""Type stubs of translucentvr._tvr, the Rust extension (use the names
re-exported by ``translucentvr``)."""

from os import PathLike
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_Point = Tuple[float, float]

class Volume:
    """A voxel grid: stored values (x fastest), spacing, statistics and
    the normalisation range it renders with."""

    def __init__(
        self,
        array: np.ndarray,
        spacing: Tuple[float, float, float] = (1.0, 1.0, 1.0),
        axes: str = "zyx",
        range: Optional[Tuple[float, float]] = None,
    ) -> None:
        """From a 3-D array of uint8, int8, uint16, int16, uint32, int32,
        float32 or float64 in any memory order; ``axes`` names the array's
        axes ("zyx": numpy/scikit-image/SimpleITK, "xyz": nibabel);
        ``spacing`` is (x, y, z); ``range`` the normalisation range in
        stored units. Raises TypeError (not an array, a dtype we do not
        take) or ValueError (not 3-D, NaN or infinite values, bad spacing,
        axes or range)."""
    @property
    def shape(self) -> Tuple[int, int, int]:
        """(z, y, x), the shape of :attr:`array`."""
    @property
    def dims(self) -> Tuple[int, int, int]:
        """Voxels along x, y, z (``tvr info``'s dims)."""
    @property
    def dtype(self) -> np.dtype:
        """The stored type."""
    @property
    def orientation(self) -> Optional[str]:
        """Axis codes ("RAS", "LPS", ...) of the file read, as ``tvr info``
        prints them; None for an array or a file that declares nothing. A
        volume read from an oriented file renders with the file's default
        view (superior up, facing anterior), as ``tvr render`` does."""
    @property
    def spacing(self) -> Tuple[float, float, float]:
        """Spacing along x, y, z."""
    @property
    def min(self) -> float:
        """Smallest stored value."""
    @property
    def max(self) -> float:
        """Largest stored value."""
    @property
    def mean(self) -> float:
        """Mean stored value."""
    @property
    def range(self) -> Optional[Tuple[float, float]]:
        """The normalisation range given, or None (the default)."""
    @property
    def path(self) -> str:
        """The file it was read from, or "numpy array"."""
    @property
    def array(self) -> np.ndarray:
        """The stored values: a read-only view, shape (z, y, x), C order."""
    def histogram(self, bins: int = 256) -> npt.NDArray[np.uint64]:
        """Counts of the stored values over [min, max] in ``bins`` bins."""

def read(path: _Path) -> Volume:
    """Reads any volume file ``tvr info`` reads (.volume, .nrrd, .nhdr,
    .mhd, .mha, .vti, .nii, .nii.gz, name_WxHxD_type.raw, synthetic:WxHxD).
    Raises FileNotFoundError/OSError or ValueError with ``tvr``'s message."""

class TransferFunction:
    """Four piecewise-linear curves (red, green, blue, alpha)."""

    def __init__(
        self,
        red: Sequence[_Point],
        green: Sequence[_Point],
        blue: Sequence[_Point],
        alpha: Sequence[_Point],
    ) -> None:
        """Each curve: ``(x, y)`` points, x strictly increasing, both in
        [0, 1]. Raises ValueError naming the curve and the point."""
    @staticmethod
    def read(source: Union[_Path, Sequence[_Path]]) -> "TransferFunction":
        """The curves of a seed config or TOML scene, or of four .curve files."""
    @staticmethod
    def auto(volume: Volume) -> "TransferFunction":
        """The automatic curves ``tvr render`` gives a bare volume."""
    def save(self, prefix: _Path) -> List[str]:
        """Writes {prefix}Red.curve, …Green, …Blue, …Alpha; returns the paths."""
    @property
    def red(self) -> List[_Point]:
        """The red curve's points."""
    @property
    def green(self) -> List[_Point]:
        """The green curve's points."""
    @property
    def blue(self) -> List[_Point]:
        """The blue curve's points."""
    @property
    def alpha(self) -> List[_Point]:
        """The alpha curve's points."""
    def __call__(self, d: float) -> Tuple[float, float, float, float]:
        """(r, g, b, a) at density ``d``."""

class Scene:
    """A seed config, TOML scene or bare volume file, as ``tvr render`` reads it."""

    @staticmethod
    def read(path: _Path) -> "Scene":
        """Reads the scene file (the volume is read when it renders)."""
    @property
    def path(self) -> str:
        """The scene file."""
    @property
    def volume(self) -> str:
        """The volume file it names."""
    @property
    def settings(self) -> dict:
        """Its settings as ``render``'s keywords (None: the default)."""

class Renderer:
    """A volume prepared once for many frames."""

    keywords: Tuple[List[str], List[str]]
    def __init__(
        self, source: Union[Volume, Scene], tf: Optional[TransferFunction] = None, **settings: Any
    ) -> None:
        """Prepares ``source`` with ``tf`` (None: the scene's or automatic
        curves) and ``settings`` (``render``'s keywords)."""
    def render(self, **settings: Any) -> npt.NDArray[np.float32]:
        """One frame, (H, W, 4) float32 premultiplied RGBA, row 0 the top."""
    @property
    def backend(self) -> str:
        """"cpu" or "gpu: <adapter> (<type>)"."""
    @property
    def note(self) -> Optional[str]:
        """Why this backend, when auto chose."""
    @property
    def settings(self) -> dict:
        """The settings frames start from."""
    @property
    def dims(self) -> Tuple[int, int, int]:
        """Voxels along x, y, z."""
    @property
    def last_stats(self) -> Optional[dict]:
        """pass1_ms, pass2_ms, pass3_ms, frame_ms and samples of the last frame."""

def to_rgb8(
    image: np.ndarray, background: Tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> npt.NDArray[np.uint8]:
    """The PNG's pixels: (H, W, 3) uint8 over ``background``."""

def png_bytes(image: np.ndarray, background: Tuple[float, float, float] = (0.0, 0.0, 0.0)) -> bytes:
    """The PNG file's bytes."""

def save_image(
    image: np.ndarray, path: _Path, background: Tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> None:
    """Writes .png or .npy by the extension, as ``tvr render -o``."""
