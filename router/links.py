"""Evaluate many sender–receiver links at once: geometry, line of sight, loss, SNR, keyed draws.

One call handles a batch of transmissions on one medium against the agents' positions at the
time of sending. For every transmission it lists the candidate receptions (every other alive
agent: a modem's signal reaches everyone in range, addressed or not, so unicast frames still
interfere), and computes per reception (arrays of shape ``(R,)``):

- ``distance_m``, ``clear`` (line of sight, :mod:`shoal.router.los`), ``delay_s``;
- acoustic: ``level_db`` = SL − TL − (shadowing if blocked) in dB re µPa, ``snr_db`` = level −
  NL; optical: ``level_db`` = received power in dB re 1 W, ``snr_db`` = margin over the
  receiver threshold;
- ``start_s`` / ``end_s``: when the first and the last bit reach the receiver;
- the keyed uniforms of :mod:`shoal.router.keyed` (fading, error draw).

:func:`decide` then turns an SINR into an outcome (delivered, corrupted or lost and why).
Interference and half-duplex need the other frames in flight and live in
:mod:`shoal.router.schedule`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shoal.router import acoustic as ac
from shoal.router import keyed
from shoal.router import optical as op
from shoal.router.config import AcousticConfig, OpticalConfig
from shoal.router.detection import (
    bit_error_rate,
    ebn0_db_from_snr_db,
    fading_gain_db,
    packet_error_probability,
)
from shoal.router.los import LineOfSight
from shoal.router.sound import SoundSpeed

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


def line_of_sight_pairs(los: LineOfSight, pos: FloatArray, i: IntArray, j: IntArray) -> BoolArray:
    """LOS for pairs ``(i[k], j[k])`` of agents, each unordered pair computed once."""
    n = pos.shape[0]
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    if n <= _DENSE_PAIRS_MAX_AGENTS:
        needed = np.zeros((n, n), dtype=bool)
        needed[lo, hi] = True
        ui, uj = np.nonzero(needed)
        vis = np.ones((n, n), dtype=bool)
        vis[ui, uj] = los.clear(pos[ui], pos[uj])
        return vis[lo, hi]
    key = lo.astype(np.int64) * n + hi
    uniq, inverse = np.unique(key, return_inverse=True)
    ui, uj = np.divmod(uniq, n)
    return los.clear(pos[ui], pos[uj])[inverse]


def _base(
    tx: Transmissions, pos: FloatArray, alive: BoolArray, seed_word: np.uint64
) -> tuple[IntArray, IntArray, FloatArray, dict]:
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


def acoustic_noise_level_db(cfg: AcousticConfig) -> float:
    """The modem's in-band noise level NL (dB re µPa) from the configured noise conditions."""
    return float(ac.noise_level_db(cfg.frequency_khz, cfg.bandwidth_hz, cfg.shipping, cfg.wind_m_s))


def evaluate_acoustic(
    cfg: AcousticConfig,
    sound: SoundSpeed,
    los: LineOfSight,
    tx: Transmissions,
    pos: FloatArray,
    alive: BoolArray,
    seed_word: np.uint64,
) -> Receptions:
    """Receptions of acoustic transmissions ``tx`` sent from positions ``pos (N, 3)``."""
    f, r, distance, common = _base(tx, pos, alive, seed_word)
    src = common["src"]
    clear = line_of_sight_pairs(los, pos, src, r)
    loss = ac.transmission_loss_db(distance, cfg.frequency_khz, cfg.spreading_k)
    loss = loss + np.where(clear, 0.0, cfg.shadowing_db)
    level = cfg.source_level_db - loss
    noise = acoustic_noise_level_db(cfg)
    delay = sound.travel_time_s(distance, pos[src, 2], pos[r, 2])
    start = tx.start_s[f] + delay
    end = start + tx.bits[f] / cfg.bit_rate
    return Receptions(
        clear=clear, level_db=level, snr_db=level - noise, start_s=start, end_s=end, **common
    )


def evaluate_optical(
    cfg: OpticalConfig,
    los: LineOfSight,
    tx: Transmissions,
    pos: FloatArray,
    alive: BoolArray,
    seed_word: np.uint64,
) -> Receptions:
    """Receptions of optical transmissions; pairs beyond the optical range skip the LOS test."""
    f, r, distance, common = _base(tx, pos, alive, seed_word)
    power = op.received_power_w(
        distance, cfg.power_w, cfg.attenuation_per_m, cfg.divergence_rad, cfg.aperture_m2
    )
    in_range = power >= cfg.threshold_w
    clear = np.zeros(f.size, dtype=bool)
    idx = np.flatnonzero(in_range)
    clear[idx] = line_of_sight_pairs(los, pos, common["src"][idx], r[idx])
    start = tx.start_s[f] + op.optical_delay_s(distance)
    end = start + tx.bits[f] / cfg.bit_rate
    return Receptions(
        clear=clear,
        level_db=op.power_db_re_1w(power),
        snr_db=op.power_db_re_1w(power) - op.power_db_re_1w(cfg.threshold_w),
        start_s=start,
        end_s=end,
        **common,
    )


def decide_acoustic(
    cfg: AcousticConfig, rec: Receptions, interference_rel: FloatArray | float = 0.0
) -> tuple[NDArray[np.int8], FloatArray]:
    """Outcome code and effective SINR (dB, after fading) of acoustic receptions.

    ``interference_rel`` is the interferers' received power relative to the noise power (linear),
    so ``SINR = S·g / (N + I) = SNR·g / (1 + I/N)``.
    """
    sinr = rec.snr_db
    if np.isfinite(cfg.rician_k):
        u1 = keyed.uniform(rec.key, keyed.DRAW_FADING_1)
        u2 = keyed.uniform(rec.key, keyed.DRAW_FADING_2)
        sinr = sinr + fading_gain_db(cfg.rician_k, u1, u2)
    if np.any(interference_rel):
        sinr = sinr - 10.0 * np.log10(1.0 + np.asarray(interference_rel))
    ber = bit_error_rate(cfg.modulation, ebn0_db_from_snr_db(sinr, cfg.bandwidth_hz, cfg.bit_rate))
    per = packet_error_probability(ber, rec.bits)
    errored = keyed.uniform(rec.key, keyed.DRAW_ERROR) < per
    outcome = np.where(errored, CORRUPTED if cfg.deliver_corrupted else BIT_ERRORS, DELIVERED)
    outcome = np.where(sinr < cfg.threshold_db, BELOW_THRESHOLD, outcome).astype(np.int8)
    return outcome, sinr


def decide_optical(cfg: OpticalConfig, rec: Receptions) -> tuple[NDArray[np.int8], FloatArray]:
    """Outcome code and SNR margin (dB) of optical receptions: LOS and power over threshold."""
    outcome = np.where(rec.snr_db >= 0.0, DELIVERED, BELOW_THRESHOLD)
    outcome = np.where(rec.clear | (outcome != DELIVERED), outcome, NO_LINE_OF_SIGHT)
    return outcome.astype(np.int8), rec.snr_db


def ber_of(cfg: AcousticConfig, sinr_db: FloatArray) -> FloatArray:
    """Bit error rate at effective SINR ``sinr_db`` for the acoustic modem."""
    ebn0 = ebn0_db_from_snr_db(sinr_db, cfg.bandwidth_hz, cfg.bit_rate)
    return bit_error_rate(cfg.modulation, ebn0)
