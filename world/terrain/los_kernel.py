"""Compiled (numba) kernels for :mod:`shoal.world.terrain.los`: the same rule, segment by segment.

The rule is that of the module: segment ``s`` is sampled at ``t = j / n[s]``, ``j = 0..n[s]``,
and the answer is the first ``j`` whose point is strictly below the bilinear seabed (``-1``
where none is). Walking each segment in order, pieces whose lower end clears the highest vertex
under their bounding box (:class:`~shoal.world.terrain.bounds.SeabedBound`) are skipped without
sampling: first the whole segment, then pieces of ``COARSE`` blocks, then pieces of one block.
Pieces are ranges of sample indices (integers), so every sample is either bounded or
evaluated, never lost to rounding; the first sample found below is the first of the segment.
Compiled code has no per-call numpy overhead, which matters for the sensors' few rays a tick.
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
def first_below(fx, fy, dfx, dfy, za, dz, n, cells, nx, ny, block, table, levels_x, nbx, nby,
                log2, out):  # fmt: skip
    """``out[s]``: the first sample index below the seabed of segment ``s``, or -1."""
    inv_block = 1.0 / block
    for s in range(n.shape[0]):
        out[s] = -1
        x0, y0, rx, ry, z0, rz, ns = fx[s], fy[s], dfx[s], dfy[s], za[s], dz[s], n[s]
        if _clear(x0, y0, rx, ry, z0, rz, ns, 0, ns, nx, ny, block, table, levels_x, nbx, nby,
                  log2):  # fmt: skip
            continue
        blocks = max(abs(rx), abs(ry)) * inv_block  # the segment's length in blocks
        m = max(1, min(ns, int(math.ceil(blocks / COARSE))))
        found = False
        for k in range(m):
            ja = (k * ns) // m
            jb = ((k + 1) * ns) // m
            if _clear(x0, y0, rx, ry, z0, rz, ns, ja, jb, nx, ny, block, table, levels_x, nbx,
                      nby, log2):  # fmt: skip
                continue
            m2 = max(1, min(jb - ja, int(math.ceil(blocks * (jb - ja) / ns))))
            for q in range(m2):
                qa = ja + (q * (jb - ja)) // m2
                qb = ja + ((q + 1) * (jb - ja)) // m2
                if _clear(x0, y0, rx, ry, z0, rz, ns, qa, qb, nx, ny, block, table, levels_x,
                          nbx, nby, log2):  # fmt: skip
                    continue
                for j in range(qa, qb + 1):
                    t = j / ns
                    if z0 + t * rz < _height(cells, nx, ny, x0 + t * rx, y0 + t * ry):
                        out[s] = j
                        found = True
                        break
                if found:
                    break
            if found:
                break


@numba.njit(cache=True, nogil=True)
def crossings(fx, fy, dfx, dfy, za, dz, n, j, cells, nx, ny, iterations, out):
    """``out[h]``: where segment ``h`` crosses the seabed between samples ``j - 1`` and ``j``.

    Bisection for ``iterations`` steps, then linear interpolation in the last bracket.
    """
    for h in range(j.shape[0]):
        lo = (j[h] - 1) / n[h]
        hi = j[h] / n[h]
        x0, y0, rx, ry, z0, rz = fx[h], fy[h], dfx[h], dfy[h], za[h], dz[h]
        c_lo = z0 + lo * rz - _height(cells, nx, ny, x0 + lo * rx, y0 + lo * ry)
        c_hi = z0 + hi * rz - _height(cells, nx, ny, x0 + hi * rx, y0 + hi * ry)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            c = z0 + mid * rz - _height(cells, nx, ny, x0 + mid * rx, y0 + mid * ry)
            if c < 0.0:
                hi, c_hi = mid, c
            else:
                lo, c_lo = mid, c
        share = c_lo / (c_lo - c_hi) if c_lo - c_hi > 0.0 else 0.0
        out[h] = lo + (hi - lo) * min(max(share, 0.0), 1.0)


def first_below_compiled(
    terrain: Terrain, segments: tuple[NDArray[np.float64], ...], n: NDArray[np.intp]
) -> NDArray[np.int64]:
    """:func:`first_below` for ``segments = (fx, fy, dfx, dfy, za, dz)`` in grid units."""
    bound = seabed_bound(terrain)
    ny, nx = terrain.shape
    out = np.empty(n.size, dtype=np.int64)
    first_below(*segments, n.astype(np.int64), terrain.cells, nx, ny, bound.block, bound.table,
                bound.levels_x, bound.nbx, bound.nby, bound.log2.astype(np.int64), out)  # fmt: skip
    return out


def crossings_compiled(
    terrain: Terrain,
    segments: tuple[NDArray[np.float64], ...],
    n: NDArray[np.intp],
    j: NDArray[np.intp],
    iterations: int,
) -> NDArray[np.float64]:
    """:func:`crossings` for hits ``j >= 1`` of ``segments`` (see :func:`first_below_compiled`)."""
    ny, nx = terrain.shape
    out = np.empty(j.size)
    crossings(*segments, n.astype(np.int64), j.astype(np.int64), terrain.cells, nx, ny,
              iterations, out)  # fmt: skip
    return out
