"""Diamond–square terrain: random terrain from four corners, and smoothed height maps.

:func:`diamond_square` refines a coarse grid of seed heights: each level halves the cell size,
first setting every cell's centre to the mean of its four corners plus noise (diamond step),
then every edge midpoint to the mean of its two corners and the two adjacent centres plus
noise (square step; on the grid's border, where one centre is missing, the mean of the two
corners, so that a plane without noise is reproduced exactly). Seed values are never
overwritten, so they stay exact at their vertices. Noise is uniform in ``[-a, a]`` with
amplitude ``a = noise * roughness ** level``
(level 0 is the coarsest), so **roughness is the amplitude decay factor per level** in [0, 1]:
0.5 halves the displacement with the cell size (Hurst exponent H = 1, smooth), 1.0 keeps it
constant (H = 0, very rough); in general ``roughness = 2 ** -H``. Larger is rougher.

Draws come only from the passed ``numpy.random.Generator``, level by level in a fixed order, so
a seed gives the same terrain every time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.errors import TerrainError
from shoal.world.terrain.heightfield import MIN_VERTICES, Terrain
from shoal.world.terrain.heightmap import (
    DEFAULT_OFFSET,
    DEFAULT_SCALE,
    read_gray,
    read_npy,
    stretched,
)

#: The most refinement levels accepted (a 2 x 2 seed grows to 4097 x 4097).
MAX_LEVELS = 12


def is_two_power_plus_one(n: int) -> bool:
    """True for 3, 5, 9, 17, 33, 65, 129, 257, ... (2^k + 1, k >= 1)."""
    m = int(n) - 1
    return m >= 2 and (m & (m - 1)) == 0


def _check_roughness(roughness: float, noise: float, levels: int) -> None:
    if not (np.isfinite(roughness) and 0.0 <= roughness <= 1.0):
        raise TerrainError(f"diamond-square: roughness must be in [0, 1], got {roughness}")
    if not (np.isfinite(noise) and noise >= 0.0):
        raise TerrainError(f"diamond-square: noise must be a finite amplitude >= 0, got {noise}")
    if not (0 <= levels <= MAX_LEVELS):
        raise TerrainError(f"diamond-square: levels must be in 0..{MAX_LEVELS}, got {levels}")


def diamond_square(
    seeds: ArrayLike,
    levels: int,
    noise: float,
    roughness: float,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """Refine ``seeds (m, n)`` by ``levels`` diamond–square levels -> ``((m-1)2^L+1, (n-1)2^L+1)``.

    The seed grid may be any size of at least 2 x 2; seed ``[r, c]`` lands on vertex
    ``[r * 2^L, c * 2^L]`` unchanged. ``noise`` is the displacement amplitude (metres) at the
    first level, multiplied by ``roughness`` at each further level.
    """
    seeds = np.asarray(seeds, dtype=np.float64)
    if seeds.ndim != 2 or min(seeds.shape) < MIN_VERTICES:
        raise TerrainError(f"diamond-square: seeds must be at least 2 x 2, got {seeds.shape}")
    _check_roughness(roughness, noise, levels)
    stride = 1 << levels
    rows = (seeds.shape[0] - 1) * stride + 1
    cols = (seeds.shape[1] - 1) * stride + 1
    grid = np.empty((rows, cols))
    grid[::stride, ::stride] = seeds
    amplitude = float(noise)
    step = stride
    while step > 1:
        half = step // 2
        corners = grid[::step, ::step]
        # Diamond: centres of the (R, C) cells.
        centres = 0.25 * (corners[:-1, :-1] + corners[:-1, 1:] + corners[1:, :-1] + corners[1:, 1:])
        centres += rng.uniform(-amplitude, amplitude, centres.shape)
        grid[half::step, half::step] = centres
        # Square, east-west edges: midpoints at corner rows between corner columns; inside,
        # the mean of the two corners and the two centres, on the border of the two corners.
        edges = 0.5 * (corners[:, :-1] + corners[:, 1:])
        edges[1:-1] = 0.5 * edges[1:-1] + 0.25 * (centres[:-1] + centres[1:])
        grid[::step, half::step] = edges + rng.uniform(-amplitude, amplitude, edges.shape)
        # Square, north-south edges: midpoints at corner columns between corner rows.
        edges = 0.5 * (corners[:-1, :] + corners[1:, :])
        edges[:, 1:-1] = 0.5 * edges[:, 1:-1] + 0.25 * (centres[:, :-1] + centres[:, 1:])
        grid[half::step, ::step] = edges + rng.uniform(-amplitude, amplitude, edges.shape)
        amplitude *= roughness
        step = half
    return grid


def random_terrain(
    n: int,
    size_x: float,
    size_y: float,
    roughness: float,
    rng: np.random.Generator,
    *,
    depth: float = 30.0,
    relief: float = 20.0,
    noise: float | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Random terrain of ``n x n`` vertices (``n = 2^k + 1``) from four random corners.

    The corners are uniform in ``-depth ± relief / 2`` metres; the first level's displacement
    amplitude is ``noise`` (default ``relief / 2``), decaying by ``roughness`` per level.
    """
    source = f"random terrain {n} x {n}"
    if not is_two_power_plus_one(n):
        raise TerrainError(f"{source}: n must be 2^k + 1 (3, 5, 9, ..., 257, ...), got {n}")
    if not (np.isfinite(depth) and np.isfinite(relief) and relief >= 0):
        raise TerrainError(f"{source}: depth must be finite and relief >= 0")
    half_relief = 0.5 * float(relief)
    corners = -float(depth) + rng.uniform(-half_relief, half_relief, (2, 2))
    levels = (n - 1).bit_length() - 1
    amplitude = half_relief if noise is None else float(noise)
    heights = diamond_square(corners, levels, amplitude, roughness, rng)
    return stretched(heights[::-1], size_x, size_y, origin=origin, source=source)


def smoothed_heightmap(
    path: str | Path,
    size_x: float,
    size_y: float,
    levels: int,
    noise: float,
    rng: np.random.Generator,
    *,
    roughness: float = 0.5,
    scale: float | None = None,
    offset: float | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """A height map of ``(2^a + 1) x (2^b + 1)`` pixels expanded by diamond–square.

    The map's heights (``value * scale + offset``: for an image as :func:`load_heightmap`,
    default 0.2 and -48; a ``.npy`` file holds metres, default 1 and 0, row 0 south as in
    :func:`load_npy`) seed the grid and
    stay exact at the original vertices; ``levels`` levels of diamond–square fill in
    ``2^levels - 1`` new vertices between each pair, with first-level noise amplitude ``noise``
    metres decaying by ``roughness``. The result is stretched to ``size_x`` by ``size_y``.
    """
    path = Path(path)
    if path.suffix.lower() == ".npy":
        values = read_npy(path)[::-1]
        scale = 1.0 if scale is None else scale
        offset = 0.0 if offset is None else offset
    else:
        values = read_gray(path)
        scale = DEFAULT_SCALE if scale is None else scale
        offset = DEFAULT_OFFSET if offset is None else offset
    rows, cols = values.shape
    if not (is_two_power_plus_one(cols) and is_two_power_plus_one(rows)):
        raise TerrainError(
            f"{path}: a smoothed height map must be 2^k + 1 pixels wide and high "
            f"(3, 5, 9, 17, 33, 65, 129, 257, ...), got {cols} x {rows} (width x height)"
        )
    try:
        heights = diamond_square(values * scale + offset, levels, noise, roughness, rng)
    except TerrainError as err:
        raise TerrainError(f"{path}: {err}") from err
    return stretched(heights, size_x, size_y, origin=origin, source=str(path))
