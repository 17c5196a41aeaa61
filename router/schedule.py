"""Frames in flight on one medium: modem queues, half-duplex, interference, timely decisions.

:class:`MediumSchedule` keeps what the channel has produced until it can no longer matter:
the addressed receptions still to decide, every reception's time on the air at its receiver
(:class:`~shoal.router.timeline.Timeline`, weighted by its power) and every transmission on its
sender's modem. ``transmit`` takes a batch of frames sent at a simulated time: each sender's
modem sends its frames one after another (a frame occupies the modem for ``bits / bit_rate``
seconds, so a sender that sends faster than its bit rate queues), and every reception is
evaluated at once
(:mod:`shoal.router.links`). ``settle(now)`` decides the addressed receptions whose last bit
has arrived by simulated time ``now``:

- **half-duplex**: a receiver whose own modem was transmitting at any time during the
  reception hears nothing (``half_duplex``);
- **interference** (acoustic): every other reception at the same receiver overlapping in time
  adds its received power to the noise, ``SINR = S·g / (N + ΣIᵢ)``; the sum is a difference of
  two prefix sums of the timeline, not a sum over the overlapping receptions;
- then the medium's own decision (its :class:`~shoal.router.media.Medium`'s ``decide``).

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
from shoal.router.timeline import Columns, Timeline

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


_REC_FIELDS = tuple(links.Receptions.__dataclass_fields__)


class _OpenReceptions:
    """Addressed receptions not decided yet, one block per transmission, sorted by end.

    A block holds the float fields as rows of one array and the others as rows of one int64
    array, so taking the due ones is a binary search and a slice per block: nothing scans the
    receptions in flight, and nothing is done per field and block.
    """

    def __init__(self) -> None:
        self.blocks: list[list] = []  # [floats (F, n), ints (I, n), end_s (n,), first not taken]
        self.dtypes: dict[str, np.dtype] = {}
        self.count = 0

    def push(self, **fields: np.ndarray) -> None:
        n = len(fields["end_s"])
        if n == 0:
            return
        self.dtypes = {k: v.dtype for k, v in fields.items()}
        order = np.argsort(fields["end_s"])  # ties: any order (settle sorts its decisions)
        floats = np.stack([v[order] for v in fields.values() if v.dtype.kind == "f"])
        ints = np.stack([v[order].astype(np.int64) if v.dtype.kind != "u" else
                         v[order].view(np.int64) for v in fields.values() if v.dtype.kind != "f"])
        end_row = [k for k, v in fields.items() if v.dtype.kind == "f"].index("end_s")
        self.blocks.append([floats, ints, floats[end_row], 0])
        self.count += n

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
                due[k] = row.view(dtype) if dtype.kind == "u" else row.astype(dtype)
        self.count -= due["end_s"].size
        return due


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
        self.open = _OpenReceptions()
        self.heard = Timeline()  # every reception at its receiver, weighted by its power
        # every transmission on its sender's modem: a node's own frames never overlap (its
        # modem queues them), so half-duplex is a pairwise look at one or two of them
        self.sending = Columns(src=np.int64, start=np.float64, end=np.float64, serial=np.int64)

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
        power = 10.0 ** (rec.snr_db / 10.0)
        late = np.zeros(rec.size, dtype=bool)
        if self.interference:
            late = self.heard.add(rec.dst, rec.start_s, rec.end_s, power, serial[rec.tx])
        if self.half_duplex:
            self.sending.append(src=tx.src, start=start, end=start + duration, serial=serial)
        a = rec.addressed
        self.open.push(**{f: getattr(rec, f)[a] for f in _REC_FIELDS}, serial=serial[rec.tx][a],
                       sent=start[rec.tx][a], power=power[a], late=late[a])
        addressed = np.bincount(rec.tx[a], minlength=tx.size).astype(np.int64)
        return serial, addressed

    # -- deciding ----------------------------------------------------------------------------

    def settle(self, now_s: float) -> Decisions:
        """Decide the addressed receptions complete by ``now_s``; forget what cannot matter."""
        self.heard.advance(now_s)
        due = self.open.pop_due(now_s)
        if due is None:
            self._forget(now_s)
            return empty_decisions()
        d = links.Receptions(**{f: due[f] for f in _REC_FIELDS})
        serial_due = due["serial"]
        if self.interference:
            own = np.where(due["late"], 0.0, due["power"])
            interference = self.heard.overlap(d.dst, d.start_s, d.end_s, serial_due, own)
        else:
            interference = np.zeros(d.size)
        outcome, snr = self.decide(d, interference)
        if self.half_duplex and self.sending.size:
            t = self.sending
            busy = overlap_sums(
                t["src"], t["start"], t["end"], np.ones(t.size), t["serial"],
                d.dst, d.start_s, d.end_s, np.full(d.size, -1),
            )  # fmt: skip
            outcome = np.where(busy > 0, links.HALF_DUPLEX, outcome).astype(np.int8)
        order = _decision_order(d)
        out = Decisions(
            serial=serial_due[order], src=d.src[order], dst=d.dst[order],
            frame=d.frame[order], time_sent=due["sent"][order], time=d.end_s[order],
            outcome=outcome[order], snr_db=snr[order], level_db=d.level_db[order],
            bits=d.bits[order], key=d.key[order],
        )  # fmt: skip
        self._forget(now_s)
        return out

    def _forget(self, now_s: float) -> None:
        """Forget the frames on the air that ended too long ago to overlap any still to come."""
        horizon = now_s - 2.0 * self.longest_s - 1.0
        self.heard.forget(horizon)
        t = self.sending
        if t.size and (t["end"] < horizon).sum() * 2 > t.size:
            t.keep(t["end"] >= horizon)

    @property
    def pending(self) -> int:
        """Addressed receptions not yet decided."""
        return self.open.count


def _decision_order(d: links.Receptions) -> IntArray:
    """The order by (end, dst, src, frame): by end alone unless two ends are equal."""
    order = np.argsort(d.end_s)
    ends = d.end_s[order]
    if np.any(ends[1:] == ends[:-1]):
        return np.lexsort((d.frame, d.src, d.dst, d.end_s))
    return order


def empty_decisions() -> Decisions:
    z = np.zeros(0)
    i = np.zeros(0, np.int64)
    return Decisions(i, i, i, i, z, z, np.zeros(0, np.int8), z, z, i, np.zeros(0, np.uint64))
