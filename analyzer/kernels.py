"""Compiled (numba) passes behind the per-tick metrics that run every tick of every run.

At the default scenario's 11 agents, a metric made of ten small numpy calls spends its time in
the calls, not the arithmetic: the spatial occupancy and the range ratio were the two largest
parts of a study run's analyzer work. Each kernel here is one pass over the agents doing the
same IEEE operations in the same order as the numpy expressions it replaces (documented beside
each), so the values are the same to the last bit; ``tests/test_metrics_functions.py`` checks
them against the numpy forms (``bearing_counts`` has none: it was born a kernel).
``cache=True``: compiled once per machine, like the world's kernels (read-only frame arrays
compile as their own signature, also cached).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def grid_counts(points: np.ndarray, origin: np.ndarray, size: np.ndarray, cells: np.ndarray,
                alive: np.ndarray) -> np.ndarray:
    """Occupancy (prod(cells),) of the grid by ``points[alive]`` (K, >= D); D = len(cells).

    Per axis ``floor((p - origin) / size * cells)`` clamped to ``0 .. cells - 1``, flattened in
    C order (numpy's ``ravel_multi_index``).
    """
    d = cells.size
    total = 1
    for k in range(d):
        total *= cells[k]
    counts = np.zeros(total, np.int64)
    for i in range(points.shape[0]):
        if not alive[i]:
            continue
        flat = 0
        for k in range(d):
            c = cells[k]
            j = int(math.floor((points[i, k] - origin[k]) / size[k] * c))
            j = 0 if j < 0 else (c - 1 if j > c - 1 else j)
            flat = flat * c + j
        counts[flat] += 1
    return counts


@numba.njit(cache=True, nogil=True)
def _nearest_leader(pos: np.ndarray, alive: np.ndarray, f: int,
                    leaders: np.ndarray) -> tuple[int, float]:
    """(index, squared distance) of the alive leader nearest agent ``f``; (-1, inf) if none.

    The squared distance sums x, y, z in that order and the first leader of least squared
    distance wins, as numpy's sum over the last axis and ``argmin`` do.
    """
    best = np.inf
    near = -1
    for m in range(leaders.size):
        lead = leaders[m]
        if not alive[lead]:
            continue
        dx = pos[f, 0] - pos[lead, 0]
        dy = pos[f, 1] - pos[lead, 1]
        dz = pos[f, 2] - pos[lead, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if near < 0 or d2 < best:
            best = d2
            near = lead
    return near, best


@numba.njit(cache=True, nogil=True)
def nearest_ratios(pos: np.ndarray, alive: np.ndarray, followers: np.ndarray,
                   leaders: np.ndarray, specified: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each follower's distance to its nearest alive leader, and that over its range.

    ``(ratios (F,), dist (F,))``: NaN and inf for a follower that is dead, has no finite range,
    or has no alive leader. The squared distance sums x, y, z in that order (numpy's sum over
    the last axis of three), the first leader of least squared distance wins (``argmin``), and
    the distance is its square root, so both equal ``functions.nearest`` and
    ``functions.range_ratios``.
    """
    nf = followers.size
    ratios = np.full(nf, np.nan)
    dist = np.full(nf, np.inf)
    for k in range(nf):
        f = followers[k]
        r = specified[k]
        if not alive[f] or not np.isfinite(r):
            continue
        near, best = _nearest_leader(pos, alive, f, leaders)
        if near >= 0:
            dist[k] = math.sqrt(best)
            ratios[k] = dist[k] / r
    return ratios, dist


@numba.njit(cache=True, nogil=True)
def bearing_counts(pos: np.ndarray, alive: np.ndarray, followers: np.ndarray,
                   leaders: np.ndarray, sectors: int) -> np.ndarray:
    """Alive followers per sector (sectors,) of their bearing from the nearest alive leader.

    The nearest by 3-D distance (first of equals, as above); the horizontal bearing's sector is
    ``floor((atan2(dy, dx) + pi) / (2 pi) x sectors)``, the last one also holding pi. All zero
    without an alive leader.
    """
    counts = np.zeros(sectors, np.int64)
    for k in range(followers.size):
        f = followers[k]
        if not alive[f]:
            continue
        near, _ = _nearest_leader(pos, alive, f, leaders)
        if near < 0:
            continue
        angle = math.atan2(pos[f, 1] - pos[near, 1], pos[f, 0] - pos[near, 0])
        s = int(math.floor((angle + math.pi) / (2.0 * math.pi) * sectors))
        counts[s if s < sectors else sectors - 1] += 1
    return counts


def warm_up() -> None:
    """Compile (or load from the cache) every kernel for the frames' read-only arrays.

    The analyzer process calls it before it says it is ready: on a cold cache the compiles
    take seconds, and a lockstep world does not wait for the analyzer, whose queues would
    overflow while its first state compiled them.
    """
    pos = np.zeros((2, 3))
    alive = np.ones(2, dtype=bool)
    for a in (pos, alive):
        a.flags.writeable = False
    ids = np.array([0, 1], dtype=np.int64)
    grid_counts(pos, np.zeros(3), np.ones(3), np.array([2, 2], dtype=np.int64), alive)
    nearest_ratios(pos, alive, ids[1:], ids[:1], np.ones(1))
    bearing_counts(pos, alive, ids[1:], ids[:1], 8)
