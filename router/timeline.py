"""Per-node interval sums by prefix sums: the summed weight at node g overlapping [t0, t1].

Interference at a receiver is the power of the other receptions overlapping a reception in
time, half-duplex whether the receiver's own modem sent during it. Summed pairwise that costs
a step per overlapping reception, hundreds each at 1000 agents. Here it is a difference of
two prefix sums over the node's intervals, one by start and one by end::

    W_g[start < t1 − ε, end > t0 + ε] = W_g[start < t1 − ε] − W_g[end ≤ t0 + ε]

(for a query longer than 2ε, an interval that ended by t0 + ε started before t1 − ε), with
ε = 1 ns as in :func:`shoal.router.intervals.overlap_sums`, which defines the sum (and is the
pairwise computation the tests compare with).

Layout. Intervals are added as they are transmitted (:meth:`Timeline.add`), each batch sorted by
start and by end (a batch whose order by end is its order by start, its intervals all as long,
keeps only the first: the commit reads it for both). :meth:`Timeline.advance` moves the frontier
to ``now``: the intervals that started (ended) before it are committed as one *run*, grouped by
node. A *row* holds every node's cumulative weight up to a run's frontier; one is taken when a
node has had one entry on average since the last, or every few runs, so rows cost memory in
proportion to the entries. A prefix query finds the run holding its time (binary search over the
frontiers), starts from the last row before it and adds node g's entries of the runs after
(found by the offsets kept with a run's row, else by a binary search): O(log k) per query, O(k
log k) per receiver for its k intervals. The passes are compiled
(:mod:`shoal.router.timeline_kernels`); cumulative sums are double-double, since a prefix over
an hour of receptions is large and the difference of two must be exact to the rounding of the
result, as a pairwise sum is, or an SINR at a threshold could be decided differently.

Two cases are summed pairwise: an interval added with its start before the frontier (a frame
that reached the router later than the settle delay allows) cannot enter the committed runs
and is kept aside for :func:`~shoal.router.intervals.overlap_sums`; a query of at most 2ε (a
frame of zero bits) is summed over its node's run entries directly.

:meth:`Timeline.forget` drops runs before a horizon (amortised: once half of them can go); a
query older than the oldest run kept sees the intervals from there on only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shoal.router import parallel
from shoal.router import timeline_kernels as tk
from shoal.router.intervals import EPSILON_S, overlap_sums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

RUNS_PER_ROW = 8
"""At most this many runs between two rows (the runs a prefix query may scan)."""


class Columns:
    """Named growable 1-D columns (amortised append; ``drop_front`` moves rows to the front)."""

    def __init__(self, **dtypes: type) -> None:
        self.cols = {k: np.empty(256, dtype=d) for k, d in dtypes.items()}
        self.size = 0

    def append(self, **arrays: np.ndarray | tuple[np.ndarray, np.ndarray]) -> int:
        """Append equal-length arrays; returns the index of the first appended row.

        A value ``(source, index)`` appends ``source[index]``, taken straight into place.
        """
        first = next(iter(arrays.values()))
        n = len(first[1] if isinstance(first, tuple) else first)
        at = self.grow(n)
        for k, v in arrays.items():
            if isinstance(v, tuple):  # "clip": the indices are valid; "raise" would buffer
                np.take(v[0], v[1], out=self.cols[k][at : at + n], mode="clip")
            else:
                self.cols[k][at : at + n] = v
        return at

    def append_row(self, **values: float) -> None:
        """Append one row of scalars (no arrays built: a run, a batch, a row each tick)."""
        at = self.grow(1)
        for k, v in values.items():
            self.cols[k][at] = v

    def grow(self, n: int) -> int:
        """Make room for ``n`` rows at the end, counted as filled; returns the first one's index.

        The caller fills them (a compiled pass writes into ``cols`` in place). Capacity grows
        fourfold: a timeline filling up in a run's first seconds copies itself a third as
        often as by doubling, and the capacity not yet written is address space, not memory.
        """
        cap = next(iter(self.cols.values())).size
        if self.size + n > cap:
            cap = max(4 * cap, self.size + n)
            for k, col in self.cols.items():
                grown = np.empty(cap, dtype=col.dtype)
                grown[: self.size] = col[: self.size]
                self.cols[k] = grown
        at = self.size
        self.size += n
        return at

    def drop_front(self, k: int) -> None:
        for col in self.cols.values():
            col[: self.size - k] = col[k : self.size].copy()
        self.size -= k

    def keep(self, mask: np.ndarray) -> None:
        n = int(mask.sum())
        for col in self.cols.values():
            col[:n] = col[: self.size][mask]
        self.size = n

    def __getitem__(self, name: str) -> np.ndarray:
        return self.cols[name][: self.size]


def _ascending(x: np.ndarray) -> bool:
    return bool(np.all(x[1:] >= x[:-1]))


def _words(cols, *names: str) -> tuple[np.ndarray, ...]:
    """Columns as 64-bit words (the bits of a float column), for the compiled commit."""
    return tuple(cols[k].view(np.int64) for k in names)


def sort_batch(node: IntArray, start: FloatArray, end: FloatArray, weight: FloatArray,
               ident: IntArray) -> dict[str, tuple[np.ndarray, IntArray]]:
    """A batch's pending columns as ``(values, order)``: by start, and (``e_*``) by end."""
    by_start = np.argsort(start)  # ties in any order: they change no sum beyond rounding
    by_end = by_start if _ascending(end[by_start]) else np.argsort(end)
    return dict(node=(node, by_start), start=(start, by_start), end=(end, by_start),
                w=(weight, by_start), ident=(ident, by_start), e_node=(node, by_end),
                e_end=(end, by_end), e_w=(weight, by_end))


