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
from concurrent.futures import Future
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.router import links, parallel
from shoal.router.intervals import overlap_sums
from shoal.router.openqueue import OpenReceptions
from shoal.router.timeline import Columns, Timeline, sort_batch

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


@dataclass(eq=False)
class MediumSchedule:
    """Receptions in flight on one medium (see the module text).

    Built from the medium's modem constants and its ``evaluate``/``decide``; the rest is the
    state of the frames in flight, empty at the start.
    """

    bit_rate: float
    evaluate: Evaluate
    decide: Decide
    _: KW_ONLY
    interference: bool
    half_duplex: bool
    longest_s: float  # longest possible frame on the air
    modem_free_s: dict[int, float] = field(init=False, default_factory=dict)
    serial: int = field(init=False, default=0)
    open: OpenReceptions = field(init=False, default_factory=OpenReceptions)
    # every reception at its receiver, weighted by its power
    heard: Timeline = field(init=False, default_factory=Timeline)
    # every transmission on its sender's modem: a node's own frames never overlap (its
    # modem queues them), so half-duplex is a pairwise look at one or two of them
    sending: Columns = field(init=False, default_factory=lambda: Columns(
        src=np.int64, start=np.float64, end=np.float64, serial=np.int64))
    _committing: Future | None = field(init=False, default=None, repr=False)  # on the worker
    _ahead: list[Future] = field(init=False, default_factory=list, repr=False)  # evaluations
    _declined: bool = field(init=False, default=False, repr=False)  # a batch left to _file

    # -- sending -----------------------------------------------------------------------------

    def transmit(
        self, tx: links.Transmissions, pos: FloatArray, alive: NDArray[np.bool_]
    ) -> tuple[IntArray, IntArray]:
        """Queue ``tx`` on the senders' modems and evaluate their receptions.

        Returns each transmission's serial number and how many addressed receptions it has
        (the deliveries still to decide).
        """
        self._wait_ahead()  # the timeline takes batches in call order
        queued, serial = self._queue(tx)
        return self._file(queued, serial, self.evaluate(queued, pos, alive))

    def begin_transmit(
        self, tx: links.Transmissions, pos: FloatArray, alive: NDArray[np.bool_],
        now_s: float | None = None,
    ) -> Callable[[], tuple[IntArray, IntArray]]:
        """:meth:`transmit` with the evaluation on a worker thread: call the result to finish.

        The modems queue the frames at once (serials and queues in call order); the returned
        function waits for the receptions and files them. Meanwhile the caller may
        :meth:`settle` up to a time ``now`` if every frame starts at or after ``now`` and
        lasts some time: then no reception of the batch ends by ``now`` or overlaps one that
        does, and filing it after the decisions changes none of them. ``now_s``, that settle
        time: the worker first commits the timeline up to it (what :meth:`settle` does first),
        while this thread takes the receptions due from the open queue.
        """
        if now_s is not None and self.interference and self._committing is None:
            self._committing = parallel.background(self.heard.advance, now_s)
        queued, serial = self._queue(tx)
        if not self._ahead:
            self._declined = False  # no batch of an earlier settle is still on its way
        future = parallel.background(self._evaluate_ahead, queued, serial, pos, alive)
        filing = parallel.background(self._file_ahead, future) if self.interference else None
        self._ahead += [future] if filing is None else [future, filing]

        def finish() -> tuple[IntArray, IntArray]:
            rec, ready = future.result()
            # the open block is gathered here while the worker files the batch on the timeline
            ready["open"] = OpenReceptions.block(ready.pop("fields"), ready.pop("by_end"))
            if filing is not None:
                ready["filed"] = filing.result()
                ready["heard"] = None if ready["filed"] else ready["heard"]
            done = self._file(queued, serial, rec, ready)
            self._ahead = [f for f in self._ahead if f is not future and f is not filing]
            return done

        return finish

    def _wait_ahead(self) -> None:
        """Wait for the worker's evaluations (which may be filing on the timeline)."""
        for future in self._ahead:
            future.result()

    def _evaluate_ahead(self, tx: links.Transmissions, serial: IntArray, pos: FloatArray,
                        alive: NDArray[np.bool_]) -> tuple[links.Receptions, dict]:
        """The receptions of ``tx``, with their timeline columns sorted.

        Sorted as if none were late, which :meth:`_file` checks.
        """
        rec = self.evaluate(tx, pos, alive)
        power = 10.0 ** (rec.snr_db / 10.0)
        ready: dict[str, Any] = {"power": power, "by_end": None}
        if self.interference:
            cols = sort_batch(rec.dst, rec.start_s, rec.end_s, power, serial[rec.tx])
            ready["heard"], ready["by_end"] = cols, cols["e_end"][1]
        ready["fields"] = _open_fields(rec, tx, serial, power, np.zeros(rec.size, dtype=bool))
        if ready["fields"]["end_s"].size != rec.size:  # some not addressed: another order
            ready["by_end"] = None
        ready["addressed"] = _addressed(rec, tx.size)
        return rec, ready

    def _file_ahead(self, evaluated: Future) -> bool:
        """Put an evaluated batch on the timeline on the worker, if it may; returns whether.

        The timeline takes it when that changes nothing the caller's queries read meanwhile
        (:meth:`~shoal.router.timeline.Timeline.add_ahead`; the worker committed it up to
        ``now`` before): filing the columns where they were sorted spares the caller's thread
        their filing, which gathers the batch's open block meanwhile. Once one batch is left
        to the caller, so are the rest until it has filed them, to keep their order.
        """
        _, ready = evaluated.result()  # done: the worker ran it just before
        self._declined = self._declined or not self.heard.add_ahead(ready["heard"])
        return not self._declined

    def _queue(self, tx: links.Transmissions) -> tuple[links.Transmissions, IntArray]:
        """``tx`` as its senders' modems send it (one frame after another) and its serials."""
        start = tx.start_s.astype(np.float64).copy()
        duration = tx.bits / self.bit_rate
        for k in range(tx.size):  # a modem sends its frames one after another
            src = int(tx.src[k])
            start[k] = max(start[k], self.modem_free_s.get(src, -np.inf))
            self.modem_free_s[src] = start[k] + duration[k]
        serial = self.serial + np.arange(tx.size, dtype=np.int64)
        self.serial += tx.size
        return links.Transmissions(tx.src, tx.frame, tx.dst, tx.bits, start), serial

    def _file(self, tx: links.Transmissions, serial: IntArray, rec: links.Receptions,
              ready: dict | None = None) -> tuple[IntArray, IntArray]:
        """Put the receptions of the queued ``tx`` on the timeline and in the open queue.

        ``ready``: what :meth:`_evaluate_ahead` sorted beforehand.
        """
        ready = ready or {}
        power = ready["power"] if "power" in ready else 10.0 ** (rec.snr_db / 10.0)
        late = np.zeros(rec.size, dtype=bool)
        if self.interference and ready.get("filed"):
            pass  # on the timeline already, none late (added on the worker)
        elif self.interference:
            late = self.heard.add(rec.dst, rec.start_s, rec.end_s, power, serial[rec.tx],
                                  ready.get("heard"))
        if self.half_duplex:
            start = tx.start_s
            self.sending.append(src=tx.src, start=start, end=start + tx.bits / self.bit_rate,
                                serial=serial)
        if ready.get("open") is not None and not late.any():
            self.open.push_block(ready["open"])
        else:
            self.open.push(**_open_fields(rec, tx, serial, power, late))
        addressed = ready["addressed"] if "addressed" in ready else _addressed(rec, tx.size)
        return serial, addressed

    # -- deciding ----------------------------------------------------------------------------

    def settle(self, now_s: float) -> Decisions:
        """Decide the addressed receptions complete by ``now_s``; forget what cannot matter.

        What needs no interference (half-duplex, the order of the decisions, their columns)
        is done first, while the worker may still be committing the timeline up to ``now_s``.
        """
        due = self.open.pop_due(now_s)  # the open queue and the timeline are independent
        if due is not None:
            d = links.Receptions(**{f: due[f] for f in _REC_FIELDS})
            busy = self._busy(d)
            order = _decision_order(d)
            out = _ordered(d, due, order)
        committing, self._committing = self._committing, None
        if committing is not None:
            committing.result()  # begun by begin_transmit; then advance finds nothing to do
        if now_s > self.heard.frontier:  # beyond what begin_transmit allowed: commit in order
            self._wait_ahead()
        self.heard.advance(now_s)
        if due is None:
            self._forget(now_s)
            return empty_decisions()
        if self.interference:
            own = np.where(due["late"], 0.0, due["power"])
            interference = self.heard.overlap(d.dst, d.start_s, d.end_s, due["serial"], own)
        else:
            interference = np.zeros(d.size)
        outcome, snr = self.decide(d, interference)
        if busy is not None:
            outcome = np.where(busy > 0, links.HALF_DUPLEX, outcome).astype(np.int8)
        out.outcome, out.snr_db = outcome[order], snr[order]
        self._forget(now_s)
        return out

    def _busy(self, d: links.Receptions) -> FloatArray | None:
        """Half-duplex: how busy each receiver's own modem was during its reception (> 0: lost)."""
        if not (self.half_duplex and self.sending.size):
            return None
        t = self.sending
        return overlap_sums(t["src"], t["start"], t["end"], np.ones(t.size), t["serial"],
                            d.dst, d.start_s, d.end_s, np.full(d.size, -1))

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


