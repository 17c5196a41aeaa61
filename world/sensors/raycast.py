"""Vectorised segment queries against the terrain by hierarchical height bounds.

The seabed under any stretch of a segment is never higher than the highest vertex, nor lower
than the lowest vertex, of the grid cells it crosses. :func:`block_bounds` keeps, per block of
``b x b`` cells, the highest and lowest vertex of that block and its eight neighbours, so one
lookup bounds the terrain under a piece no longer than a block around its midpoint.

Segments are cut into pieces at a coarse level (blocks of 32 cells), and every piece is
*clear* (entirely above the bound: nothing to do), *buried* (entirely below the lowest terrain
around it: the segment is blocked there) or *ambiguous*; only ambiguous pieces are cut again at
the next level (8 cells, then 2), and only the ambiguous pieces of the finest level are sampled
every ``step`` metres against the bilinear height. A sample is below the seabed when its z is
strictly less than the height (line of sight) or at most the height (sonar). Both queries run
over all segments at once, with no Python loop over segments.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

LEVELS: tuple[int, ...] = (32, 8, 2)
"""Block sizes in cells, coarse to fine."""
REFINE_ITERATIONS = 4
"""Bisection steps after a crossing is bracketed (then one secant step)."""


@lru_cache(maxsize=16)
def block_bounds(terrain: Any, block: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Flat ``(nby * nbx,)`` highest and lowest vertex over each block and its 8 neighbours."""
    h = terrain.heights
    ny, nx = h.shape
    nby, nbx = -(-(ny - 1) // block), -(-(nx - 1) // block)
    out = []
    for reduce, fill in ((np.maximum, -np.inf), (np.minimum, np.inf)):
        pad = np.full((nby * block + 1, nbx * block + 1), fill)
        pad[:ny, :nx] = h
        # a block's cells have their corners at vertices [k * block, (k + 1) * block]
        own = reduce.reduce(reduce.reduce(
            pad[:-1, :-1].reshape(nby, block, nbx, block), axis=3), axis=1)
        own = reduce(own, reduce.reduce(pad[:-1, block::block].reshape(nby, block, nbx), 1))
        own = reduce(own, reduce.reduce(pad[block::block, :-1].reshape(nby, nbx, block), 2))
        own = reduce(own, pad[block::block, block::block])
        grown = np.pad(own, 1, constant_values=fill)
        result = own.copy()
        for dy in range(3):
            for dx in range(3):
                reduce(result, grown[dy:dy + nby, dx:dx + nbx], out=result)
        result = result.ravel()
        result.setflags(write=False)
        out.append(result)
    return out[0], out[1], nbx


class _Pieces:
    """Pieces ``[t0, t1]`` (fractions) of segments ``seg``, ordered by segment then t."""

    def __init__(self, seg: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> None:
        self.seg, self.t0, self.t1 = seg, t0, t1

    def split(self, length: np.ndarray, limit: float) -> _Pieces:
        """Cut each piece into equal parts no longer than ``limit`` metres."""
        span = self.t1 - self.t0
        count = np.maximum(1, np.ceil(span * length[self.seg] / limit)).astype(np.intp)
        owner = np.repeat(np.arange(count.size), count)
        local = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
        frac = span[owner] / count[owner]
        t0 = self.t0[owner] + local * frac
        return _Pieces(self.seg[owner], t0, t0 + frac)

    def take(self, keep: np.ndarray) -> _Pieces:
        return _Pieces(self.seg[keep], self.t0[keep], self.t1[keep])


class _Grid:
    """Segments in grid units: start ``(gx, gy)``, run ``(rx, ry)``, z start and rise."""

    def __init__(self, terrain: Any, a: np.ndarray, d: np.ndarray) -> None:
        (x0, y0), (sx, sy) = terrain.origin, terrain.spacing
        self.gx = (a[:, 0] - x0) / sx
        self.gy = (a[:, 1] - y0) / sy
        self.rx = d[:, 0] / sx
        self.ry = d[:, 1] / sy
        self.az = np.ascontiguousarray(a[:, 2])
        self.dz = np.ascontiguousarray(d[:, 2])
        ny, nx = terrain.shape
        self.fmax_x, self.fmax_y = nx - 1.0, ny - 1.0

    def cells(self, seg: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fx = self.gx[seg] + self.rx[seg] * t
        fy = self.gy[seg] + self.ry[seg] * t
        np.clip(fx, 0.0, self.fmax_x, out=fx)
        np.clip(fy, 0.0, self.fmax_y, out=fy)
        return fx, fy


def _classify(terrain: Any, g: _Grid, p: _Pieces, block: int) -> tuple[np.ndarray, np.ndarray]:
    """``(clear, buried)`` per piece from the bounds of ``block``-cell blocks."""
    high, low, nbx = block_bounds(terrain, block)
    nby = high.size // nbx
    s = p.seg
    fx, fy = g.cells(s, 0.5 * (p.t0 + p.t1))
    fx *= 1.0 / block
    fy *= 1.0 / block
    k = np.minimum(fy.astype(np.intp), nby - 1) * nbx + np.minimum(fx.astype(np.intp), nbx - 1)
    az, dz = g.az[s], g.dz[s]
    z0 = az + dz * p.t0
    z1 = az + dz * p.t1
    return np.minimum(z0, z1) > high[k], np.maximum(z0, z1) < low[k]


def _ambiguous(terrain: Any, a: np.ndarray, b: np.ndarray, first_only: bool
               ) -> tuple[_Pieces, np.ndarray, np.ndarray, _Grid]:
    """Finest ambiguous pieces, per segment the first buried fraction (or inf), lengths."""
    d = b - a
    length = np.linalg.norm(d, axis=1)
    g = _Grid(terrain, a, d)
    n = a.shape[0]
    buried_at = np.full(n, np.inf)
    pieces = _Pieces(np.arange(n), np.zeros(n), np.ones(n))
    spacing = min(terrain.spacing)
    for block in LEVELS:
        pieces = pieces.split(length, block * spacing)
        clear, buried = _classify(terrain, g, pieces, block)
        if buried.any():
            np.minimum.at(buried_at, pieces.seg[buried], pieces.t0[buried])
        keep = ~clear & ~buried & (pieces.t0 < buried_at[pieces.seg] if first_only
                                   else ~np.isfinite(buried_at[pieces.seg]))
        pieces = pieces.take(np.flatnonzero(keep))
    return pieces, buried_at, length, g


def _samples(terrain: Any, g: _Grid, p: _Pieces, length: np.ndarray,
             step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples every ``step`` m over pieces: ``(segment, t, clearance z - height)``."""
    count = np.ceil((p.t1 - p.t0) * length[p.seg] / step).astype(np.intp) + 1
    owner = np.repeat(np.arange(count.size), count)
    local = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
    t = p.t0[owner] + (p.t1 - p.t0)[owner] * local / (count[owner] - 1).clip(1)
    seg = p.seg[owner]
    fx, fy = g.cells(seg, t)
    return seg, t, g.az[seg] + g.dz[seg] * t - terrain.bilinear_cells(fx, fy)


def line_of_sight(terrain: Any, a: np.ndarray, b: np.ndarray, step: float,
                  surface: bool = True) -> np.ndarray:
    """``(K,)`` True where the segment ``a (K, 3)`` to ``b (K, 3)`` is not blocked.

    Blocked by the seabed, or with ``surface`` by an endpoint above the sea (z > 0).
    """
    visible = np.ones(a.shape[0], dtype=bool)
    if surface:
        visible &= (a[:, 2] <= 0.0) & (b[:, 2] <= 0.0)
    todo = np.flatnonzero(visible & (np.minimum(a[:, 2], b[:, 2]) <= terrain.max_height))
    if todo.size == 0:
        return visible
    a_t, b_t = a[todo], b[todo]
    pieces, buried_at, length, g = _ambiguous(terrain, a_t, b_t, first_only=False)
    blocked = np.isfinite(buried_at)
    if pieces.seg.size:
        seg, _, clearance = _samples(terrain, g, pieces, length, step)
        blocked[seg[clearance < 0.0]] = True
    visible[todo[blocked]] = False
    return visible


def ray_terrain_range(terrain: Any, origin: np.ndarray, direction: np.ndarray,
                      max_range: float, step: float) -> np.ndarray:
    """Distance ``(R,)`` along unit rays to the first seabed crossing, ``inf`` if none in range.

    ``origin (R, 3)``, ``direction (R, 3)``. A ray starting in the seabed reads 0.
    """
    result = np.full(origin.shape[0], np.inf)
    end = origin + direction * max_range
    todo = np.flatnonzero(np.minimum(origin[:, 2], end[:, 2]) <= terrain.max_height)
    if todo.size == 0:
        return result
    a, b = origin[todo], end[todo]
    pieces, buried_at, length, g = _ambiguous(terrain, a, b, first_only=True)
    hit_t = np.where(buried_at == 0.0, 0.0, np.inf)
    if pieces.seg.size:
        seg, t, clearance = _samples(terrain, g, pieces, length, step)
        below = np.flatnonzero(clearance <= 0.0)
        if below.size:
            # samples are ordered by segment then t: the first below sample of each segment
            first = below[np.r_[True, seg[below][1:] != seg[below][:-1]]]
            rays = seg[first]
            prev = np.maximum(first - 1, 0)
            same = (prev < first) & (seg[prev] == rays) & (clearance[prev] > 0.0)
            t_hi = t[first]
            t_lo = np.where(same, t[prev], t_hi)
            hit_t[rays] = _refine(terrain, g, rays, t_lo, t_hi)
    # continuity puts the crossing before a buried piece; this only catches rounding edge cases
    hit_t = np.minimum(hit_t, buried_at)
    result[todo] = hit_t * max_range
    return result


def _refine(terrain: Any, g: _Grid, rays: np.ndarray, t_lo: np.ndarray,
            t_hi: np.ndarray) -> np.ndarray:
    """Crossing in ``[t_lo, t_hi]`` (above at lo, at or below at hi) by bisection + secant."""

    def gap(t: np.ndarray) -> np.ndarray:
        fx, fy = g.cells(rays, t)
        return g.az[rays] + g.dz[rays] * t - terrain.bilinear_cells(fx, fy)

    for _ in range(REFINE_ITERATIONS):
        mid = 0.5 * (t_lo + t_hi)
        under = gap(mid) <= 0.0
        t_hi = np.where(under, mid, t_hi)
        t_lo = np.where(under, t_lo, mid)
    g_lo, g_hi = gap(t_lo), gap(t_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_sec = t_lo + (t_hi - t_lo) * g_lo / (g_lo - g_hi)
    return np.where((g_lo > 0.0) & (g_hi <= 0.0), np.clip(t_sec, t_lo, t_hi), t_hi)
