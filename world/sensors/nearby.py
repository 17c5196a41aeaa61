"""Each body's nearest other bodies within a reach, found on a uniform grid (a numba kernel).

Bodies are binned into square columns over their horizontal bounding box (about one body
per column, never columns smaller than ``reach / 32`` nor larger than ``reach``); each query
scans rings of columns outwards and stops once its ``k``-th nearest is closer than any
unscanned column can be, or the rings pass ``reach``. The answer is that of a k-d tree query
(``scipy.spatial.cKDTree.query(k + 1, distance_upper_bound=reach)`` minus the body itself) up to
the order of bodies at exactly equal distances; the cost is linear in N for a bounded density.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from shoal.world import lanes
from shoal.world.physics.kernel import kernel_array


@numba.njit(cache=True, nogil=True)
def _grid(pos, reach):
    """:func:`bin_columns` as a kernel of its own (the grid the two lanes share)."""
    return bin_columns(pos, reach)


@numba.njit(cache=True, nogil=True, inline="always")
def bin_columns(pos, reach):
    """The bodies' columns: ``(xmin, ymin, size)``, ``(ncx, ncy)`` and :func:`_bin`'s arrays.

    ``ncx = 0`` when no body has a finite position.
    """
    n = pos.shape[0]
    xmin = ymin = math.inf
    xmax = ymax = -math.inf
    for i in range(n):
        x, y = pos[i, 0], pos[i, 1]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(pos[i, 2]):
            xmin, xmax = min(xmin, x), max(xmax, x)
            ymin, ymax = min(ymin, y), max(ymax, y)
    if not xmin <= xmax:
        return (0.0, 0.0, 1.0), (0, 0), _bin(pos, 0.0, 0.0, 1.0, 0, 0)
    area = max((xmax - xmin) * (ymax - ymin), 1.0)
    size = min(max(math.sqrt(area / n), reach / 32.0), reach)
    ncx = int((xmax - xmin) / size) + 1
    ncy = int((ymax - ymin) / size) + 1
    return (xmin, ymin, size), (ncx, ncy), _bin(pos, xmin, ymin, size, ncx, ncy)


@numba.njit(cache=True, nogil=True)
def _nearest_alone(pos, rows, k, reach, out):
    """Bin and query in one kernel, one lane: a small swarm's grid is not boxed for Python."""
    frame, shape, (cell, start, items, sorted_pos) = bin_columns(pos, reach)
    progress = np.zeros(2, np.int64)
    progress[1] = rows.shape[0]
    _query(frame, shape, cell, start, items, sorted_pos, pos, rows, k, reach, out, progress, 0)


@numba.njit(cache=True, nogil=True)
def _nearest(frame, shape, cell, start, items, sorted_pos, pos, rows, k, reach, out, progress,
             lane):
    """:func:`_query` as a kernel of its own: one lane over a shared grid."""
    _query(frame, shape, cell, start, items, sorted_pos, pos, rows, k, reach, out, progress, lane)


@numba.njit(cache=True, nogil=True, inline="always")
def _query(frame, shape, cell, start, items, sorted_pos, pos, rows, k, reach, out, progress,
           lane):
    """The ``k`` nearest of each of ``rows`` into ``out`` (rows of ``out`` follow ``rows``).

    Lane ``lane`` of :func:`shoal.world.lanes.both` (rows shared through ``progress``).
    """
    if shape[0] == 0:
        return
    box = first_rings(frame, shape, start, k, reach)
    best = np.empty(k)
    found = np.empty(k, dtype=np.int64)
    q = lanes.first(progress, lane)
    while lanes.claim(progress, lane, q):
        nearest_row(frame, shape, cell, start, items, sorted_pos, pos, rows[q], reach, box,
                    best, found)
        for m in range(k):
            out[q, m] = found[m]
        q = lanes.finished(progress, lane, q)


@numba.njit(cache=True, nogil=True, inline="always")
def first_rings(frame, shape, start, k, reach):
    """Rings of columns a query scans at once: enough to hold about ``2k`` bodies, at most two.

    One ring where a crowd packs several bodies into each column.
    """
    ncx, ncy = shape
    per_column = start[ncx * ncy] / max(ncx * ncy, 1)
    box = 1 if 9.0 * per_column >= 2.0 * k else 2
    return min(box, int(math.ceil(reach / frame[2])))


