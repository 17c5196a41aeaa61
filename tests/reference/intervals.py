"""The numpy definition of the router's interval sums (the tests' reference)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shoal.router.intervals import EPSILON_S

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def overlap_sums_numpy(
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
