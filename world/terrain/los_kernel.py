"""Compiled (numba) kernels for :mod:`shoal.world.terrain.los`: the same rule, segment by segment.

The rule is that of the module: segment ``s`` is sampled at ``t = j / n[s]``, ``j = 0..n[s]``,
and the answer is the first ``j`` whose point is strictly below the bilinear seabed (``-1``
where none is). Walking each segment in order, pieces whose lower end clears the highest vertex
under their bounding box (:class:`~shoal.world.terrain.bounds.SeabedBound`) are skipped without
sampling: first the whole segment, then pieces of ``COARSE`` blocks, then pieces of one block.
Pieces are ranges of sample indices (integers), so every sample is either bounded or
evaluated, never lost to rounding; the first sample found below is the first of the segment.
Compiled code has no per-call numpy overhead, which matters for the sensors' few rays a tick.
Hits are refined by bisection between the last sample above and the first below.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray
from shoal.world.terrain.bounds import seabed_bound
from shoal.world.terrain.heightfield import Terrain

#: Blocks per first-level piece.
COARSE = 4
#: Halvings of the bracket around a hit (2^-40 of a sample step), then interpolation.
BISECTIONS = 40


@numba.njit(cache=True, nogil=True, inline="always")
def _height(cells, nx, ny, fx, fy):
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    i = int(fx)
    j = int(fy)
    tx = fx - i
    ty = fy - j
    k = j * nx + i
    return cells[k, 0] + tx * (cells[k, 1] + ty * cells[k, 3]) + ty * cells[k, 2]


@numba.njit(cache=True, nogil=True)
def _clear(fx, fy, rx, ry, za, dz, n, ja, jb, nx, ny, block, table, levels_x, nbx, nby, log2):
    """True when samples ``ja..jb`` of the segment are certainly not below the seabed."""
    ta = ja / n
    tb = jb / n
    xa = min(max(fx + ta * rx, 0.0), nx - 1.0)
    xb = min(max(fx + tb * rx, 0.0), nx - 1.0)
    ya = min(max(fy + ta * ry, 0.0), ny - 1.0)
    yb = min(max(fy + tb * ry, 0.0), ny - 1.0)
    bi0 = int(min(min(xa, xb), nx - 2.0)) // block
    bi1 = int(min(max(xa, xb), nx - 2.0)) // block
    bj0 = int(min(min(ya, yb), ny - 2.0)) // block
    bj1 = int(min(max(ya, yb), ny - 2.0)) // block
    kx = log2[bi1 - bi0 + 1]
    ky = log2[bj1 - bj0 + 1]
    plane = (ky * levels_x + kx) * (nby * nbx)
    lo_row = plane + bj0 * nbx
    hi_row = plane + (bj1 - (1 << ky) + 1) * nbx
    bi_hi = bi1 - (1 << kx) + 1
    high = max(
        max(table[lo_row + bi0], table[lo_row + bi_hi]),
        max(table[hi_row + bi0], table[hi_row + bi_hi]),
    )
    return za + min(ta * dz, tb * dz) >= high


@numba.njit(cache=True, nogil=True)
def _first(x0, y0, rx, ry, z0, rz, ns, cells, nx, ny, block, table, levels_x, nbx, nby, log2):
    """The first sample index below the seabed of one segment (grid units), or -1."""
    if _clear(x0, y0, rx, ry, z0, rz, ns, 0, ns, nx, ny, block, table, levels_x, nbx, nby, log2):
        return -1
    blocks = max(abs(rx), abs(ry)) / block  # the segment's length in blocks
    m = max(1, min(ns, int(math.ceil(blocks / COARSE))))
    for k in range(m):
        ja = (k * ns) // m
        jb = ((k + 1) * ns) // m
        if _clear(x0, y0, rx, ry, z0, rz, ns, ja, jb, nx, ny, block, table, levels_x, nbx, nby,
                  log2):  # fmt: skip
            continue
        m2 = max(1, min(jb - ja, int(math.ceil(blocks * (jb - ja) / ns))))
        for q in range(m2):
            qa = ja + (q * (jb - ja)) // m2
            qb = ja + ((q + 1) * (jb - ja)) // m2
            if _clear(x0, y0, rx, ry, z0, rz, ns, qa, qb, nx, ny, block, table, levels_x, nbx,
                      nby, log2):  # fmt: skip
                continue
            for j in range(qa, qb + 1):
                t = j / ns
                if z0 + t * rz < _height(cells, nx, ny, x0 + t * rx, y0 + t * ry):
                    return j
    return -1


@numba.njit(cache=True, nogil=True)
def _crossing(x0, y0, rx, ry, z0, rz, ns, j, cells, nx, ny):
    """Where one segment crosses the seabed between samples ``j - 1`` (above) and ``j``.

    ``BISECTIONS`` halvings of the bracket, then linear interpolation in the last one.
    """
    lo = (j - 1) / ns
    hi = j / ns
    c_lo = z0 + lo * rz - _height(cells, nx, ny, x0 + lo * rx, y0 + lo * ry)
    c_hi = z0 + hi * rz - _height(cells, nx, ny, x0 + hi * rx, y0 + hi * ry)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        c = z0 + mid * rz - _height(cells, nx, ny, x0 + mid * rx, y0 + mid * ry)
        if c < 0.0:
            hi, c_hi = mid, c
        else:
            lo, c_lo = mid, c
    share = c_lo / (c_lo - c_hi) if c_lo - c_hi > 0.0 else 0.0
    return lo + (hi - lo) * min(max(share, 0.0), 1.0)


@numba.njit(cache=True, nogil=True)
def segments(a, b, step, grid, top, cells, nx, ny, block, table, levels_x, nbx, nby, log2,
             want_hit, out):  # fmt: skip
    """First hit fraction (``want_hit``) or first sample below the seabed, per segment.

    ``out[p]`` for segment ``a[p] -> b[p]``: ``inf`` / -1 where no sample is below the seabed,
    ``nan`` / -2 for a non-finite endpoint. ``grid = (x0, y0, dx, dy)`` of the terrain; ``top``
    its highest vertex.
    """
    x_0, y_0, dx, dy = grid[0], grid[1], grid[2], grid[3]
    for p in range(a.shape[0]):
        ax, ay, az, bx, by, bz = a[p, 0], a[p, 1], a[p, 2], b[p, 0], b[p, 1], b[p, 2]
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
                and math.isfinite(bx) and math.isfinite(by) and math.isfinite(bz)):  # fmt: skip
            out[p] = np.nan if want_hit else -2.0
            continue
        out[p] = np.inf if want_hit else -1.0
        if min(az, bz) >= top:
            continue
        run_x, run_y = bx - ax, by - ay
        ns = max(1, int(math.ceil(math.hypot(run_x, run_y) / step)))
        x0, y0 = (ax - x_0) / dx, (ay - y_0) / dy
        rx, ry, rz = run_x / dx, run_y / dy, bz - az
        j = _first(x0, y0, rx, ry, az, rz, ns, cells, nx, ny, block, table, levels_x, nbx, nby,
                   log2)  # fmt: skip
        if j < 0:
            continue
        if not want_hit:
            out[p] = j
        elif j == 0:
            out[p] = 0.0
        else:
            out[p] = _crossing(x0, y0, rx, ry, az, rz, ns, j, cells, nx, ny)


def run_segments(
    terrain: Terrain, a: NDArray[np.float64], b: NDArray[np.float64], step: float, want_hit: bool
) -> NDArray[np.float64]:
    """:func:`segments` over ``a (K, 3)``, ``b (K, 3)`` (float64, C order) for ``terrain``."""
    bound = seabed_bound(terrain)
    ny, nx = terrain.shape
    grid = np.array([*terrain.origin, *terrain.spacing])
    out = np.empty(a.shape[0])
    segments(np.ascontiguousarray(a), np.ascontiguousarray(b), float(step), grid,
             terrain.max_height, terrain.cells, nx, ny, bound.block, bound.table, bound.levels_x,
             bound.nbx, bound.nby, bound.log2_int64, want_hit, out)  # fmt: skip
    return out
