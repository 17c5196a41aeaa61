"""Narrowing with the heightfield: which swept spheres can possibly reach the seabed.

A sphere swept from ``p0`` to ``p1`` can touch the seabed mesh only if its lowest point,
``min(z0, z1) - r``, is at or below the highest vertex of the grid cells its horizontal
footprint covers. Three vectorised tests, each a superset of the next:

1. against the terrain's highest vertex (agents high in the water column stop here);
2. against the 2 x 2 block of cells from the footprint's south-west corner, for footprints at
   most one cell wide (an ordinary step);
3. otherwise (fast or large spheres), an O(1) range-maximum query in a 2-D sparse table of
   per-cell maxima (level k: max over 2^k x 2^k blocks), so steep slopes and long sweeps are
   exact too.

The result is conservative: it never misses a sphere that overlaps the mesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from shoal.world.physics.kernel import kernel_array

if TYPE_CHECKING:
    from shoal.world.terrain import Terrain


def range_max_table(heights: np.ndarray) -> np.ndarray:
    """Sparse table ``(K, ny-1, nx-1)``: level k holds the max over 2^k x 2^k blocks of cells."""
    cell = np.maximum(
        np.maximum(heights[:-1, :-1], heights[:-1, 1:]),
        np.maximum(heights[1:, :-1], heights[1:, 1:]),
    )
    rows, cols = cell.shape
    levels = [cell]
    size = 1
    while size < max(rows, cols):
        prev = levels[-1]
        jj = np.minimum(np.arange(rows) + size, rows - 1)
        ii = np.minimum(np.arange(cols) + size, cols - 1)
        nxt = np.maximum(np.maximum(prev, prev[:, ii]), np.maximum(prev[jj, :], prev[jj][:, ii]))
        levels.append(nxt)
        size *= 2
    return np.ascontiguousarray(np.stack(levels))


@dataclass(frozen=True, eq=False)
class SeabedNarrowing:
    """The heightfield's per-cell maxima as a sparse table, and the narrowing queries."""

    terrain: Terrain
    range_max: np.ndarray  # (K, ny-1, nx-1)
    top: float  # the highest vertex, plus a hair
    cell_size: float  # the smaller grid spacing
    inv_spacing: tuple[float, float]

    @classmethod
    def build(cls, terrain: Terrain) -> SeabedNarrowing:
        dx, dy = terrain.spacing
        return cls(
            terrain=terrain,
            range_max=range_max_table(np.asarray(terrain.heights)),
            top=float(terrain.max_height) + 1e-9,
            cell_size=float(min(dx, dy)),
            inv_spacing=(1.0 / dx, 1.0 / dy),
        )

    def candidates(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: spheres whose sweep from ``p0`` to ``p1`` may reach the seabed.

        Tests 1 and 2 in one compiled pass (:func:`_near_cells`: for a few bodies the numpy
        calls of the same arithmetic, ``tests/reference/narrowing.py``, which the tests compare
        it with, cost several times more), test 3 in numpy for the few wide footprints.
        """
        t = self.terrain
        ny, nx = t.shape
        n = p0.shape[0]
        near = np.empty(n, dtype=np.bool_)
        wide = np.empty(n, dtype=np.bool_)
        if _near_cells(kernel_array(p0), kernel_array(p1), kernel_array(radius), self.top,
                       self.range_max[min(1, self.range_max.shape[0] - 1)], t.origin[0],
                       t.origin[1], self.inv_spacing[0], self.inv_spacing[1], nx, ny,
                       self.cell_size, near, wide):
            k = np.flatnonzero(wide)
            top = self.footprint_max(p0[k], p1[k], radius[k])
            near[k] = np.minimum(p0[k, 2], p1[k, 2]) - radius[k] <= top + 1e-9
        return near

    def neighbourhood_max(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Highest vertex of the 2 x 2 cells from the footprint's south-west corner.

        A footprint at most one cell wide lies within those cells; wider ones get NaN (the
        caller then asks :meth:`footprint_max`).
        """
        terrain = self.terrain
        x = np.minimum(p0[:, 0], p1[:, 0]) - radius
        y = np.minimum(p0[:, 1], p1[:, 1]) - radius
        ny, nx = terrain.shape
        inv_dx, inv_dy = self.inv_spacing
        i = np.minimum(np.maximum(((x - terrain.origin[0]) * inv_dx).astype(np.intp), 0), nx - 2)
        j = np.minimum(np.maximum(((y - terrain.origin[1]) * inv_dy).astype(np.intp), 0), ny - 2)
        top = self.range_max[min(1, self.range_max.shape[0] - 1), j, i]
        extent = np.abs(p1[:, :2] - p0[:, :2]).max(axis=1) + 2.0 * radius
        top[extent > self.cell_size] = np.nan
        return top

    def footprint_max(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Highest vertex ``(K,)`` of the cells under each swept sphere's horizontal footprint."""
        terrain = self.terrain
        (x0, y0), (dx, dy) = terrain.origin, terrain.spacing
        ny, nx = terrain.shape
        lo = np.minimum(p0[:, :2], p1[:, :2]) - radius[:, None]
        hi = np.maximum(p0[:, :2], p1[:, :2]) + radius[:, None]
        scale = np.array([1.0 / dx, 1.0 / dy])
        origin = np.array([x0, y0])
        top_cell = np.array([nx - 2, ny - 2])
        c0 = np.minimum(np.maximum(((lo - origin) * scale).astype(np.intp), 0), top_cell)
        c1 = np.minimum(np.maximum(((hi - origin) * scale).astype(np.intp), 0), top_cell)
        i0, j0 = c0[:, 0], c0[:, 1]
        i1, j1 = c1[:, 0], c1[:, 1]
        width = (c1 - c0).max(axis=1)  # cells covered minus one
        level = np.zeros_like(width)
        wide = width > 0
        if wide.any():
            level[wide] = np.ceil(np.log2(width[wide] + 1.0)).astype(np.intp) - 1
        np.minimum(level, self.range_max.shape[0] - 1, out=level)
        span = np.left_shift(1, level) - 1
        ia = np.maximum(i1 - span, i0)
        ja = np.maximum(j1 - span, j0)
        table = self.range_max
        return np.maximum(
            np.maximum(table[level, j0, i0], table[level, j0, ia]),
            np.maximum(table[level, ja, i0], table[level, ja, ia]),
        )


@numba.njit(cache=True, nogil=True, inline="always")
def _nan_min(a, b):
    """``np.minimum`` of two floats: NaN if either is."""
    if a != a or b != b:
        return math.nan
    return a if a < b else b


@numba.njit(cache=True, nogil=True)
def _near_cells(p0, p1, radius, top, block, x0, y0, inv_dx, inv_dy, nx, ny, cell_size, near,
                wide):
    """Tests 1 and 2 of the module text for every sweep; returns how many need test 3.

    ``near[k]``: sphere ``k`` may reach the seabed (decided unless ``wide[k]``); ``wide[k]``:
    near the top and its footprint is wider than a cell, so the caller decides it with
    :meth:`SeabedNarrowing.footprint_max`. ``block`` is level 1 of the sparse table (2 x 2
    cells). The arithmetic is that of the numpy reference, ``tests/reference/narrowing.py``.
    """
    count = 0
    for k in range(p0.shape[0]):
        r = radius[k]
        low = _nan_min(p0[k, 2], p1[k, 2]) - r
        wide[k] = False
        near[k] = low <= top
        if not near[k]:
            continue
        extent = max(abs(p1[k, 0] - p0[k, 0]), abs(p1[k, 1] - p0[k, 1])) + 2.0 * r
        if extent > cell_size:  # wider than a cell: the full footprint query
            wide[k] = True
            count += 1
            continue
        fx = (_nan_min(p0[k, 0], p1[k, 0]) - r - x0) * inv_dx
        fy = (_nan_min(p0[k, 1], p1[k, 1]) - r - y0) * inv_dy
        i = min(max(int(fx), 0), nx - 2) if fx == fx else 0
        j = min(max(int(fy), 0), ny - 2) if fy == fy else 0
        near[k] = low <= block[j, i] + 1e-9
    return count
