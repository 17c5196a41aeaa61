"""What every medium's link evaluation shares: transmissions, receptions, outcome codes.

A medium (:mod:`shoal.router.media`) evaluates a batch of transmissions on it against the
agents' positions at the time of sending. For every transmission the router lists the candidate
receptions (every other alive agent: a modem's signal reaches everyone in range, addressed or
not, so unicast frames still interfere; :class:`Candidates`), and computes per reception
(arrays of shape ``(R,)``):

- ``distance_m``, ``clear`` (line of sight, :func:`line_of_sight_pairs`);
- ``level_db`` and ``snr_db`` (acoustic: SL − TL − (shadowing if blocked) in dB re µPa, and
  level − NL; optical: received power in dB re 1 W, and the margin over the receiver threshold);
- ``start_s`` / ``end_s``: when the first and the last bit reach the receiver;
- the keys of :mod:`shoal.router.keyed` (fading, error draw).

The medium's ``decide`` then turns an SINR into an outcome code of :data:`OUTCOMES`.
Interference and half-duplex need the other frames in flight and live in
:mod:`shoal.router.schedule`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.router import keyed
from shoal.router.los import LineOfSight

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

# Outcome codes (``OUTCOMES[code]`` is the name used in router/events and docs/router.md).
DELIVERED, CORRUPTED, BELOW_THRESHOLD, BIT_ERRORS, HALF_DUPLEX, NO_LINE_OF_SIGHT, DEAD = range(7)
OUTCOMES = (
    "delivered", "corrupted", "below_threshold", "bit_errors", "half_duplex",
    "no_line_of_sight", "receiver_dead",
)  # fmt: skip

_DENSE_PAIRS_MAX_AGENTS = 4096


@dataclass(frozen=True)
class Transmissions:
    """``F`` frames on one medium: sender, frame number, destination (−1 broadcast), bits, start."""

    src: IntArray
    frame: IntArray
    dst: IntArray
    bits: IntArray
    start_s: FloatArray

    @property
    def size(self) -> int:
        return int(self.src.size)


@dataclass
class Receptions:
    """``R`` candidate receptions (one per transmission and receiver), see the module text."""

    tx: IntArray  # index into the batch's transmissions
    src: IntArray
    dst: IntArray  # the receiver
    frame: IntArray
    bits: IntArray
    addressed: BoolArray  # broadcast, or this receiver is the destination
    distance_m: FloatArray
    clear: BoolArray
    level_db: FloatArray
    snr_db: FloatArray
    start_s: FloatArray
    end_s: FloatArray
    key: NDArray[np.uint64]  # keyed-stream word of (seed, src, dst, frame)

    @property
    def size(self) -> int:
        return int(self.tx.size)

    def take(self, index: NDArray) -> Receptions:
        return Receptions(**{k: v[index] for k, v in self.__dict__.items()})


def candidates(tx: Transmissions, alive: BoolArray) -> tuple[IntArray, IntArray]:
    """``(tx index, receiver)`` for every transmission and every other alive agent."""
    receivers = np.flatnonzero(alive)
    f = np.repeat(np.arange(tx.size), receivers.size)
    r = np.tile(receivers, tx.size)
    keep = r != tx.src[f]
    return f[keep], r[keep]


def line_of_sight_pairs(los: LineOfSight, pos: FloatArray, i: IntArray, j: IntArray,
                        senders: IntArray | None = None) -> BoolArray:
    """LOS for pairs ``(i[k], j[k])`` of agents, each unordered pair computed once.

    Each pair is tested as ``pos[min] → pos[max]``, so a pair gets the same answer whichever way
    it is listed. The pairs are found through an ``N × N`` mask when they fill a good part of
    it, else by sorting their keys. ``senders``, the batch's senders (one entry per frame), when
    given and each sends one frame: a pair can then be listed twice only both ways between two
    senders, so when they are few (a tick's handful among many agents) the pairs are tested as
    listed, a few twice, which costs less than finding them.
    """
    n = pos.shape[0]
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    if n <= _DENSE_PAIRS_MAX_AGENTS and 8 * lo.size >= n * n:
        needed = np.zeros((n, n), dtype=bool)
        needed[lo, hi] = True
        ui, uj = np.nonzero(needed)
        vis = np.ones((n, n), dtype=bool)
        vis[ui, uj] = los.clear(pos[ui], pos[uj])
        return vis[lo, hi]
    if senders is not None and 4 * senders.size * (senders.size - 1) < lo.size:
        if np.unique(senders).size == senders.size:  # at most 1 pair in 8 is there both ways
            return los.clear(pos[lo], pos[hi])  # the same answers, some twice: cheaper
    key = lo.astype(np.int64) * n + hi
    uniq, inverse = np.unique(key, return_inverse=True)
    ui, uj = np.divmod(uniq, n)
    return los.clear(pos[ui], pos[uj])[inverse]


@dataclass(frozen=True)
class Candidates:
    """Every candidate reception of a batch ``tx`` sent from ``pos``: what a medium evaluates.

    A medium computes its own figures per candidate (line of sight, level, SNR, travel time)
    and hands them to :meth:`receptions`, which adds what every medium shares (addressing,
    frame, bits, draw keys, arrival of the first and last bit), so no medium repeats it.
    """

    tx: Transmissions  # the batch
    pos: FloatArray  # (N, 3) every agent at the time of sending
    index: IntArray  # the transmission of each candidate (into ``tx``)
    src: IntArray
    dst: IntArray  # the receiver
    distance_m: FloatArray
    key: NDArray[np.uint64]  # keyed-stream word of (seed, src, dst, frame)

    @classmethod
    def of(cls, tx: Transmissions, pos: FloatArray, alive: BoolArray,
           seed_word: np.uint64) -> Candidates:
        """The batch's candidates (every other alive agent hears each frame), with distances."""
        fw = keyed.frame_words(seed_word, tx.src, tx.frame)
        f, r, key = keyed.candidate_keys(tx.src, fw, np.flatnonzero(alive))  # as candidates()
        src = tx.src[f]
        delta = pos[r] - pos[src]
        distance = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        return cls(tx, pos, f, src, r, distance, key)

    def line_of_sight(self, los: LineOfSight, among: IntArray | None = None,
                      sight: Any = None) -> BoolArray:
        """Line of sight of every candidate, or of the candidates ``among`` (their indices).

        ``sight``, a :class:`~shoal.router.sightlines.SightCache` (``Surroundings.sight``),
        answers the pairs whose agents have not moved since it tested them: the same answers.
        """
        i, j = (self.src, self.dst) if among is None else (self.src[among], self.dst[among])
        senders = self.tx.src if among is None else None
        if sight is None:
            return line_of_sight_pairs(los, self.pos, i, j, senders)
        return sight.clear(los, self.pos, i, j, senders)

    def receptions(self, *, clear: BoolArray, level_db: FloatArray, snr_db: FloatArray,
                   delay_s: FloatArray, bit_rate: float) -> Receptions:
        """The candidates as receptions, given the medium's figures and its modem's bit rate."""
        f, tx = self.index, self.tx
        start = tx.start_s[f] + delay_s
        return Receptions(
            tx=f, src=self.src, dst=self.dst, frame=tx.frame[f], bits=tx.bits[f],
            addressed=(tx.dst[f] < 0) | (tx.dst[f] == self.dst), distance_m=self.distance_m,
            clear=clear, level_db=level_db, snr_db=snr_db, start_s=start,
            end_s=start + tx.bits[f] / bit_rate, key=self.key,
        )  # fmt: skip