@numba.njit(cache=True, nogil=True, inline="always")
def nearest_row(frame, shape, cell, start, items, sorted_pos, pos, i, reach, box, best, found):
    """The ``len(found)`` nearest other bodies of body ``i`` into ``found`` (``-1`` padded).

    Nearest first, within ``reach``; ``best`` (as long as ``found``) is scratch for their
    squared distances. ``box`` is :func:`first_rings`; the grid is :func:`bin_columns`'.
    """
    xmin, ymin, size = frame
    ncx, ncy = shape
    k = found.shape[0]
    reach2 = reach * reach
    for m in range(k):
        found[m] = -1
        best[m] = math.inf
    if ncx == 0 or k == 0 or cell[i] < 0:
        return
    px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
    cx, cy = cell[i] % ncx, cell[i] // ncx
    lo, hi = max(cx - box, 0), min(cx + box, ncx - 1)
    for gy in range(max(cy - box, 0), min(cy + box, ncy - 1) + 1):
        row = gy * ncx
        _scan(start[row + lo], start[row + hi + 1], sorted_pos, items, i, px, py, pz,
              reach2, best, found)
    r = box
    while best[k - 1] > _gap2(px - xmin, py - ymin, cx, cy, r, size, ncx, ncy) and (
            r * size < reach):
        # an unscanned body is farther than the k-th best could be: one more ring
        r += 1
        lo, hi = max(cx - r, 0), min(cx + r, ncx - 1)
        for gy in range(max(cy - r, 0), min(cy + r, ncy - 1) + 1):
            row = gy * ncx
            if gy == cy - r or gy == cy + r:
                _scan(start[row + lo], start[row + hi + 1], sorted_pos, items, i, px, py, pz,
                      reach2, best, found)
            else:
                if cx - r >= 0:
                    _scan(start[row + cx - r], start[row + cx - r + 1], sorted_pos, items, i,
                          px, py, pz, reach2, best, found)
                if cx + r < ncx:
                    _scan(start[row + cx + r], start[row + cx + r + 1], sorted_pos, items, i,
                          px, py, pz, reach2, best, found)


@numba.njit(cache=True, nogil=True, inline="always")
def _gap2(u, v, cx, cy, r, size, ncx, ncy):
    """Squared distance from ``(u, v)`` (in column ``cx, cy``) to any column outside ring ``r``.

    The nearest side that still has columns beyond it bounds every unscanned body: tighter
    than ``r * size`` (a query is rarely on its column's edge), never less than it but for a
    hair left for the rounding of ``u`` and ``v``, and ``inf`` once the ring covers the grid
    (a small swarm then stops instead of scanning empty rings out to the reach).
    """
    gap = math.inf
    if cx - r > 0:
        gap = min(gap, u - (cx - r) * size)
    if cx + r < ncx - 1:
        gap = min(gap, (cx + r + 1) * size - u)
    if cy - r > 0:
        gap = min(gap, v - (cy - r) * size)
    if cy + r < ncy - 1:
        gap = min(gap, (cy + r + 1) * size - v)
    gap = max(gap * (1.0 - 1e-12) - 1e-12 * size, r * size * (1.0 - 1e-12))
    return gap * gap


@numba.njit(cache=True, nogil=True, inline="always")
def _bin(pos, xmin, ymin, size, ncx, ncy):
    """Bodies sorted by column: each body's column (-1: not finite), column starts, the order.

    Inlined into :func:`bin_columns`, whose caller hands the arrays to the query as arguments.
    """
    n = pos.shape[0]
    cell = np.full(n, -1, dtype=np.int64)
    start = np.zeros(ncx * ncy + 1, dtype=np.int64)
    for i in range(n):
        x, y = pos[i, 0], pos[i, 1]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(pos[i, 2]):
            c = min(int((y - ymin) / size), ncy - 1) * ncx + min(int((x - xmin) / size), ncx - 1)
            cell[i] = c
            start[c + 1] += 1
    for c in range(ncx * ncy):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    items = np.empty(n, dtype=np.int64)
    for i in range(n):
        if cell[i] >= 0:
            items[fill[cell[i]]] = i
            fill[cell[i]] += 1
    sorted_pos = np.empty((n, 3))
    for s in range(start[ncx * ncy]):
        sorted_pos[s, 0] = pos[items[s], 0]
        sorted_pos[s, 1] = pos[items[s], 1]
        sorted_pos[s, 2] = pos[items[s], 2]
    return cell, start, items, sorted_pos


