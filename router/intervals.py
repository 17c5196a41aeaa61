"""Sums over time intervals grouped by node: the intervals of node g that overlap [t0, t1].

Used for interference (receptions at the same receiver overlapping in time) and half-duplex
(the receiver's own transmissions overlapping a reception). One compiled pass: intervals are
bucketed by group and sorted by start; each query binary-searches its bucket for the
candidates whose start lies in ``[t0 − longest, t1)`` and keeps those with ``end > t0``.
``tests/reference/intervals.py`` is the vectorised numpy definition the tests compare it with.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

EPSILON_S = 1e-9


@numba.njit(cache=True, nogil=True)
def _overlap_kernel(group, start, end, weight, ident, q_group, q_start, q_end, q_ident,
                    longest, out):
    # bucket the intervals by group (counting sort), sort each bucket by start, then for each
    # query binary-search its bucket and scan the candidates that start before it ends
    n_groups = max(group.max(), q_group.max()) + 1
    first = np.zeros(n_groups + 1, np.int64)
    for k in range(group.size):
        first[group[k] + 1] += 1
    for g in range(n_groups):
        first[g + 1] += first[g]
    fill = first[:-1].copy()
    order = np.empty(group.size, np.int64)
    for k in range(group.size):
        order[fill[group[k]]] = k
        fill[group[k]] += 1
    starts = np.empty(group.size)
    for g in range(n_groups):
        lo, hi = first[g], first[g + 1]
        if hi - lo > 1:
            bucket = order[lo:hi]
            order[lo:hi] = bucket[np.argsort(start[bucket], kind="mergesort")]
        for i in range(lo, hi):
            starts[i] = start[order[i]]
    for q in range(q_group.size):
        g = q_group[q]
        lo, hi = first[g], first[g + 1]
        lo_t = q_start[q] - longest - 1e-6
        while lo < hi:  # first start >= lo_t
            mid = (lo + hi) // 2
            if starts[mid] < lo_t:
                lo = mid + 1
            else:
                hi = mid
        total = 0.0
        i = lo
        stop = first[g + 1]
        while i < stop and starts[i] < q_end[q] - EPSILON_S:
            k = order[i]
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
    """For each query, the summed ``weight`` of intervals of the same group that overlap it.

    Intervals overlap a query when ``start < q_end − ε`` and ``end > q_start + ε`` with
    ``ε = 1 ns`` (back-to-back frames of one modem touch but do not overlap, whatever the
    rounding); an interval whose ``ident`` equals the query's ``q_ident`` (the same
    transmission) is left out.
    """
    out = np.zeros(q_group.size)
    if group.size == 0 or q_group.size == 0:
        return out

    def f64(x):
        return np.ascontiguousarray(x, dtype=np.float64)

    def i64(x):
        return np.ascontiguousarray(x, dtype=np.int64)

    start, end = f64(start), f64(end)
    _overlap_kernel(i64(group), start, end, f64(weight), i64(ident), i64(q_group), f64(q_start),
                    f64(q_end), i64(q_ident), float((end - start).max()), out)
    return out
