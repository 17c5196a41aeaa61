"""What every medium's link evaluation shares: transmissions, receptions, outcome codes.

A medium (:mod:`shoal.router.media`) evaluates a batch of transmissions on it against the
agents' positions at the time of sending. For every transmission it lists the candidate
receptions (every other alive agent: a modem's signal reaches everyone in range, addressed or
not, so unicast frames still interfere; :func:`common_fields`), and computes per reception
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


def common_fields(
    tx: Transmissions, pos: FloatArray, alive: BoolArray, seed_word: np.uint64
) -> tuple[IntArray, IntArray, FloatArray, dict]:
    """What every medium's receptions share: candidates, distance, addressing and draw keys.

    Returns the transmission index and receiver of each candidate reception, its distance, and
    the :class:`Receptions` fields that do not depend on the medium, as keyword arguments.
    """
    f, r = candidates(tx, alive)
    src = tx.src[f]
    delta = pos[r] - pos[src]
    distance = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    fw = keyed.frame_words(seed_word, tx.src, tx.frame)
    key = keyed.reception_words(fw[f], keyed.receiver_words(r))
    common = dict(
        tx=f, src=src, dst=r, frame=tx.frame[f], bits=tx.bits[f],
        addressed=(tx.dst[f] < 0) | (tx.dst[f] == r), distance_m=distance, key=key,
    )  # fmt: skip
    return f, r, distance, common
