"""Addressed receptions not decided yet, in blocks sorted by end (:class:`OpenReceptions`).

The schedule (:mod:`shoal.router.schedule`) pushes every transmitted batch's addressed
receptions here and takes the ones whose last bit has arrived at each ``settle``; nothing
here scans the receptions in flight.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]


def _rows(fields: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, int]:
    """The float fields as rows of one array, the others as int64 rows, and the end's row."""
    floats = np.stack([v for v in fields.values() if v.dtype.kind == "f"])
    ints = np.stack([v.view(np.int64) if v.dtype.kind == "u" else v
                     for v in fields.values() if v.dtype.kind != "f"], dtype=np.int64)
    return floats, ints, _end_row(fields)


def _end_row(fields: dict[str, np.ndarray]) -> int:
    """Which of the float rows (in field order) holds ``end_s``."""
    return [k for k, v in fields.items() if v.dtype.kind == "f"].index("end_s")


def _sorted_block(floats: np.ndarray, ints: np.ndarray, end_row: int) -> list:
    order = np.argsort(floats[end_row])  # ties: any order (settle sorts its decisions)
    floats, ints = floats.take(order, axis=1), ints.take(order, axis=1)
    return [floats, ints, floats[end_row], 0]


def _gathered_block(fields: dict[str, np.ndarray], order: IntArray) -> list:
    """The block of :func:`_sorted_block` for the fields taken in ``order`` (sorted by end)."""
    floats = [v for v in fields.values() if v.dtype.kind == "f"]
    ints = [v for v in fields.values() if v.dtype.kind != "f"]
    f_rows = np.empty((len(floats), order.size))
    i_rows = np.empty((len(ints), order.size), np.int64)
    for rows, cols in ((f_rows, floats), (i_rows, ints)):
        for r, v in enumerate(cols):
            v = v.view(np.int64) if v.dtype.kind == "u" else v
            if v.dtype == rows.dtype:
                np.take(v, order, out=rows[r], mode="clip")  # valid indices: unbuffered
            else:
                rows[r] = v[order]
    return [f_rows, i_rows, f_rows[_end_row(fields)], 0]


class OpenReceptions:
    """Addressed receptions not decided yet, in blocks sorted by end.

    A block holds the float fields as rows of one array and the others as rows of one int64
    array, so taking the due ones is a binary search and a slice per block: nothing scans the
    receptions in flight, and nothing is done per field and block. A small push is merged with
    the last block while that holds no more receptions still open (sizes double, as in a
    binary counter), so a small swarm keeps a handful of blocks, not one per tick of the
    flight time, and settle visits a handful; a large swarm's pushes stay blocks of their own.
    """

    MERGE_BELOW = 4096

    def __init__(self) -> None:
        self.blocks: list[list] = []  # [floats (F, n), ints (I, n), end_s (n,), first not taken]
        self.dtypes: dict[str, np.dtype] = {}
        self.count = 0

    def push(self, **fields: np.ndarray) -> None:
        n = len(fields["end_s"])
        if n == 0:
            return
        self.dtypes = {k: v.dtype for k, v in fields.items()}
        self.count += n
        if n >= self.MERGE_BELOW:  # a block of its own: gathered in one pass
            self.blocks.append(_gathered_block(fields, np.argsort(fields["end_s"])))
            return
        floats, ints, end_row = _rows(fields)
        while n < self.MERGE_BELOW and self.blocks and self._left(self.blocks[-1]) <= n:
            f, i, _, first = self.blocks.pop()
            floats = np.concatenate([f[:, first:], floats], axis=1)
            ints = np.concatenate([i[:, first:], ints], axis=1)
            n = floats.shape[1]
        self.blocks.append(_sorted_block(floats, ints, end_row))

    @classmethod
    def block(cls, fields: dict[str, np.ndarray], by_end: IntArray | None = None) -> tuple | None:
        """What :meth:`push` of ``fields`` would keep, built beforehand (on another thread).

        ``by_end``: an order of the fields by ``end_s``, when one is at hand (the timeline's
        sort of the same receptions), so they are gathered into the block's rows in one pass.
        ``None`` for a push small enough to merge with the last block.
        """
        if len(fields["end_s"]) < cls.MERGE_BELOW:
            return None
        if by_end is None:
            by_end = np.argsort(fields["end_s"])  # ties: any order (settle sorts its decisions)
        return {k: v.dtype for k, v in fields.items()}, _gathered_block(fields, by_end)

    def push_block(self, ready: tuple) -> None:
        """:meth:`push` of the fields ``ready`` was built from (by :meth:`block`)."""
        self.dtypes, block = ready
        self.blocks.append(block)
        self.count += block[2].size

    @staticmethod
    def _left(block: list) -> int:
        return block[2].size - block[3]

    def pop_due(self, now_s: float) -> dict[str, np.ndarray] | None:
        """The receptions whose last bit arrived by ``now_s``, removed from the queue."""
        floats, ints = [], []
        for block in self.blocks:
            k = int(block[2].searchsorted(now_s, side="right"))
            if k > block[3]:
                floats.append(block[0][:, block[3] : k])
                ints.append(block[1][:, block[3] : k])
                block[3] = k
        self.blocks = [b for b in self.blocks if b[3] < b[2].size]
        if not floats:
            return None
        rows = {"f": iter(np.concatenate(floats, axis=1)), "i": iter(np.concatenate(ints, axis=1))}
        due = {}
        for k, dtype in self.dtypes.items():
            if dtype.kind == "f":
                due[k] = next(rows["f"])
            else:
                row = next(rows["i"])
                due[k] = row.view(dtype) if dtype.kind == "u" else row.astype(dtype, copy=False)
        self.count -= due["end_s"].size
        return due
