"""Terrain from files: grayscale height-map images, ``.npy`` arrays, and flat test seabeds.

A height map is a raster image of any size; each pixel becomes one vertex and the image is
stretched to the world's size (``size_x`` by ``size_y`` metres). The top row of the image is
the north edge. The pixel's gray value ``v`` (0..255) maps to height ``v * scale + offset``,
by default ``v * 0.2 - 48`` m as in DISCOVERY: 0 -> -48 m, 240 -> sea level, 255 -> +3 m.

Gray values: 8-bit gray images are read as they are; colour, palette and bilevel images are
converted with Pillow's ``convert("L")`` (ITU-R 601-2 luma, alpha ignored); 16-bit gray
images (``I;16``) keep their precision and are divided by 257, so 65535 is 255.0 and the same
mapping applies with finer steps; 32-bit float images (``F``) are taken as gray values.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from shoal.errors import TerrainError
from shoal.world.terrain.heightfield import MIN_VERTICES, Terrain

#: DISCOVERY's mapping from gray value to metres: ``v * SCALE + OFFSET``.
DEFAULT_SCALE = 0.2
DEFAULT_OFFSET = -48.0

_SIXTEEN_BIT = {"I;16", "I;16L", "I;16B", "I;16N", "I"}


def read_gray(path: str | Path) -> NDArray[np.float64]:
    """The gray values of an image file as ``(rows, columns)`` float64, in 0..255 units.

    Row 0 is the image's top row. Raises :class:`TerrainError` naming the file when it cannot
    be read or decoded.
    """
    path = Path(path)
    try:
        with Image.open(path) as image:
            image.load()
            mode = image.mode
            if mode in _SIXTEEN_BIT:
                values = np.asarray(image).astype(np.float64)
                if values.size and (values.min() < 0 or values.max() > 65535):
                    raise TerrainError(
                        f"{path}: {mode} image values {values.min():g}..{values.max():g} are "
                        "outside the 16-bit range 0..65535"
                    )
                return values / 257.0
            if mode == "F":
                return np.asarray(image).astype(np.float64)
            if mode != "L":
                image = image.convert("L")
            return np.asarray(image).astype(np.float64)
    except FileNotFoundError as err:
        raise TerrainError(f"{path}: height map file not found") from err
    except UnidentifiedImageError as err:
        raise TerrainError(f"{path}: not an image Pillow can read ({err})") from err
    except (OSError, ValueError) as err:
        raise TerrainError(f"{path}: cannot read height map ({err})") from err


def stretched(
    heights_north_up: NDArray[np.float64],
    size_x: float,
    size_y: float,
    *,
    origin: tuple[float, float] = (0.0, 0.0),
    source: str,
) -> Terrain:
    """A terrain from rows listed north first (as images are), stretched to ``size_x, size_y``."""
    heights = np.asarray(heights_north_up, dtype=np.float64)
    if heights.ndim != 2 or min(heights.shape) < MIN_VERTICES:
        raise TerrainError(
            f"{source}: a height map needs at least {MIN_VERTICES} x {MIN_VERTICES} pixels, "
            f"got {heights.shape[1] if heights.ndim == 2 else '?'} x "
            f"{heights.shape[0] if heights.ndim == 2 else '?'} (width x height)"
        )
    _check_size(size_x, size_y, source)
    rows, cols = heights.shape
    spacing = (float(size_x) / (cols - 1), float(size_y) / (rows - 1))
    return Terrain(heights[::-1], origin=origin, spacing=spacing, source=source)


def _check_size(size_x: float, size_y: float, source: str) -> None:
    for name, value in (("size_x", size_x), ("size_y", size_y)):
        if not (np.isfinite(value) and value > 0):
            raise TerrainError(f"{source}: {name} must be a positive number of metres, got {value}")


def load_heightmap(
    path: str | Path,
    size_x: float,
    size_y: float,
    scale: float = DEFAULT_SCALE,
    offset: float = DEFAULT_OFFSET,
    *,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """A user height map: an image of any size stretched to ``size_x`` by ``size_y`` metres.

    Height = gray value * ``scale`` + ``offset`` (default 0.2 and -48: 240 is sea level).
    """
    gray = read_gray(path)
    return stretched(gray * scale + offset, size_x, size_y, origin=origin, source=str(path))


def read_npy(path: str | Path) -> NDArray[np.float64]:
    """A 2-D numeric array from a ``.npy`` file (row 0 is the south edge), as float64."""
    path = Path(path)
    try:
        array = np.load(path, allow_pickle=False)
    except FileNotFoundError as err:
        raise TerrainError(f"{path}: terrain array file not found") from err
    except (OSError, ValueError, EOFError) as err:
        raise TerrainError(f"{path}: not a readable .npy array ({err})") from err
    if array.ndim != 2:
        raise TerrainError(f"{path}: expected a 2-D array (ny, nx), got shape {array.shape}")
    if not (np.issubdtype(array.dtype, np.number) or array.dtype == np.bool_):
        raise TerrainError(f"{path}: expected numbers, got dtype {array.dtype}")
    return array.astype(np.float64)


def load_npy(
    path: str | Path,
    *,
    size_x: float | None = None,
    size_y: float | None = None,
    spacing: tuple[float, float] | None = None,
    scale: float = 1.0,
    offset: float = 0.0,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Heights in metres from a ``.npy`` array ``(ny, nx)``; row 0 is the south edge.

    Give either the world's size (``size_x`` and ``size_y``) or the vertex ``spacing``; with
    neither the spacing is 1 m. Heights are ``value * scale + offset``.
    """
    array = read_npy(path) * scale + offset
    source = str(path)
    if spacing is not None and (size_x is not None or size_y is not None):
        raise TerrainError(f"{source}: give either the size or the spacing, not both")
    if min(array.shape) < MIN_VERTICES:
        # Let Terrain report the problem with the file's name.
        return Terrain(array, origin=origin, source=source)
    if size_x is not None or size_y is not None:
        if size_x is None or size_y is None:
            raise TerrainError(f"{source}: give both size_x and size_y")
        _check_size(size_x, size_y, source)
        ny, nx = array.shape
        spacing = (float(size_x) / (nx - 1), float(size_y) / (ny - 1))
    return Terrain(array, origin=origin, spacing=spacing or (1.0, 1.0), source=source)


