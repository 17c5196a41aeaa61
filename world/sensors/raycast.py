"""Vectorised ray and segment queries against the terrain, with conservative height bounds.

The seabed under any stretch of a ray is never higher than the highest vertex of the grid
cells it crosses. :func:`block_max` keeps, per block of ``b x b`` cells, the highest vertex of
that block and of its eight neighbours, so one lookup bounds the terrain within ``b`` cells of a
point. That lets sonar rays start their march where they first drop below the local maximum
(most beams never do), so only the few samples near the seabed are evaluated.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

REFINE_ITERATIONS = 10
"""Bisection steps after the march brackets a crossing (then one secant step)."""


@lru_cache(maxsize=8)
def block_max(terrain: Any, block: int) -> np.ndarray:
    """``(nby, nbx)``: highest vertex over each block of ``block`` cells and its 8 neighbours."""
    h = terrain.heights
    ny, nx = h.shape
    nby = -(-(ny - 1) // block)
    nbx = -(-(nx - 1) // block)
    pad = np.full((nby * block + 1, nbx * block + 1), -np.inf)
    pad[:ny, :nx] = h
    # a block spans vertices [k*block, (k+1)*block] inclusive (its cells' corners)
    core = pad[:-1, :-1].reshape(nby, block, nbx, block).max(axis=(1, 3))
    edge_x = pad[:-1, block::block].reshape(nby, block, nbx).max(axis=1)
    edge_y = pad[block::block, :-1].reshape(nby, nbx, block).max(axis=2)
    corner = pad[block::block, block::block]
    own = np.maximum(np.maximum(core, corner), np.maximum(edge_x, edge_y))
    grown = np.pad(own, 1, constant_values=-np.inf)
    out = own.copy()
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            np.maximum(out, grown[dy:dy + nby, dx:dx + nbx], out=out)
    out.setflags(write=False)
    return out


def _block_index(terrain: Any, xy: np.ndarray, block: int, bmax: np.ndarray) -> np.ndarray:
    fx, fy = terrain.cell_coords(xy)
    bi = np.minimum((fx // block).astype(np.intp), bmax.shape[1] - 1)
    bj = np.minimum((fy // block).astype(np.intp), bmax.shape[0] - 1)
    return bmax[bj, bi]


def local_max(terrain: Any, xy: np.ndarray, reach: float) -> np.ndarray:
    """An upper bound of the seabed within ``reach`` metres (per axis) of each point ``(K, 2)``."""
    cells = max(1, int(np.ceil(reach / min(terrain.spacing))))
    return _block_index(terrain, xy, cells, block_max(terrain, cells))


def ray_terrain_range(
    terrain: Any, origin: np.ndarray, direction: np.ndarray, max_range: float, step: float
) -> np.ndarray:
    """Distance ``(R,)`` along unit rays to the first seabed crossing, ``inf`` if none in range.

    ``origin (R, 3)``, ``direction (R, 3)`` unit. A ray starting under the seabed reads 0. The
    march samples every ``step`` metres inside the part of the ray below the local maximum of
    the terrain, then bisects the bracketing interval.
    """
    result = np.full(origin.shape[0], np.inf)
    if origin.shape[0] == 0:
        return result
    top = local_max(terrain, origin[:, :2], max_range)
    oz, dz = origin[:, 2], direction[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_down = np.where(dz < 0, (oz - top) / -dz, np.where(oz > top, np.inf, 0.0))
        t_up = np.where(dz > 0, (top - oz) / dz, np.inf)
    t0 = np.clip(t_down, 0.0, None)
    t1 = np.minimum(t_up, max_range)
    live = np.flatnonzero(t0 <= t1)
    if live.size == 0:
        return result
    o, d = origin[live], direction[live]
    t0, t1 = t0[live], t1[live]
    span = t1 - t0
    n = int(np.ceil(span.max() / step)) + 1
    ts = t0[:, None] + step * np.arange(n)[None, :]
    np.minimum(ts, t1[:, None], out=ts)  # samples past the end repeat the end point
    pts = o[:, None, :] + d[:, None, :] * ts[..., None]
    below = pts[..., 2] <= terrain.height_at(pts[..., :2])
    hit = below.any(axis=1)
    rows = np.flatnonzero(hit)
    if rows.size == 0:
        return result
    first = below[rows].argmax(axis=1)
    t_hi = ts[rows, first]
    t_lo = np.where(first > 0, ts[rows, np.maximum(first - 1, 0)], t_hi)
    o, d = o[rows], d[rows]

    def gap(t: np.ndarray) -> np.ndarray:
        p = o + d * t[:, None]
        return p[:, 2] - terrain.height_at(p[:, :2])

    for _ in range(REFINE_ITERATIONS):
        mid = 0.5 * (t_lo + t_hi)
        under = gap(mid) <= 0.0
        t_hi = np.where(under, mid, t_hi)
        t_lo = np.where(under, t_lo, mid)
    # a last secant step between the brackets: exact where the seabed is locally planar
    g_lo, g_hi = gap(t_lo), gap(t_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_sec = t_lo + (t_hi - t_lo) * g_lo / (g_lo - g_hi)
    t_hi = np.where((g_lo > 0.0) & (g_hi <= 0.0), np.clip(t_sec, t_lo, t_hi), t_hi)
    result[live[rows]] = t_hi
    return result
