"""Line of sight per pair of agents, remembered while neither agent moves.

Line of sight is the router's costliest link term (a walk over the heightfield per pair), and
the heightfield never changes during a run: the answer for a pair is a pure function of the
two endpoints' coordinates. Seabed sensor nodes, moored relays and agents holding station send
from the same coordinates tick after tick, so their pairs' answers can be kept and reused.

The rule is exact, with no movement tolerance: an answer is kept for the unordered pair
``{i, j}`` (tested, as :func:`shoal.router.links.line_of_sight_pairs` tests it, from the lower
id to the higher) together with the positions it was computed at, and it is reused only while
both agents' coordinates are the same bit for bit (compared as 64-bit words, so ``-0.0`` and
``0.0``, or two NaNs of different payload, count as a move). Any change of an agent's position,
however small, forgets every answer that involves it. So a reused answer is the one a fresh
test would give, and decisions are those of the uncached router
(``tests/test_router_timeline.py`` runs its trace, half of the agents still, both ways).

The answers live in a dense ``N × N`` table: per pair the serial number of the positions it
was computed at, signed by the answer (4 bytes a pair: 4 MB at 1000 agents, 16 MB at
:data:`MAX_AGENTS`), beside each agent's serial of its last move; an answer holds while both
agents' last moves are no later than it. So a move costs nothing but a new serial: the table
is never swept. Larger swarms test every pair afresh. A swarm in which every agent moves every
tick gains nothing and pays a comparison of the positions per batch.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shoal.router import links
from shoal.router.los import LineOfSight

MAX_AGENTS = 2048
"""Largest swarm whose pairs' answers are kept (the table holds 4·N² bytes)."""


class SightCache:
    """Line-of-sight answers of agent pairs at the positions they were computed at.

    One per heightfield (each :class:`~shoal.router.media.Surroundings` has its own), used by
    one thread at a time: a router evaluates one batch at a time, on its main thread or its
    one worker.
    """

    def __init__(self, max_agents: int = MAX_AGENTS) -> None:
        self.max_agents = max_agents  # 0: keep nothing (every pair is tested afresh)
        self.bits: NDArray[np.int64] | None = None  # (N, 3) the positions now, as 64-bit words
        self.serial = 1  # the serial of the positions now (grows when an agent moves)
        self.moved_at = np.zeros(0, np.int64)  # (N,) each agent's serial of its last move
        self.kept = np.zeros(0, np.int32)  # (N·N,) at lo·N + hi: ±serial (+ clear), 0 none
        self.tested = 0  # pairs handed to the line-of-sight kernel
        self.reused = 0  # pairs answered from the table

    def clear(self, los: LineOfSight, pos: NDArray[np.float64], i: NDArray, j: NDArray,
              senders: NDArray | None = None) -> NDArray[np.bool_]:
        """LOS for pairs ``(i[k], j[k])`` as :func:`~shoal.router.links.line_of_sight_pairs`."""
        n = pos.shape[0]
        if n > self.max_agents:
            self.tested += int(np.size(i))
            return links.line_of_sight_pairs(los, pos, i, j, senders)
        self._keep_still(pos)
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        cell = lo.astype(np.int64) * n + hi
        kept = self.kept[cell]
        moved = np.maximum(self.moved_at[lo], self.moved_at[hi])
        miss = np.flatnonzero((kept == 0) | (np.abs(kept) < moved))
        if miss.size:
            fresh = links.line_of_sight_pairs(los, pos, lo[miss], hi[miss], senders)
            kept[miss] = np.where(fresh, self.serial, -self.serial)
            self.kept[cell[miss]] = kept[miss]
        self.tested += int(miss.size)
        self.reused += int(cell.size - miss.size)
        return kept > 0

    def _keep_still(self, pos: NDArray[np.float64]) -> None:
        """A new serial for the positions, given to every agent that moved since the last."""
        bits = np.ascontiguousarray(pos, np.float64).view(np.int64)
        if (self.bits is None or self.bits.shape != bits.shape
                or self.serial >= np.iinfo(np.int32).max):
            n = bits.shape[0]
            self.bits, self.serial = bits.copy(), 1
            self.moved_at = np.zeros(n, np.int64)
            self.kept = np.zeros(n * n, np.int32)
            return
        moved = np.flatnonzero((bits != self.bits).any(axis=1))
        if moved.size:
            self.serial += 1
            self.moved_at[moved] = self.serial
            self.bits[moved] = bits[moved]
