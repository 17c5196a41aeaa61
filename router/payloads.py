"""The payloads of transmitted frames, kept until every addressed reception of them is decided.

A frame's payload is needed when one of its receptions is delivered; a broadcast at 1000
agents has 999 receptions, decided over a few ticks as their last bits arrive. The count of
receptions still to decide is kept per transmission serial in one array per medium (serials
are consecutive), so a tick's decisions are counted off in one vectorised pass instead of one
dictionary update per frame, and a payload is dropped as soon as its count reaches zero.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]


class _Counts:
    """Addressed receptions still to decide, per serial from ``base`` (one medium)."""

    def __init__(self) -> None:
        self.base = 0
        self.left = np.zeros(256, np.int64)
        self.size = 0  # serials base .. base + size - 1 are covered

    def set(self, serials: IntArray, counts: IntArray) -> None:
        end = int(serials.max()) + 1 - self.base
        if end > self.left.size:
            self._compact()
            end = int(serials.max()) + 1 - self.base
            if end > self.left.size:
                grown = np.zeros(max(2 * self.left.size, end), np.int64)
                grown[: self.size] = self.left[: self.size]
                self.left = grown
        self.left[serials - self.base] = counts
        self.size = max(self.size, end)

    def count_off(self, serials: IntArray) -> IntArray:
        """Take the decided ``serials`` (with repeats) off; returns the serials now done."""
        if serials.size <= 32:  # a small swarm's tick: a few Python steps beat array passes
            done = []
            for serial in serials.tolist():
                self.left[serial - self.base] -= 1
                if self.left[serial - self.base] == 0:
                    done.append(serial)
            return np.array(done, np.int64)
        first = int(serials.min())
        counts = np.bincount(serials - first)
        seg = self.left[first - self.base : first - self.base + counts.size]
        seg -= counts
        return np.flatnonzero((counts > 0) & (seg == 0)) + first

    def _compact(self) -> None:
        """Drop the leading serials with nothing left (all their receptions decided)."""
        live = np.flatnonzero(self.left[: self.size])
        k = int(live[0]) if live.size else self.size
        if k:
            self.left[: self.size - k] = self.left[k : self.size].copy()
            self.left[self.size - k : self.size] = 0
            self.base += k
            self.size -= k


class Payloads:
    """Payloads by ``(medium, serial)`` while some addressed reception of theirs is undecided."""

    def __init__(self) -> None:
        self.data: dict[tuple[str, int], bytes] = {}
        self._counts: dict[str, _Counts] = {}

    def file(self, medium: str, serials: IntArray, addressed: IntArray, data: list[bytes]) -> None:
        """Keep ``data[k]`` for serial ``serials[k]`` if it has receptions to decide."""
        counts = self._counts.setdefault(medium, _Counts())
        if serials.size:
            counts.set(serials, addressed)
        for serial, count, payload in zip(serials.tolist(), addressed.tolist(), data,
                                          strict=True):
            if count:
                self.data[(medium, serial)] = payload

    def get(self, medium: str, serial: int) -> bytes:
        return self.data[(medium, serial)]

    def decided(self, medium: str, serials: IntArray) -> None:
        """Count off a tick's decided receptions (their serials); drop the payloads done."""
        if serials.size == 0:
            return
        for serial in self._counts[medium].count_off(serials).tolist():
            del self.data[(medium, serial)]

    def __len__(self) -> int:
        return len(self.data)
