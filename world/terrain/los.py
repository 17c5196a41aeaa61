"""Line of sight and first terrain hits along many segments at once, against the heightfield.

Every segment ``a -> b`` is sampled at ``n + 1`` points ``t = k / n`` (``k = 0..n``), where
``n = max(1, ceil(horizontal length / step))``, and a sample is *below the seabed* when its z is
strictly less than the bilinear height :meth:`Terrain.height_at` under it. A segment is
blocked when any sample is below the seabed (so an endpoint buried in the seabed blocks too),
or, with ``surface=True``, when any part of it is above sea level (z > 0: acoustic and optical
links do not leave the water). Segments with a non-finite endpoint are reported blocked (and
as ``nan`` by the hit functions).

These are the checked entry points of :mod:`shoal.world.terrain.geometry`, the one library
whose kernels the sensors and the router call too; its numpy definition, the tests'
reference, is ``tests/reference/terrain_los.py``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.world.terrain.geometry import _lines_clear, _segments_hit, tables
from shoal.world.terrain.heightfield import Terrain


def _as_points(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``(K, 3)`` float64, C order, writeable: the one array type the kernels are compiled for."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (K, 3), got {array.shape}")
    if not (array.flags.c_contiguous and array.flags.writeable):
        array = np.array(array, order="C")
    return array


def _pair_of_points(a: ArrayLike, b: ArrayLike, step: float) -> tuple[NDArray, NDArray]:
    a, b = _as_points("a", a), _as_points("b", b)
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of metres, got {step}")
    return a, b


def line_of_sight(
    terrain: Terrain, a: ArrayLike, b: ArrayLike, step: float = 1.0, surface: bool = True
) -> NDArray[np.bool_]:
    """For segments ``a (K, 3) -> b (K, 3)``: ``(K,)`` True where nothing blocks the line.

    Blocked by the seabed (a sample every ``step`` metres horizontally is below the bilinear
    height) or, with ``surface``, by leaving the water (an endpoint above z = 0).
    """
    a, b = _pair_of_points(a, b, step)
    t = tables(terrain)
    out = np.empty(a.shape[0], dtype=np.bool_)
    _lines_clear(t.cells, t.coarse, t.fine, t.geometry, a, b, float(step), bool(surface), out)
    return out


def segment_terrain_hit(
    terrain: Terrain, a: ArrayLike, b: ArrayLike, step: float = 1.0
) -> NDArray[np.float64]:
    """First fraction ``t`` in [0, 1] along each segment ``a -> b`` where it meets the seabed.

    ``(K,)``: ``inf`` where no sample is below the seabed, ``0`` where ``a`` is below it, else
    the crossing between the last sample above and the first below, refined on the bilinear
    height to within 1e-10 m (:func:`shoal.world.terrain.geometry.crossing`). ``nan`` for a
    non-finite endpoint. The sea surface is not an obstacle.
    """
    a, b = _pair_of_points(a, b, step)
    t = tables(terrain)
    out = np.empty(a.shape[0])
    _segments_hit(t.cells, t.coarse, t.fine, t.geometry, a, b, float(step), out)
    return out


def ray_terrain_distance(
    terrain: Terrain,
    origins: ArrayLike,
    dirs: ArrayLike,
    max_range: float | ArrayLike,
    step: float = 1.0,
) -> NDArray[np.float64]:
    """Distance (m) from ``origins (K, 3)`` along ``dirs (K, 3)`` to the seabed -> ``(K,)``.

    ``dirs`` need not be unit length (zero vectors are an error). ``inf`` where the seabed is
    not met within ``max_range`` (a scalar or ``(K,)``); ``0`` for an origin below the seabed.
    """
    origins = _as_points("origins", origins)
    dirs = _as_points("dirs", dirs)
    norm = np.linalg.norm(dirs, axis=1)
    if np.any(norm == 0.0):
        raise ValueError("dirs must be non-zero vectors")
    reach = np.broadcast_to(np.asarray(max_range, dtype=np.float64), norm.shape)
    if np.any(~(reach > 0)):
        raise ValueError("max_range must be positive")
    ends = origins + dirs * (reach / norm)[:, None]
    return segment_terrain_hit(terrain, origins, ends, step) * reach
