"""Counts of every delivery and every loss per link (sender, receiver) and outcome.

Dense ``(N·N, outcomes)`` counters while the swarm is small enough (N ≤ 1024: at most 29 MB),
so a tick's decisions are added in one compiled pass (``np.add.at`` is many times slower per
element); a sparse map of links otherwise.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

DENSE_MAX_AGENTS = 1024


@numba.njit(cache=True, nogil=True)
def _count(dense, link, outcome):
    for k in range(link.size):
        dense[link[k], outcome[k]] += 1


class LinkTally:
    """Cumulative counts per (src, dst) link and outcome code."""

    def __init__(self, outcomes: int) -> None:
        self.outcomes = outcomes
        self.n = 0
        self.dense: NDArray[np.int32] | None = None
        self.sparse: dict[tuple[int, int], NDArray[np.int64]] = {}

    def add(self, n_agents: int, src: NDArray, dst: NDArray, outcome: NDArray) -> None:
        """Count one decision per element of ``src``, ``dst``, ``outcome``."""
        src = np.asarray(src, np.int64)
        dst = np.asarray(dst, np.int64)
        outcome = np.asarray(outcome, np.int64)
        if src.size == 0:
            return
        if self.dense is None and not self.sparse and 0 < n_agents <= DENSE_MAX_AGENTS:
            self.n = n_agents
            self.dense = np.zeros((n_agents * n_agents, self.outcomes), np.int32)
        if self.dense is not None and max(src.max(), dst.max()) < self.n:
            _count(self.dense, src * self.n + dst, outcome)
            return
        keys = (src << 32 | dst) * 8 + outcome
        uniq, count = np.unique(keys, return_counts=True)
        for key, c in zip(uniq.tolist(), count.tolist(), strict=True):
            link = (key >> 3 >> 32, (key >> 3) & 0xFFFFFFFF)
            row = self.sparse.get(link)
            if row is None:
                row = self.sparse[link] = np.zeros(self.outcomes, np.int64)
            row[key & 7] += c

    def table(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """``src (L,)``, ``dst (L,)``, ``counts (L, outcomes)`` of every link counted, sorted."""
        src = np.zeros(0, np.int64)
        dst = np.zeros(0, np.int64)
        counts = np.zeros((0, self.outcomes), np.int64)
        if self.dense is not None:
            used = np.flatnonzero(self.dense.any(axis=1))
            src, dst = np.divmod(used, self.n)
            counts = self.dense[used].astype(np.int64)
        if self.sparse:
            pairs = sorted(self.sparse)
            src = np.concatenate([src, np.array([p[0] for p in pairs], np.int64)])
            dst = np.concatenate([dst, np.array([p[1] for p in pairs], np.int64)])
            counts = np.concatenate([counts, np.array([self.sparse[p] for p in pairs])])
            key = src << 32 | dst
            uniq, inverse = np.unique(key, return_inverse=True)
            merged = np.zeros((uniq.size, self.outcomes), np.int64)
            np.add.at(merged, inverse, counts)
            src, dst, counts = uniq >> 32, uniq & 0xFFFFFFFF, merged
        return src.astype(np.int64), dst.astype(np.int64), counts