def _ordered(d: links.Receptions, due: dict[str, np.ndarray], order: IntArray) -> Decisions:
    """The decisions' columns in ``order``, their outcomes and SINRs still to come (empty)."""
    empty = np.zeros(0)
    return Decisions(
        serial=due["serial"][order], src=d.src[order], dst=d.dst[order], frame=d.frame[order],
        time_sent=due["sent"][order], time=d.end_s[order], outcome=np.zeros(0, np.int8),
        snr_db=empty, level_db=d.level_db[order], bits=d.bits[order], key=d.key[order],
    )  # fmt: skip


def _addressed(rec: links.Receptions, frames: int) -> IntArray:
    """How many addressed receptions each of the batch's ``frames`` transmissions has."""
    return np.bincount(rec.tx[rec.addressed], minlength=frames).astype(np.int64)


def _open_fields(rec: links.Receptions, tx: links.Transmissions, serial: IntArray,
                 power: FloatArray, late: NDArray[np.bool_]) -> dict[str, np.ndarray]:
    """What the open queue keeps of the addressed receptions (all of them for broadcasts)."""
    a = rec.addressed
    a = slice(None) if a.all() else a
    return {**{f: getattr(rec, f)[a] for f in _REC_FIELDS}, "serial": serial[rec.tx][a],
            "sent": tx.start_s[rec.tx][a], "power": power[a], "late": late[a]}


def _decision_order(d: links.Receptions) -> IntArray:
    """The order by (end, dst, src, frame, index), as ``np.lexsort`` gives it.

    By end alone, then only the receptions that share an end are sorted by the other keys
    (two agents that send to each other in one tick share every end of the pair's receptions).
    """
    order = np.argsort(d.end_s)
    ends = d.end_s[order]
    tied = ends[1:] == ends[:-1]
    if not tied.any():
        return order
    at = np.flatnonzero(np.append(tied, False) | np.insert(tied, 0, False))  # in a tie group
    sub = order[at]
    order[at] = sub[np.lexsort((sub, d.frame[sub], d.src[sub], d.dst[sub], d.end_s[sub]))]
    return order


def empty_decisions() -> Decisions:
    z = np.zeros(0)
    i = np.zeros(0, np.int64)
    return Decisions(i, i, i, i, z, z, np.zeros(0, np.int8), z, z, i, np.zeros(0, np.uint64))
