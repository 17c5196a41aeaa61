"""Each body's nearest bodies kept from one tick to the next, while they provably still are.

The sonar asks every carrier for its ``k`` nearest bodies each tick (:mod:`.nearby`). Bodies
move a few centimetres a tick, so the answer rarely changes: :class:`KeptNeighbours` keeps,
for each row, its ``m = 2k`` nearest candidates and the distance ``bound`` of the last of them
at a *reference* tick, with every body's position then (``ref``). A later tick takes the ``k``
nearest among the candidates only, and keeps the answer when no other body can be nearer:

- a body that was not a candidate was at least ``bound`` away at the reference tick, so it is
  now at least ``bound - moved_i - slack`` away, where ``moved_i`` is how far row ``i`` moved
  since and ``slack`` how far any body moved (the triangle inequality, twice);
- so the candidates' answer is exact when its ``k``-th distance (``reach`` when it found fewer
  than ``k``) is strictly below that limit. Otherwise the row asks the grid, as without any
  keeping, and counts a miss.

The answer is therefore the grid's, up to the order of bodies at exactly equal distances (the
grid's own contract). When more than one row in :data:`REBUILD_SHARE` missed, the next tick
asks the grid for every row's ``m`` nearest (within ``REACH_MARGIN`` times the reach) and makes
that tick the reference. The kernels are inlined into the sonar's (``shoal.world.sensors
.sonar``), and inline :func:`.nearby.insert_nearest`: after changing either, clear numba's
cache.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from shoal.world.sensors.nearby import insert_nearest

KEEP_FROM = 128
"""Fewer carriers than this ask the grid every tick: for a small swarm the keeping's own work
costs more than the grid's answer (docs/runtime.md, Performance)."""
REBUILD_SHARE = 16
"""Rebuild after a tick where more than ``rows // REBUILD_SHARE`` rows missed."""
REACH_MARGIN = 1.1
"""Candidates are sought this many times the reach out, so a sparse row's bound clears it."""


class KeptNeighbours:
    """Candidates for ``n`` bodies' ``k`` nearest (``m = 2k`` each); speed only, never the answer.

    ``kept (n, m)`` ids nearest first (``-1`` pads), ``bound (n,)`` the reference distance of
    the last candidate (or the candidates' reach when fewer were found), ``built (n,)`` the
    epoch each row was found in, ``ref (n, 3)`` the positions of that epoch, ``missed (n,)``
    the rows the grid answered this tick.
    """

    def __init__(self, n: int, k: int) -> None:
        self.n, self.k, self.m = n, k, 2 * k
        self.kept = np.full((n, max(self.m, 1)), -1, dtype=np.int64)
        self.bound = np.zeros(n)
        self.built = np.full(n, -1, dtype=np.int64)
        self.ref = np.full((n, 3), np.nan)
        self.missed = np.zeros(n, dtype=np.bool_)
        self.epoch = -1
        self.rebuild = True
        self.rebuilds = self.misses = self.hits = 0
        self.lock = threading.Lock()
        """Held by the one computation using the candidates (the sonar's launch to its finish)."""

    @property
    def arrays(self) -> tuple[NDArray[Any], ...]:
        """``(kept, bound, built, ref, missed)``: what the kernels read and write."""
        return self.kept, self.bound, self.built, self.ref, self.missed

    def begin(self, pos: NDArray[np.float64]) -> tuple[bool, float]:
        """``(rebuild, slack)`` for this tick's positions ``pos (n, 3)``.

        ``slack`` bounds how far any body moved since the reference tick: a body with a finite
        position now that had none then could be anywhere (``inf``); one with none now is not
        sought at all.
        """
        if self.rebuild:
            self.epoch += 1
            self.ref[:] = pos
            self.rebuilds += 1
            return True, 0.0
        return False, _slack(pos, self.ref)

    def end(self, rows: NDArray[np.int64], rebuilt: bool) -> None:
        """Count this tick's misses over ``rows`` and decide whether the next one rebuilds."""
        misses = 0 if rebuilt else int(np.count_nonzero(self.missed[rows]))
        self.misses += misses
        self.hits += 0 if rebuilt else rows.size - misses
        self.rebuild = misses > rows.size // REBUILD_SHARE


@numba.njit(cache=True, nogil=True)
def _slack(pos, ref):
    """The farthest any body with a finite position moved from ``ref`` (``inf``: unknown)."""
    slack = 0.0
    for j in range(pos.shape[0]):
        x, y, z = pos[j, 0], pos[j, 1], pos[j, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            continue
        dx, dy, dz = x - ref[j, 0], y - ref[j, 1], z - ref[j, 2]
        moved = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not moved <= slack:
            slack = moved if moved == moved else math.inf
    return slack


@numba.njit(cache=True, nogil=True, inline="always")
def kept_row(kept, bound, built, ref, epoch, pos, i, slack, reach, best, found):
    """Row ``i``'s ``len(found)`` nearest from its candidates; False if they may not be.

    ``found`` is filled as :func:`.nearby.nearest_row` fills it (nearest first, ``-1`` padded,
    within ``reach``; ``best`` their squared distances) whenever this returns True.
    """
    k = found.shape[0]
    for q in range(k):
        found[q] = -1
        best[q] = math.inf
    if k == 0:
        return True
    if built[i] != epoch:
        return False
    px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
    dx, dy, dz = px - ref[i, 0], py - ref[i, 1], pz - ref[i, 2]
    limit = bound[i] - math.sqrt(dx * dx + dy * dy + dz * dz) - slack
    if not limit > 0.0:  # also NaN: a row without a finite position asks the grid
        return False
    reach2 = reach * reach
    worst = math.inf
    for c in range(kept.shape[1]):
        j = kept[i, c]
        if j < 0:
            break
        ex, ey, ez = pos[j, 0] - px, pos[j, 1] - py, pos[j, 2] - pz
        d2 = ex * ex + ey * ey + ez * ez
        if d2 < worst and d2 < reach2:
            worst = insert_nearest(best, found, d2, j)
    last = math.sqrt(best[k - 1]) if found[k - 1] >= 0 else reach
    return last < limit


@numba.njit(cache=True, nogil=True, inline="always")
def keep_row(kept, bound, built, epoch, i, reach, far, best_m, found_m, best, found):
    """Store row ``i``'s candidates (``found_m``, sought within ``far``) and its answer.

    ``found_m``/``best_m`` hold the grid's ``m`` nearest within ``far``; ``found``/``best`` get
    the first ``k`` of them that are within ``reach``.
    """
    m, k = found_m.shape[0], found.shape[0]
    for c in range(m):
        kept[i, c] = found_m[c]
    bound[i] = math.sqrt(best_m[m - 1]) if found_m[m - 1] >= 0 else far
    built[i] = epoch
    reach2 = reach * reach
    for q in range(k):
        within = found_m[q] >= 0 and best_m[q] < reach2
        found[q] = found_m[q] if within else -1
        best[q] = best_m[q] if within else math.inf
