"""Compiled queries of the seabed's triangle mesh: slopes, heights and normals under points.

``Terrain.mesh_height_at`` and ``Terrain.normal_at`` (:mod:`shoal.world.terrain`) run here: the
collision phase asks them every step for the few bodies near the seabed, and for one or two
points the dozen small numpy calls of the same arithmetic cost several times one compiled pass
(figures in docs/terrain.md). The arithmetic is that of the numpy reference
(``tests/reference/heightfield.py``) operation for operation, so both give the same bits (the
tests compare them); a NaN coordinate gives NaN results instead of an index.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _slopes_at(cells, nx, ny, x0, y0, inv_dx, inv_dy, x, y):
    """Rises ``sx``, ``sy`` across the cell of the triangle under ``(x, y)``, and its height."""
    fx = (x - x0) * inv_dx
    fy = (y - y0) * inv_dy
    if fx != fx or fy != fy:
        return math.nan, math.nan, math.nan
    fx = 0.0 if fx < 0.0 else fx
    fy = 0.0 if fy < 0.0 else fy
    fx = nx - 1.0 if fx > nx - 1.0 else fx
    fy = ny - 1.0 if fy > ny - 1.0 else fy
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    tx = fx - i
    ty = fy - j
    k = j * nx + i
    h00, d10, d01, twist = cells[k, 0], cells[k, 1], cells[k, 2], cells[k, 3]
    if tx >= ty:  # south-east triangle (v00, v10, v11); else north-west (v00, v11, v01)
        sx, sy = d10, d01 + twist
    else:
        sx, sy = d10 + twist, d01
    return sx, sy, h00 + tx * sx + ty * sy


@numba.njit(cache=True, nogil=True)
def triangle_heights(cells, nx, ny, x0, y0, dx, dy, inv_dx, inv_dy, xy, height):
    """Height ``(K,)`` of the triangle under each point of ``xy (K, 2)``."""
    for p in range(xy.shape[0]):
        height[p] = _slopes_at(cells, nx, ny, x0, y0, inv_dx, inv_dy, xy[p, 0], xy[p, 1])[2]


@numba.njit(cache=True, nogil=True)
def triangle_normals(cells, nx, ny, x0, y0, dx, dy, inv_dx, inv_dy, xy, normal):
    """Unit upward normals ``(K, 3)`` of the triangles under ``xy (K, 2)``."""
    for p in range(xy.shape[0]):
        sx, sy, _ = _slopes_at(cells, nx, ny, x0, y0, inv_dx, inv_dy, xy[p, 0], xy[p, 1])
        gx = sx / dx
        gy = sy / dy
        norm = np.sqrt(gx * gx + gy * gy + 1.0)
        normal[p, 0] = -gx / norm
        normal[p, 1] = -gy / norm
        normal[p, 2] = 1.0 / norm
