"""Frames in flight on one medium: modem queues, half-duplex, interference, timely decisions.

:class:`MediumSchedule` keeps every reception the channel has produced until it can no longer
matter. ``transmit`` takes a batch of frames sent at a simulated time: each sender's modem sends
its frames one after another (a frame occupies the modem for ``bits / bit_rate`` seconds, so a
sender that sends faster than its bit rate queues), and every reception is evaluated at once
(:mod:`shoal.router.links`). ``settle(now)`` decides the addressed receptions whose last bit
has arrived by simulated time ``now``:

- **half-duplex**: a receiver whose own modem was transmitting at any time during the
  reception hears nothing (``half_duplex``);
- **interference** (acoustic): every other reception at the same receiver overlapping in time
  adds its received power to the noise, ``SINR = S·g / (N + ΣIᵢ)``;
- then the channel's own decision (:func:`links.decide_acoustic` / :func:`links.decide_optical`).

A reception can only overlap frames transmitted before it ends, and frames are transmitted in
simulated-time order, so deciding at ``now ≥ end`` sees every interferer: the outcome does not
depend on when or in what order the router handled the frames.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shoal.router import links
from shoal.router.intervals import overlap_sums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass
class Decisions:
    """Addressed receptions decided in one ``settle`` call, sorted by (end, dst, src, frame)."""

    serial: IntArray  # the transmission's serial number (payload lookup)
    src: IntArray
    dst: IntArray
    frame: IntArray
    time_sent: FloatArray
    time: FloatArray  # arrival of the last bit
    outcome: NDArray[np.int8]
    snr_db: FloatArray  # effective SINR (acoustic) or threshold margin (optical)
    level_db: FloatArray
    bits: IntArray
    key: NDArray[np.uint64]

    @property
    def size(self) -> int:
        return int(self.src.size)

    @property
    def delivered(self) -> NDArray[np.bool_]:
        return (self.outcome == links.DELIVERED) | (self.outcome == links.CORRUPTED)


Evaluate = Callable[[links.Transmissions, FloatArray, NDArray[np.bool_]], links.Receptions]
Decide = Callable[[links.Receptions, FloatArray], tuple[NDArray[np.int8], FloatArray]]


class MediumSchedule:
    """Receptions in flight on one medium (see the module text)."""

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
        self.rec: links.Receptions | None = None
        self.rec_serial = np.zeros(0, np.int64)
        self.rec_sent = np.zeros(0)
        self.rec_open = np.zeros(0, bool)  # addressed and not yet decided
        self.tx_src = np.zeros(0, np.int64)
        self.tx_start = np.zeros(0)
        self.tx_end = np.zeros(0)
        self.tx_serial = np.zeros(0, np.int64)

    # -- sending -----------------------------------------------------------------------------

    def transmit(
        self, tx: links.Transmissions, pos: FloatArray, alive: NDArray[np.bool_]
    ) -> IntArray:
        """Queue ``tx`` on the senders' modems and evaluate their receptions; return serials."""
        start = tx.start_s.astype(np.float64).copy()
        duration = tx.bits / self.bit_rate
        for k in range(tx.size):  # a modem sends its frames one after another
            src = int(tx.src[k])
            start[k] = max(start[k], self.modem_free_s.get(src, -np.inf))
            self.modem_free_s[src] = start[k] + duration[k]
        queued = links.Transmissions(tx.src, tx.frame, tx.dst, tx.bits, start)
        serial = self.serial + np.arange(tx.size)
        self.serial += tx.size
        rec = self.evaluate(queued, pos, alive)
        self._append(rec, serial[rec.tx], start[rec.tx])
        self.tx_src = np.concatenate([self.tx_src, tx.src])
        self.tx_start = np.concatenate([self.tx_start, start])
        self.tx_end = np.concatenate([self.tx_end, start + duration])
        self.tx_serial = np.concatenate([self.tx_serial, serial])
        return serial

    def _append(self, rec: links.Receptions, serial: IntArray, sent: FloatArray) -> None:
        if self.rec is None:
            self.rec = rec
        else:
            self.rec = links.Receptions(
                **{k: np.concatenate([v, getattr(rec, k)]) for k, v in self.rec.__dict__.items()}
            )
        self.rec_serial = np.concatenate([self.rec_serial, serial])
        self.rec_sent = np.concatenate([self.rec_sent, sent])
        self.rec_open = np.concatenate([self.rec_open, rec.addressed])

    # -- deciding ----------------------------------------------------------------------------

    def settle(self, now_s: float) -> Decisions:
        """Decide the addressed receptions complete by ``now_s``; forget what cannot matter."""
        rec = self.rec
        if rec is None or rec.size == 0:
            return _empty()
        due = np.flatnonzero(self.rec_open & (rec.end_s <= now_s))
        d = rec.take(due)
        if self.interference and due.size:
            interference = overlap_sums(
                rec.dst, rec.start_s, rec.end_s, 10.0 ** (rec.snr_db / 10.0), self.rec_serial,
                d.dst, d.start_s, d.end_s, self.rec_serial[due],
            )  # fmt: skip
        else:
            interference = np.zeros(due.size)
        outcome, snr = self.decide(d, interference)
        if self.half_duplex and due.size:
            busy = overlap_sums(
                self.tx_src, self.tx_start, self.tx_end, np.ones(self.tx_src.size),
                self.tx_serial, d.dst, d.start_s, d.end_s, np.full(due.size, -1),
            )  # fmt: skip
            outcome = np.where(busy > 0, links.HALF_DUPLEX, outcome).astype(np.int8)
        self.rec_open[due] = False
        order = np.lexsort((d.frame, d.src, d.dst, d.end_s))
        out = Decisions(
            serial=self.rec_serial[due][order], src=d.src[order], dst=d.dst[order],
            frame=d.frame[order], time_sent=self.rec_sent[due][order], time=d.end_s[order],
            outcome=outcome[order], snr_db=snr[order], level_db=d.level_db[order],
            bits=d.bits[order], key=d.key[order],
        )  # fmt: skip
        self._prune(now_s)
        return out

    def _prune(self, now_s: float) -> None:
        horizon = now_s - 2.0 * self.longest_s - 1.0
        rec = self.rec
        assert rec is not None
        keep = self.rec_open | (rec.end_s >= horizon)
        if not keep.all():
            self.rec = rec.take(np.flatnonzero(keep))
            self.rec_serial = self.rec_serial[keep]
            self.rec_sent = self.rec_sent[keep]
            self.rec_open = self.rec_open[keep]
        keep_tx = self.tx_end >= horizon
        if not keep_tx.all():
            self.tx_src = self.tx_src[keep_tx]
            self.tx_start = self.tx_start[keep_tx]
            self.tx_end = self.tx_end[keep_tx]
            self.tx_serial = self.tx_serial[keep_tx]

    @property
    def pending(self) -> int:
        """Addressed receptions not yet decided."""
        return int(self.rec_open.sum())

    def live_serials(self) -> set[int]:
        """Serials of transmissions with an undecided reception (their payload is still needed)."""
        return set(np.unique(self.rec_serial[self.rec_open]).tolist())


def _empty() -> Decisions:
    z = np.zeros(0)
    i = np.zeros(0, np.int64)
    return Decisions(i, i, i, i, z, z, np.zeros(0, np.int8), z, z, i, np.zeros(0, np.uint64))