def _same_order(cols: dict) -> bool:
    """Whether :func:`sort_batch`'s columns by end are its columns by start (the same order)."""
    order = cols["e_node"]
    return isinstance(order, tuple) and order[1] is cols["node"][1]


class Timeline:
    """Intervals per node and the frontier up to which they are committed (see the module)."""

    def __init__(self) -> None:
        self.frontier = -np.inf
        self.longest = 0.0
        self.width = 0  # nodes per row
        # not yet committed: batch b's entries at [lo, hi), by start (node..ident) and by end (e_*)
        self.pending = Columns(node=np.int64, start=np.float64, end=np.float64, w=np.float64,
                                ident=np.int64, e_node=np.int64, e_end=np.float64,
                                e_w=np.float64)
        # same: the batch's order by end is its order by start, so its e_* are not written
        self.batches = Columns(lo=np.int64, hi=np.int64, cs=np.int64, ce=np.int64, same=np.int64)
        self.live = 0  # the first batch not wholly committed
        # committed: run i's entries at [s_off[i-1], s_off[i]) (starts) and e_off (ends), by node
        self.s = Columns(node=np.int64, start=np.float64, end=np.float64, w=np.float64,
                          ident=np.int64)
        self.e = Columns(node=np.int64, end=np.float64, w=np.float64)
        self.runs = Columns(f=np.float64, s_off=np.int64, e_off=np.int64, row=np.int64)
        self.runs.append_row(f=-np.inf, s_off=0, e_off=0, row=0)
        self.rows = np.zeros((4, 0, 4))  # (row, node, [start hi, lo, end hi, lo]): a query
        # reads its node's four sums from one cache line
        self.offs = np.zeros((4, 2, 1), np.int64)  # (row, [starts, ends], node): its run's groups
        self.row_run = Columns(run=np.int64, f=np.float64)  # the run each row was taken at
        self.row_run.append_row(run=0, f=-np.inf)  # row 0: the base
        self.since_row = 0  # entries committed since the last row
        self.late = Columns(node=np.int64, start=np.float64, end=np.float64, w=np.float64,
                             ident=np.int64)

    # -- adding --------------------------------------------------------------------------------

    def add(self, node: IntArray, start: FloatArray, end: FloatArray, weight: FloatArray,
            ident: IntArray, ready: dict | None = None) -> np.ndarray:
        """Add intervals; returns which were late (before the frontier: summed pairwise).

        ``ready``: :func:`sort_batch` of the same intervals (or those columns gathered), taken
        beforehand (on another thread); used when none is late.
        """
        node = np.asarray(node, np.int64)
        start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
        weight, ident = np.asarray(weight, np.float64), np.asarray(ident, np.int64)
        late = (start < self.frontier) | (end <= self.frontier)
        if late.any():
            self.late.append(node=node[late], start=start[late], end=end[late], w=weight[late],
                             ident=ident[late])
            node, start, end, weight, ident = (a[~late] for a in (node, start, end, weight, ident))
            ready = None
        if node.size == 0:
            return late
        self.longest = max(self.longest, float((end - start).max()))
        self._widen(int(node.max()) + 1)
        cols = ready or sort_batch(node, start, end, weight, ident)
        same = _same_order(cols)
        if same:  # the by-end columns would repeat the by-start ones: the commit reads those
            cols = {k: v for k, v in cols.items() if not k.startswith("e_")}
        lo = self.pending.append(**cols)
        self.batches.append_row(lo=lo, hi=lo + node.size, cs=lo, ce=lo, same=int(same))
        return late

    def add_ahead(self, cols: dict[str, tuple[np.ndarray, IntArray]]) -> bool:
        """:meth:`add` of :func:`sort_batch`'s ``cols`` on the thread that commits, if it may.

        Only while another thread may query: the batch is added when none of it is late (its
        columns go to the pending batches, which no query reads) and it needs no wider rows
        (which a query may be reading); returns whether it was added.
        """
        node, start, end = cols["node"][0], cols["start"][0], cols["end"][0]
        if node.size == 0 or node.dtype != np.int64 or int(node.max()) >= self.width:
            return False
        if not (start.min() >= self.frontier and end.min() > self.frontier):
            return False
        self.add(node, start, end, cols["w"][0], cols["ident"][0], cols)
        return True

    def _widen(self, width: int) -> None:
        if width > self.width:
            width = max(width, 2 * self.width)
            rows = np.zeros((self.rows.shape[0], width, 4))
            rows[:, : self.width] = self.rows
            offs = np.empty(self.offs.shape[:2] + (width + 1,), np.int64)
            offs[:, :, : self.width + 1] = self.offs
            offs[:, :, self.width + 1 :] = self.offs[:, :, -1:]  # new nodes: no entries
            self.rows, self.offs, self.width = rows, offs, width

    # -- committing ----------------------------------------------------------------------------

    def advance(self, now: float) -> None:
        """Commit every interval that started (ended) before ``now`` as one run."""
        if not now > self.frontier:
            return
        b, p, live = self.batches, self.pending, self.live
        if live == b.size:  # nothing pending: the last run reaches the new frontier
            self._extend(now)
            return
        lo, hi = b["lo"][live:], b["hi"][live:]
        s_new, e_new = np.empty_like(lo), np.empty_like(lo)
        same = b["same"][live:]
        s_count = tk.cursors_before(p["start"], p["start"], same, lo, hi, b["cs"][live:], now,
                                    True, s_new)
        e_count = tk.cursors_before(p["e_end"], p["end"], same, lo, hi, b["ce"][live:], now,
                                    False, e_new)
        if s_count == 0 and e_count == 0:
            self._extend(now)
            return
        at = self.s.grow(s_count)
        s_cols = _words(p, "start", "end", "w", "ident")
        tk.commit_grouped(p["node"], p["node"], same, b["cs"][live:], s_new, self.width,
                          s_cols, s_cols, self.s.cols["node"],
                          _words(self.s.cols, "start", "end", "w", "ident"), at)
        at = self.e.grow(e_count)
        tk.commit_grouped(p["e_node"], p["node"], same, b["ce"][live:], e_new, self.width,
                          _words(p, "e_end", "e_w"), _words(p, "end", "w"), self.e.cols["node"],
                          _words(self.e.cols, "end", "w"), at)
        self.frontier = now
        self.since_row += s_count + e_count
        run = self.runs.size
        row = self.row_run.size - 1
        if self.since_row >= self.width or run - self.row_run["run"][-1] >= RUNS_PER_ROW:
            row = self._take_row(run)
        self.runs.append_row(f=now, s_off=self.s.size, e_off=self.e.size, row=row)
        self._drop_committed_batches()

    def _extend(self, now: float) -> None:
        """Move the last run's frontier to ``now`` (nothing started or ended in between)."""
        self.frontier = now
        self.runs["f"][-1] = now
        if self.row_run["run"][-1] == self.runs.size - 1:
            self.row_run["f"][-1] = now

    def _take_row(self, run: int) -> int:
        """A row at ``run`` (about to be appended): the last row plus every entry since."""
        last = self.row_run.size - 1
        first_s = int(self.runs["s_off"][self.row_run["run"][last]])
        first_e = int(self.runs["e_off"][self.row_run["run"][last]])
        row = self.rows[last].copy()
        tk.add_by_node(row, 0, self.s["node"][first_s:], self.s["w"][first_s:])
        tk.add_by_node(row, 2, self.e["node"][first_e:], self.e["w"][first_e:])
        if last + 1 >= self.rows.shape[0]:
            for name in ("rows", "offs"):
                old = getattr(self, name)
                grown = np.zeros((2 * (last + 1),) + old.shape[1:], old.dtype)
                grown[: last + 1] = old[: last + 1]
                setattr(self, name, grown)
        self.rows[last + 1] = row
        for plane, (col, off) in enumerate(((self.s, "s_off"), (self.e, "e_off"))):
            first = int(self.runs[off][-1])  # the run's own entries, grouped by node
            self.offs[last + 1, plane] = tk.node_offsets(col["node"][first:], self.width, first)
        self.row_run.append_row(run=run, f=self.frontier)
        self.since_row = 0
        return last + 1

    def _drop_committed_batches(self) -> None:
        b = self.batches
        self.live = tk.first_live(b["hi"], b["cs"], b["ce"], self.live)
        if self.live * 2 > b.size >= 64:
            dead = int(b["lo"][self.live]) if self.live < b.size else self.pending.size
            b.drop_front(self.live)
            self.pending.drop_front(dead)
            for k in ("lo", "hi", "cs", "ce"):
                b[k][:] -= dead
            self.live = 0

    # -- forgetting ----------------------------------------------------------------------------

    def forget(self, horizon: float) -> None:
        """Drop the runs before ``horizon`` and the late intervals that ended before it.

        The base becomes the last row taken at or before the horizon, once that would drop at
        least half the runs kept.
        """
        lt = self.late
        if lt.size and (lt["end"] < horizon).sum() * 2 > lt.size:
            lt.keep(lt["end"] >= horizon)
        k = int(self.row_run["f"].searchsorted(horizon, side="right")) - 1
        if k <= 0 or self.row_run["run"][k] * 2 < self.runs.size:
            return
        base = int(self.row_run["run"][k])
        r = self.runs
        s_dead, e_dead = int(r["s_off"][base]), int(r["e_off"][base])
        self.s.drop_front(s_dead)
        self.e.drop_front(e_dead)
        r.drop_front(base)
        r["s_off"][:] -= s_dead
        r["e_off"][:] -= e_dead
        r["row"][:] -= k
        kept = self.row_run.size - k
        self.rows[:kept] = self.rows[k : k + kept].copy()
        self.offs[:kept] = self.offs[k : k + kept] - np.array([s_dead, e_dead])[:, None]
        self.row_run.drop_front(k)
        self.row_run["run"][:] -= base

    # -- querying ------------------------------------------------------------------------------

    def overlap(self, q_node: IntArray, q_start: FloatArray, q_end: FloatArray,
                q_ident: IntArray, q_own: FloatArray) -> FloatArray:
        """Summed weight of the intervals at ``q_node`` overlapping each query (see the module).

        ``q_own`` is the weight of the query's own interval (same ident) when it was added and
        not late, else 0: it is left out, as ``overlap_sums`` leaves out an equal ident.
        Queries must end by the frontier.
        """
        q_node = np.asarray(q_node, np.int64)
        q_start, q_end = np.asarray(q_start, np.float64), np.asarray(q_end, np.float64)
        q_ident = np.asarray(q_ident, np.int64)
        out = np.zeros(q_node.size)
        if q_node.size == 0:
            return out
        r, s, e = self.runs, self.s, self.e
        q_own = np.asarray(q_own, np.float64)
        state = (r["f"], r["s_off"], r["row"], self.row_run["run"], self.rows, self.offs,
                 s["node"], s["start"], s["end"], s["w"], s["ident"], r["e_off"], e["node"],
                 e["end"], e["w"], self.longest)

        order = tk.by_node(q_node, self.width)  # a node's queries one after another

        def run(lo: int, hi: int) -> None:  # queries are independent: chunks on threads
            tk.overlap_queries(*state, q_node, q_start, q_end, q_ident, q_own, EPSILON_S,
                               order[lo:hi], out)

        parallel.chunked(run, q_node.size)
        if self.late.size:
            lt = self.late
            out += overlap_sums(lt["node"], lt["start"], lt["end"], lt["w"], lt["ident"],
                                q_node, q_start, q_end, q_ident)
        return out
