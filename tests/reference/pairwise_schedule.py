"""The router's medium schedule with pairwise interference sums (the tests' reference).

This is how :class:`shoal.router.schedule.MediumSchedule` decided before its sums became
prefix sums over a timeline (:mod:`shoal.router.timeline`): every reception in flight kept in
columns, and each decision's interference and half-duplex summed over the receptions and
transmissions that overlap it, by :func:`shoal.router.intervals.overlap_sums` (itself tested
against :mod:`reference.intervals`). The tests drive both with the same trace and compare
every decision; ``bench/router.py`` times it as the baseline.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from shoal.router import links
from shoal.router.intervals import overlap_sums
from shoal.router.schedule import Decide, Decisions, Evaluate, empty_decisions

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_REC_FIELDS = tuple(links.Receptions.__dataclass_fields__)


class _Columns:
    """Growable columns of equal length (amortised appends, compaction on demand)."""

    def __init__(self) -> None:
        self.size = 0
        self.cols: dict[str, np.ndarray] = {}

    def append(self, **arrays: np.ndarray) -> None:
        n = len(next(iter(arrays.values())))
        need = self.size + n
        for name, values in arrays.items():
            col = self.cols.get(name)
            if col is None or col.shape[0] < need:
                grown = np.empty(max(need, 2 * (0 if col is None else col.shape[0]), 1024),
                                 dtype=values.dtype)
                if col is not None:
                    grown[: self.size] = col[: self.size]
                self.cols[name] = col = grown
            col[self.size : need] = values
        self.size = need

    def __getitem__(self, name: str) -> np.ndarray:
        return self.cols[name][: self.size]

    def keep(self, mask: NDArray[np.bool_]) -> None:
        k = int(mask.sum())
        for col in self.cols.values():
            col[:k] = col[: self.size][mask]
        self.size = k


class PairwiseSchedule:
    """``shoal.router.schedule.MediumSchedule`` as it was, summing interference pairwise."""

    def __init__(
        self,
        bit_rate: float,
        evaluate: Evaluate,
        decide: Decide,
        *,
        interference: bool,
        half_duplex: bool,
        longest_s: float,
    ) -> None:
        self.bit_rate = bit_rate
        self.evaluate = evaluate
        self.decide = decide
        self.interference = interference
        self.half_duplex = half_duplex
        self.longest_s = longest_s  # longest possible frame on the air
        self.modem_free_s: dict[int, float] = {}
        self.serial = 0
        self.rec = _Columns()  # Receptions fields + serial, sent, open, power
        self.tx = _Columns()  # src, start, end, serial of every transmission on the air

    # -- sending -----------------------------------------------------------------------------

    def transmit(
        self, tx: links.Transmissions, pos: FloatArray, alive: NDArray[np.bool_]
    ) -> tuple[IntArray, IntArray]:
        """Queue ``tx`` on the senders' modems and evaluate their receptions.

        Returns each transmission's serial number and how many addressed receptions it has
        (the deliveries still to decide).
        """
        start = tx.start_s.astype(np.float64).copy()
        duration = tx.bits / self.bit_rate
        for k in range(tx.size):  # a modem sends its frames one after another
            src = int(tx.src[k])
            start[k] = max(start[k], self.modem_free_s.get(src, -np.inf))
            self.modem_free_s[src] = start[k] + duration[k]
        queued = links.Transmissions(tx.src, tx.frame, tx.dst, tx.bits, start)
        serial = self.serial + np.arange(tx.size, dtype=np.int64)
        self.serial += tx.size
        rec = self.evaluate(queued, pos, alive)
        self.rec.append(
            **{f: getattr(rec, f) for f in _REC_FIELDS}, serial=serial[rec.tx],
            sent=start[rec.tx], open=rec.addressed.copy(), power=10.0 ** (rec.snr_db / 10.0),
        )  # fmt: skip
        self.tx.append(src=tx.src.astype(np.int64), start=start, end=start + duration,
                       serial=serial)
        addressed = np.bincount(rec.tx[rec.addressed], minlength=tx.size).astype(np.int64)
        return serial, addressed

    # -- deciding ----------------------------------------------------------------------------

    def settle(self, now_s: float) -> Decisions:
        """Decide the addressed receptions complete by ``now_s``; forget what cannot matter."""
        r = self.rec
        if r.size == 0:
            return empty_decisions()
        due = np.flatnonzero(r["open"] & (r["end_s"] <= now_s))
        if due.size == 0:
            self._prune(now_s)
            return empty_decisions()
        d = links.Receptions(**{f: r[f][due] for f in _REC_FIELDS})
        serial_due = r["serial"][due]
        if self.interference:
            interference = self._interference(d, serial_due)
        else:
            interference = np.zeros(due.size)
        outcome, snr = self.decide(d, interference)
        if self.half_duplex:
            t = self.tx
            busy = overlap_sums(
                t["src"], t["start"], t["end"], np.ones(t.size), t["serial"],
                d.dst, d.start_s, d.end_s, np.full(due.size, -1),
            )  # fmt: skip
            outcome = np.where(busy > 0, links.HALF_DUPLEX, outcome).astype(np.int8)
        r["open"][due] = False
        order = np.lexsort((d.frame, d.src, d.dst, d.end_s))
        out = Decisions(
            serial=serial_due[order], src=d.src[order], dst=d.dst[order],
            frame=d.frame[order], time_sent=r["sent"][due][order], time=d.end_s[order],
            outcome=outcome[order], snr_db=snr[order], level_db=d.level_db[order],
            bits=d.bits[order], key=d.key[order],
        )  # fmt: skip
        self._prune(now_s)
        return out

    def _interference(self, d: links.Receptions, serial_due: IntArray) -> FloatArray:
        """Summed power (relative to noise) of receptions overlapping each due one."""
        r = self.rec
        dst, start, end = r["dst"], r["start_s"], r["end_s"]
        window = (start < d.end_s.max()) & (end > d.start_s.min())
        receivers = np.zeros(int(max(dst.max(), d.dst.max())) + 1, dtype=bool)
        receivers[d.dst] = True
        cand = np.flatnonzero(window & receivers[dst])
        return overlap_sums(
            dst[cand], start[cand], end[cand], r["power"][cand], r["serial"][cand],
            d.dst, d.start_s, d.end_s, serial_due,
        )  # fmt: skip

    def _prune(self, now_s: float) -> None:
        """Drop decided receptions and finished transmissions that cannot overlap any more."""
        horizon = now_s - 2.0 * self.longest_s - 1.0
        r = self.rec
        stale = ~r["open"] & (r["end_s"] < horizon)
        if stale.sum() * 2 > r.size:  # compact only when half is stale (amortised)
            r.keep(~stale)
        t = self.tx
        if t.size and (t["end"] < horizon).sum() * 2 > t.size:
            t.keep(t["end"] >= horizon)

    @property
    def pending(self) -> int:
        """Addressed receptions not yet decided."""
        return int(self.rec["open"].sum()) if self.rec.size else 0


