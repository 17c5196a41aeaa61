"""Sums over time intervals grouped by node: the intervals of node g that overlap [t0, t1].

Used for interference (receptions at the same receiver overlapping in time) and half-duplex
(the receiver's own transmissions overlapping a reception). Vectorised: intervals are sorted
by a composite key ``group · scale + start`` so one ``searchsorted`` finds, for every query,
the candidates of its group whose start lies in ``[t0 − longest, t1)``; the ragged candidate
lists are expanded at once and filtered by ``end > t0``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

EPSILON_S = 1e-9


def overlap_sums(
    group: IntArray,
    start: FloatArray,
    end: FloatArray,
    weight: FloatArray,
    ident: IntArray,
    q_group: IntArray,
    q_start: FloatArray,
    q_end: FloatArray,
    q_ident: IntArray,
) -> FloatArray:
    """For each query, the summed ``weight`` of intervals of the same group that overlap it.

    Intervals overlap a query when ``start < q_end − ε`` and ``end > q_start + ε`` with
    ``ε = 1 ns`` (back-to-back frames of one modem touch but do not overlap, whatever the
    rounding); an interval whose ``ident`` equals the query's ``q_ident`` (the same
    transmission) is left out. The candidate search is widened by ε and the final test uses
    the raw times, so the answer does not depend on the batch.
    """
    out = np.zeros(q_group.size)
    if group.size == 0 or q_group.size == 0:
        return out
    t0 = float(min(start.min(), q_start.min()))
    longest = float((end - start).max())
    scale = float(max(end.max(), q_end.max()) - t0 + longest + 1.0)
    key = group * scale + (start - t0)
    order = np.argsort(key, kind="stable")
    key = key[order]
    lo = np.searchsorted(key, q_group * scale + (q_start - t0 - longest - 1e-6), side="left")
    hi = np.searchsorted(key, q_group * scale + (q_end - t0 + 1e-6), side="right")
    count = np.maximum(hi - lo, 0)
    if count.sum() == 0:
        return out
    query = np.repeat(np.arange(q_group.size), count)
    starts = np.cumsum(count) - count
    cand = order[np.repeat(lo - starts, count) + np.arange(query.size)]
    hit = (
        (group[cand] == q_group[query])
        & (end[cand] > q_start[query] + EPSILON_S)
        & (start[cand] < q_end[query] - EPSILON_S)
        & (ident[cand] != q_ident[query])
    )
    return np.bincount(query[hit], weights=weight[cand][hit], minlength=q_group.size)