@numba.njit(cache=True, nogil=True, inline="always")
def _scan(a, b, sorted_pos, items, i, px, py, pz, reach2, best, found):
    """Insert the bodies ``a..b-1`` (grid order) nearer than the k-th best into ``best``."""
    k = best.shape[0]
    worst = best[k - 1]
    for s in range(a, b):
        ex = sorted_pos[s, 0] - px
        ey = sorted_pos[s, 1] - py
        ez = sorted_pos[s, 2] - pz
        d2 = ex * ex + ey * ey + ez * ez
        if d2 < worst and d2 < reach2 and items[s] != i:
            worst = insert_nearest(best, found, d2, items[s])


@numba.njit(cache=True, nogil=True, inline="always")
def insert_nearest(best, found, d2, j):
    """Body ``j`` at squared distance ``d2`` into the nearest-first ``best`` and ``found``.

    Both keep their length (the farthest falls off); returns the new farthest squared distance.
    """
    k = best.shape[0]
    m = k - 1
    while m > 0 and best[m - 1] > d2:
        best[m] = best[m - 1]
        found[m] = found[m - 1]
        m -= 1
    best[m] = d2
    found[m] = j
    return best[k - 1]


class BodyGrid:
    """The bodies binned once, queried for any rows (:func:`nearest_bodies` on pieces of them).

    Rows are answered independently of each other, so the query shares them between the two
    lanes of :mod:`shoal.world.lanes` with the same result.
    """

    def __init__(self, pos: NDArray[np.float64], reach: float) -> None:
        self.pos = kernel_array(pos)
        self.reach = float(reach)
        self.frame, self.shape, self.arrays = _grid(self.pos, self.reach)

    def nearest(self, rows: NDArray[np.int64], k: int) -> NDArray[np.int64]:
        """``(R, k)`` ids of the ``k`` nearest other bodies within reach of each of ``rows``."""
        rows = kernel_array(rows, np.int64)
        out = np.full((rows.shape[0], max(k, 1)), -1, dtype=np.int64)
        lanes.both(self.lane(rows, k, out, lanes.progress(rows.size)), rows.size)
        return out[:, :k]

    def lane(self, rows: NDArray[np.int64], k: int, out: NDArray[np.int64],
             progress: NDArray[np.int64]) -> Callable[[int], None]:
        """One lane of the query of ``rows`` into ``out`` (``(R, max(k, 1))``, ``-1`` filled)."""
        def run(lane: int) -> None:
            if k > 0 and rows.size and self.pos.shape[0] > 1:
                _nearest(self.frame, self.shape, *self.arrays, self.pos, rows, k, self.reach,
                         out, progress, lane)
        return run


def nearest_bodies(pos: NDArray[np.float64], rows: NDArray[np.int64], k: int,
                   reach: float) -> NDArray[np.int64]:
    """``(R, k)`` ids of the ``k`` nearest other bodies within ``reach`` of each of ``rows``.

    Nearest first; ``-1`` pads rows with fewer than ``k`` bodies within reach. Bodies with a
    non-finite position are neither found nor searched from. Shared between the two lanes of
    :mod:`shoal.world.lanes` when there are enough rows, else in one kernel call.
    """
    rows = kernel_array(rows, np.int64)
    if lanes.enabled(rows.size):
        return BodyGrid(pos, reach).nearest(rows, k)
    pos = kernel_array(pos)
    out = np.full((rows.shape[0], max(k, 1)), -1, dtype=np.int64)
    if k > 0 and rows.size and pos.shape[0] > 1:
        _nearest_alone(pos, rows, k, float(reach), out)
    return out[:, :k]
