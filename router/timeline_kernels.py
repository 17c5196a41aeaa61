"""The compiled passes of :mod:`shoal.router.timeline`: commit, group, row sums and queries.

Cumulative weights are double-doubles: a value is the unevaluated sum ``hi + lo`` kept by
error-free additions (Knuth's two-sum), so a prefix of millions of terms loses nothing a
pairwise sum of the few overlapping terms would keep.
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = dict(cache=True, nogil=True)


@numba.njit(inline="always")
def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@numba.njit(inline="always")
def _dd_add(hi, lo, x):
    """``(hi, lo) + x`` as a normalised double-double."""
    s, e = _two_sum(hi, x)
    e += lo
    t = s + e
    return t, e - (t - s)


@numba.njit(inline="always")
def _dd_sub(ah, al, bh, bl):
    """``(ah, al) − (bh, bl)``."""
    s, e = _two_sum(ah, -bh)
    e += al - bl
    t = s + e
    return t, e - (t - s)


@numba.njit(**_JIT)
def cursors_before(key, alt, same, lo, hi, cursor, now, strict, new):
    """Move each batch's end mark ``new[b]`` past its entries before ``now``; returns how many.

    ``new[b]`` is batch b's first entry with ``key ≥ now`` (or ``> now`` if not strict),
    searched from ``cursor[b]``; a batch with ``same[b]`` reads ``alt`` instead of ``key`` (its
    order by end is its order by start: its by-end columns are not kept). Batch b's entries
    ``[lo[b], hi[b])`` are sorted by that key; ``cursor[b]`` is the first not yet taken.
    """
    count = 0
    for b in range(lo.size):
        values = alt if same[b] else key
        a, z = cursor[b], hi[b]
        while a < z:
            mid = (a + z) // 2
            if values[mid] < now or (not strict and values[mid] == now):
                a = mid + 1
            else:
                z = mid
        new[b] = a
        count += a - cursor[b]
    return count


@numba.njit(**_JIT)
def commit_grouped(node, alt_node, same, cursor, new, width, cols, alts, out_node, outs, at):
    """Copy the entries ``[cursor[b], new[b])`` of every batch b to the committed columns.

    From index ``at``, grouped by node (stably: by batch, then in each batch's order); the
    cursors move to ``new``. ``cols`` are the pending columns besides ``node`` and ``outs``
    the committed ones, in the same order, all as 64-bit words (float columns viewed as int64:
    a copy of the bits); a batch with ``same[b]`` reads ``alt_node`` and ``alts`` instead (see
    :func:`cursors_before`). The pending entries are read in order, batch by batch; only the
    committed run (a tick's entries) is written out of order, so the pass streams through the
    large pending columns instead of gathering from them.
    """
    first = np.zeros(width + 1, np.int64)
    count = 0
    for b in range(cursor.size):
        count += new[b] - cursor[b]
        nodes = alt_node if same[b] else node
        for i in range(cursor[b], new[b]):
            first[nodes[i] + 1] += 1
    first[0] = at
    for g in range(width):
        first[g + 1] += first[g]
    dest = np.empty(count, np.int64)  # where each entry goes, in reading order
    j = 0
    for b in range(cursor.size):
        nodes = alt_node if same[b] else node
        for i in range(cursor[b], new[b]):
            g = nodes[i]
            dest[j] = first[g]
            first[g] += 1
            out_node[dest[j]] = g
            j += 1
    for c in range(len(cols)):  # column by column: one tuple look-up each
        col, alt, out = cols[c], alts[c], outs[c]
        j = 0
        for b in range(cursor.size):
            values = alt if same[b] else col
            for i in range(cursor[b], new[b]):
                out[dest[j]] = values[i]
                j += 1
    for b in range(cursor.size):
        cursor[b] = new[b]


@numba.njit(**_JIT)
def node_offsets(node, width, base):
    """``base +`` the offsets of each node's entries in ``node`` (grouped): ``width + 1`` values."""
    off = np.zeros(width + 1, np.int64)
    for k in range(node.size):
        off[node[k] + 1] += 1
    off[0] = base
    for g in range(width):
        off[g + 1] += off[g]
    return off


@numba.njit(**_JIT)
def add_by_node(row, plane, node, weight):
    """``row[node[k], plane:plane + 2] += weight[k]`` (a double-double) for every k."""
    for k in range(node.size):
        g = node[k]
        row[g, plane], row[g, plane + 1] = _dd_add(row[g, plane], row[g, plane + 1], weight[k])


@numba.njit(**_JIT)
def first_live(hi, cs, ce, head):
    """The first batch from ``head`` whose entries are not all committed both ways."""
    b = head
    while b < hi.size and cs[b] == hi[b] and ce[b] == hi[b]:
        b += 1
    return b


@numba.njit(inline="always")
def _node_range(node, a, b, g):
    """``[lo, hi)`` of the entries equal to ``g`` in ``node[a:b]`` (sorted)."""
    lo, hi = a, b
    while lo < hi:
        mid = (lo + hi) // 2
        if node[mid] < g:
            lo = mid + 1
        else:
            hi = mid
    first = lo
    hi = b
    while lo < hi:
        mid = (lo + hi) // 2
        if node[mid] <= g:
            lo = mid + 1
        else:
            hi = mid
    return first, lo


@numba.njit(inline="always")
def _locate(f, off, run_row, row_run, rows, offs, plane, node, w, g, t, strict):
    """``W_g`` over the committed runs wholly before ``t``, and g's entries in the run holding it.

    Returns ``(hi, lo, s, e)``: the sum (a double-double) of node g's weights in the runs
    before the run holding ``t``, and the range ``[s, e)`` of g's entries in that run, which
    the caller adds where ``time < t`` (strict) or ``time ≤ t``. Run i holds times in
    ``[f[i−1], f[i])`` (strict: starts) or ``(f[i−1], f[i]]`` (ends).
    """
    last = f.size - 1
    a, z = 0, f.size  # the run holding t: first f > t (strict) or f >= t
    while a < z:
        mid = (a + z) // 2
        if f[mid] < t or (strict and f[mid] == t):
            a = mid + 1
        else:
            z = mid
    if a == 0:  # older than the oldest run kept: seen from there on
        return rows[0, g, plane], rows[0, g, plane + 1], 0, 0
    full = last if a > last else a - 1
    k = run_row[full]
    hi, lo = rows[k, g, plane], rows[k, g, plane + 1]
    for i in range(row_run[k] + 1, full + 1):
        s, e = _node_range(node, off[i - 1], off[i], g)
        for j in range(s, e):
            hi, lo = _dd_add(hi, lo, w[j])
    s = e = 0
    if a <= last:
        k = run_row[a]
        if row_run[k] == a:  # the run has a row: its node groups are indexed
            s, e = offs[k, plane // 2, g], offs[k, plane // 2, g + 1]
        else:
            s, e = _node_range(node, off[a - 1], off[a], g)
    return hi, lo, s, e


@numba.njit(**_JIT)
def _pairwise(f, off, node, start, end, w, ident, longest, g, q0, q1, qid, eps):
    """The pairwise sum over node g's committed entries (for queries of at most 2ε)."""
    total = 0.0
    for i in range(1, f.size):
        if f[i] <= q0 - longest - 1e-6 or f[i - 1] >= q1 - eps:
            continue
        s, e = _node_range(node, off[i - 1], off[i], g)
        for j in range(s, e):
            if start[j] < q1 - eps and end[j] > q0 + eps and ident[j] != qid:
                total += w[j]
    return total


_MATCH_CAP = 64  # a node's entries in one run (a tick's receptions): ~10 at 1000 agents


@numba.njit(inline="always")
def _matching(time, w, s, e, t, strict, buf):
    """``w[j]`` of the entries ``j`` in ``[s, e)`` with ``time[j] < t`` (strict) or ``≤ t``.

    Into ``buf``, in order; returns how many, or −1 if more than ``buf`` holds. Every entry
    is stored and the count moves on only for those that count: no branch on them.
    """
    if e - s > buf.size:
        return -1
    m = 0
    for j in range(s, e):
        buf[m] = w[j]
        m += (time[j] < t) | ((not strict) & (time[j] == t))
    return m


@numba.njit(inline="always")
def _in_place(s_start, s_w, sa, ea, ta, e_end, e_w, sb, eb, tb, ah, al, bh, bl):
    """The two partial sums read in place (more entries than :func:`_matching`'s buffers)."""
    for j in range(max(ea - sa, eb - sb)):
        if sa + j < ea and s_start[sa + j] < ta:
            ah, al = _dd_add(ah, al, s_w[sa + j])
        if sb + j < eb and e_end[sb + j] <= tb:
            bh, bl = _dd_add(bh, bl, e_w[sb + j])
    return ah, al, bh, bl


@numba.njit(**_JIT)
def by_node(node, width):
    """The indices of ``node`` grouped by node (stably), nodes outside ``[0, width)`` last.

    A counting sort: queries taken in this order read one node's rows and entries one after
    another while they are in cache, instead of jumping across the timeline per query.
    """
    first = np.zeros(width + 2, np.int64)
    for k in range(node.size):
        g = node[k] if 0 <= node[k] < width else width
        first[g + 1] += 1
    for g in range(width + 1):
        first[g + 1] += first[g]
    order = np.empty(node.size, np.int64)
    for k in range(node.size):
        g = node[k] if 0 <= node[k] < width else width
        order[first[g]] = k
        first[g] += 1
    return order


@numba.njit(**_JIT)
def overlap_queries(f, s_off, run_row, row_run, rows, offs, s_node, s_start, s_end, s_w, s_ident,
                    e_off, e_node, e_end, e_w, longest, q_node, q_start, q_end, q_ident, q_own,
                    eps, order, out):
    """``out[q]`` for each ``q`` in ``order``: committed weight at ``q_node[q]`` overlapping.

    The query's own weight is left out; each query is computed on its own, so any order (and
    any split over threads) gives the same values.
    """
    width = rows.shape[1]
    buf_a, buf_b = np.empty(_MATCH_CAP), np.empty(_MATCH_CAP)
    for i in range(order.size):
        q = order[i]
        g = q_node[q]
        if g < 0 or g >= width:
            out[q] = 0.0
            continue
        q0, q1 = q_start[q], q_end[q]
        if q1 - q0 <= 2.0 * eps:
            out[q] = _pairwise(f, s_off, s_node, s_start, s_end, s_w, s_ident, longest, g, q0,
                               q1, q_ident[q], eps)
            continue
        ta, tb = q1 - eps, q0 + eps  # W_g[start < ta] − W_g[end ≤ tb]
        ah, al, sa, ea = _locate(f, s_off, run_row, row_run, rows, offs, 0, s_node, s_w, g, ta,
                                 True)
        bh, bl, sb, eb = _locate(f, e_off, run_row, row_run, rows, offs, 2, e_node, e_w, g, tb,
                                 False)
        # the partial runs' entries that count, gathered without branches (whether an entry
        # counts is a coin toss to the branch predictor); their two chains of dependent
        # double-double additions in one loop, so they overlap: each the same additions in the
        # same order as one at a time, so the same bits
        ma = _matching(s_start, s_w, sa, ea, ta, True, buf_a)
        mb = _matching(e_end, e_w, sb, eb, tb, False, buf_b)
        if ma < 0 or mb < 0:  # more entries than the buffers hold: read them in place
            ah, al, bh, bl = _in_place(s_start, s_w, sa, ea, ta, e_end, e_w, sb, eb, tb, ah, al,
                                       bh, bl)
            ma = mb = 0
        for j in range(max(ma, mb)):
            if j < ma:
                ah, al = _dd_add(ah, al, buf_a[j])
            if j < mb:
                bh, bl = _dd_add(bh, bl, buf_b[j])
        hi, lo = _dd_sub(ah, al, bh, bl)
        hi, lo = _dd_add(hi, lo, -q_own[q])
        out[q] = max(hi + lo, 0.0)
