"""The numpy definition of the router's hierarchical line of sight (the tests' reference).

:func:`clear_numpy` computes, with vectorised numpy passes over the levels of a
:class:`shoal.router.los.LineOfSight`, what its compiled kernel
(:func:`shoal.world.terrain.geometry.clear_hierarchical`) computes; used only by the tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shoal.router.los import LineOfSight

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_PAIRS_PER_CHUNK = 1 << 14
_SAMPLES = 1 << 20

def clear_numpy(self: LineOfSight, a: FloatArray, b: FloatArray, surface: bool = True
                ) -> BoolArray:
    """The same test as :meth:`clear` in vectorised numpy (the reference)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    k = a.shape[0]
    visible = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    if surface:
        visible &= (a[:, 2] <= 0.0) & (b[:, 2] <= 0.0)
    # a segment entirely above the highest vertex is clear
    top = float(self.heights.max())
    todo = np.flatnonzero(visible & (np.minimum(a[:, 2], b[:, 2]) <= top))
    for lo in range(0, todo.size, _PAIRS_PER_CHUNK):
        idx = todo[lo : lo + _PAIRS_PER_CHUNK]
        visible[idx] = _clear_pairs(self, a[idx], b[idx])
    return visible if k else np.zeros(0, dtype=bool)


def _clear_pairs(self: LineOfSight, a: FloatArray, b: FloatArray) -> BoolArray:
    """Refine pieces level by level; evaluate fine samples only in the undecided pieces."""
    d = b - a
    blocked = np.zeros(a.shape[0], dtype=bool)
    # pieces: owner, t0, t1 (half-open [t0, t1) partitions of [0, 1] per owner)
    owner = np.arange(a.shape[0])
    t0 = np.zeros(a.shape[0])
    t1 = np.ones(a.shape[0])
    dx, dy = self.spacing
    au = (a[:, 0] - self.origin[0]) * (1.0 / dx)
    av = (a[:, 1] - self.origin[1]) * (1.0 / dy)
    grid = (au, av, d[:, 0] * (1.0 / dx), d[:, 1] * (1.0 / dy), a[:, 2], d[:, 2])
    for level in self.levels:
        owner, t0, t1 = _refine(self, level, grid, owner, t0, t1, blocked)
        if owner.size == 0:
            break
    if owner.size:
        blocked |= _fine(self, a, d, owner, t0, t1, blocked)
    return ~blocked

def _refine(
    self: LineOfSight,
    level,
    grid: tuple[FloatArray, ...],
    owner: NDArray[np.int64],
    t0: FloatArray,
    t1: FloatArray,
    blocked: BoolArray,
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    """Cut pieces to ``level.block`` cells, test them, return the undecided ones.

    Pieces are bucketed by how many sub-pieces they split into, so each bucket is a dense
    2-D array (pieces × sub-pieces) handled with broadcasting.
    """
    au, av, du, dv, az, dz = grid
    ncx = self.heights.shape[1] - 1
    ncy = self.heights.shape[0] - 1
    span = t1 - t0
    cells = np.maximum(np.abs(du[owner]), np.abs(dv[owner])) * (span * (1.0 / level.block))
    m = np.maximum(np.ceil(cells), 1.0).astype(np.int64)
    order = np.argsort(m, kind="stable")
    counts = np.bincount(m)
    owners: list[NDArray[np.int64]] = []
    starts: list[FloatArray] = []
    ends: list[FloatArray] = []
    pos = 0
    for pieces in np.flatnonzero(counts):
        rows_in = order[pos : pos + counts[pieces]]
        pos += counts[pieces]
        group = owner[rows_in]
        frac = np.arange(pieces + 1) / pieces
        k = t0[rows_in, None] + span[rows_in, None] * frac  # sub-piece edges
        k[:, -1] = t1[rows_in]
        tm = 0.5 * (k[:, :-1] + k[:, 1:])
        u = au[group, None] + du[group, None] * tm
        v = av[group, None] + dv[group, None] * tm
        cell = np.clip(v.astype(np.int64), 0, ncy - 1) * ncx
        cell += np.clip(u.astype(np.int64), 0, ncx - 1)
        z = az[group, None] + dz[group, None] * k
        zlo = np.minimum(z[:, :-1], z[:, 1:])
        zhi = np.maximum(z[:, :-1], z[:, 1:])
        under = (zhi < level.dilated_min[cell]).any(axis=1)
        blocked[group[under]] = True
        keep = zlo <= level.dilated_max[cell]
        keep &= ~blocked[group, None]
        rows, cols = np.nonzero(keep)
        owners.append(group[rows])
        starts.append(k[rows, cols])
        ends.append(k[rows, cols + 1])
    if not owners:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    return np.concatenate(owners), np.concatenate(starts), np.concatenate(ends)

def _fine(
    self: LineOfSight,
    a: FloatArray,
    d: FloatArray,
    owner: NDArray[np.int64],
    t0: FloatArray,
    t1: FloatArray,
    blocked: BoolArray,
) -> BoolArray:
    """Bilinear samples ``t = (i + ½)/n`` of each owner that fall in the pieces left."""
    ny, nx = self.heights.shape
    dx, dy = self.spacing
    flat = self.heights.ravel()
    length = np.hypot(d[:, 0], d[:, 1])
    n_all = np.maximum(np.ceil(length / self.step), 1.0)
    n = n_all[owner]
    # lattice samples t = i / n (i = 0..n) inside [t0, t1]; neighbours share edge samples
    first = np.maximum(np.ceil(t0 * n - 1e-9), 0.0)
    last = np.minimum(np.floor(t1 * n + 1e-9), n)  # inclusive
    count = np.maximum(last - first + 1, 0).astype(np.int64)
    hit = np.zeros(a.shape[0], dtype=bool)
    total = np.cumsum(count)
    bounds = [0, *np.searchsorted(total, np.arange(_SAMPLES, total[-1] if total.size else 0,
                                                   _SAMPLES)), owner.size]
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if hi <= lo:
            continue
        c = count[lo:hi]
        own = np.repeat(owner[lo:hi], c)
        starts = np.cumsum(c) - c
        i = np.repeat(first[lo:hi] - starts, c) + np.arange(own.size)
        t = i / n_all[own]
        u = (a[own, 0] + t * d[own, 0] - self.origin[0]) * (1.0 / dx)
        v = (a[own, 1] + t * d[own, 1] - self.origin[1]) * (1.0 / dy)
        np.clip(u, 0.0, nx - 1.0, out=u)
        np.clip(v, 0.0, ny - 1.0, out=v)
        ci = np.minimum(u.astype(np.int64), nx - 2)
        cj = np.minimum(v.astype(np.int64), ny - 2)
        fu = u - ci
        fv = v - cj
        k = cj * nx + ci
        h00 = flat[k]
        h10 = flat[k + 1]
        k += nx
        h01 = flat[k]
        h11 = flat[k + 1]
        south = h00 + fu * (h10 - h00)
        north = h01 + fu * (h11 - h01)
        h = south + fv * (north - south)
        z = a[own, 2] + t * d[own, 2]
        hit[own[z < h]] = True
    return hit

