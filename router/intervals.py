"""Sums over time intervals grouped by node: the intervals of node g that overlap [t0, t1].

Used for interference (receptions at the same receiver overlapping in time) and half-duplex
(the receiver's own transmissions overlapping a reception). Vectorised: intervals are sorted
by a composite key ``group · scale + start`` so one ``searchsorted`` finds, for every query,
the candidates of its group whose start lies in ``[t0 − longest, t1)``; the ragged candidate
lists are expanded at once and filtered by ``end > t0``.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

EPSILON_S = 1e-9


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


@numba.njit(cache=True, nogil=True)
def _overlap_kernel(group, start, end, weight, ident, order, q_group, q_start, q_end, q_ident,
                    longest, out):
    # intervals sorted by (group, start) through ``order``; binary search each query's group
    m = order.size
    for q in range(q_group.size):
        g = q_group[q]
        lo_t = q_start[q] - longest - 1e-6
        # first sorted position with (group, start) >= (g, lo_t)
        lo, hi = 0, m
        while lo < hi:
            mid = (lo + hi) // 2
            k = order[mid]
            if group[k] < g or (group[k] == g and start[k] < lo_t):
                lo = mid + 1
            else:
                hi = mid
        total = 0.0
        i = lo
        while i < m:
            k = order[i]
            if group[k] != g or start[k] >= q_end[q] - EPSILON_S:
                break
            if end[k] > q_start[q] + EPSILON_S and ident[k] != q_ident[q]:
                total += weight[k]
            i += 1
        out[q] = total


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
    """:func:`overlap_sums_numpy` as a compiled kernel (same answers; see its docstring)."""
    out = np.zeros(q_group.size)
    if group.size == 0 or q_group.size == 0:
        return out
    group = np.ascontiguousarray(group, dtype=np.int64)
    start = np.ascontiguousarray(start, dtype=np.float64)
    order = np.lexsort((start, group)).astype(np.int64)
    longest = float((end - start).max())
    _overlap_kernel(group, start, np.ascontiguousarray(end, dtype=np.float64),
                    np.ascontiguousarray(weight, dtype=np.float64),
                    np.ascontiguousarray(ident, dtype=np.int64), order,
                    np.ascontiguousarray(q_group, dtype=np.int64),
                    np.ascontiguousarray(q_start, dtype=np.float64),
                    np.ascontiguousarray(q_end, dtype=np.float64),
                    np.ascontiguousarray(q_ident, dtype=np.int64), longest, out)
    return out