def flat(
    depth: float = 30.0,
    size_x: float = 256.0,
    size_y: float = 256.0,
    *,
    resolution: int | tuple[int, int] = 2,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """A flat seabed ``depth`` metres below sea level (heights ``-depth``), for tests.

    ``resolution`` is the number of vertices per side (or ``(nx, ny)``); the default single
    cell is enough for a plane.
    """
    if not (np.isfinite(depth) and depth >= 0):
        raise TerrainError(
            f"flat terrain: depth is metres below sea level and must be >= 0, got {depth}"
        )
    nx, ny = (resolution, resolution) if isinstance(resolution, int) else resolution
    source = f"flat terrain at depth {depth:g} m"
    _check_size(size_x, size_y, source)
    if min(nx, ny) < MIN_VERTICES:
        raise TerrainError(f"{source}: resolution must be at least {MIN_VERTICES} per side")
    spacing = (float(size_x) / (nx - 1), float(size_y) / (ny - 1))
    return Terrain(np.full((ny, nx), -float(depth)), origin=origin, spacing=spacing, source=source)


def resample(terrain: Terrain, nx: int, ny: int) -> Terrain:
    """The same seabed on ``nx`` by ``ny`` vertices over the same extent (bilinear)."""
    if min(nx, ny) < MIN_VERTICES:
        raise TerrainError(
            f"{terrain.source}: resolution must be at least {MIN_VERTICES} per side, "
            f"got {nx} x {ny}"
        )
    x0, y0, x1, y1 = terrain.bounds
    gx, gy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    heights = terrain.height_at(np.stack([gx, gy], axis=-1))
    spacing = (terrain.size_x / (nx - 1), terrain.size_y / (ny - 1))
    return Terrain(heights, origin=terrain.origin, spacing=spacing, source=terrain.source)
