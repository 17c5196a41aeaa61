"""The acoustic medium: propagation, the modem's configuration, link evaluation and decision.

Propagation: delay, absorption, loss, ambient noise, SNR; a frame delivered corrupted gets its
bit errors from :func:`corrupt`.

The propagation functions are vectorised over numpy arrays (scalars work too) and carry their
unit in their names. Conventions:

- distances in metres, frequencies in kHz, bandwidths in Hz, speeds in m/s;
- levels in dB re 1 µPa (source level at 1 m, received level), noise spectral densities in
  dB re 1 µPa²/Hz;
- transmission loss is re 1 m: ``TL(1 m) = 0``.

References: Thorp's absorption (Thorp 1967, as tabulated by Berkhovskikh & Lysanov and in
Stojanovic, "On the relationship between capacity and distance in an underwater acoustic
communication channel", 2006), the Urick/Wenz ambient-noise terms (Coates, "Underwater Acoustic
Systems", 1990; Stojanovic 2006, eqs. 5–7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.errors import ScenarioError
from shoal.router import keyed, links
from shoal.router.corrupt import flip_bits
from shoal.router.detection import (
    MODULATIONS,
    bit_error_rate,
    ebn0_db_from_snr_db,
    fading_gain_db,
    packet_error_probability,
)
from shoal.router.media import Medium, Surroundings
from shoal.router.media import check as ck

FloatArray = NDArray[np.float64]


def propagation_delay_s(distance_m: ArrayLike, sound_speed_m_s: ArrayLike) -> FloatArray:
    """Travel time in seconds of a straight path ``distance_m`` long at ``sound_speed_m_s``."""
    return np.asarray(distance_m, dtype=np.float64) / np.asarray(sound_speed_m_s, np.float64)


def thorp_absorption_db_per_km(f_khz: ArrayLike) -> FloatArray:
    """Thorp's absorption coefficient α(f) in dB/km for ``f_khz`` in kHz.

    α = 0.11 f²/(1+f²) + 44 f²/(4100+f²) + 2.75e-4 f² + 0.003 for f ≥ 0.4 kHz, and
    α = 0.002 + 0.11 f²/(1+f²) + 0.011 f² below 0.4 kHz.
    """
    f = np.asarray(f_khz, dtype=np.float64)
    f2 = f * f
    high = 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
    low = 0.002 + 0.11 * f2 / (1.0 + f2) + 0.011 * f2
    return np.where(f >= 0.4, high, low)


def transmission_loss_db(
    distance_m: ArrayLike, f_khz: ArrayLike, spreading_k: float = 1.5
) -> FloatArray:
    """Transmission loss re 1 m: ``k·10·log10(d) + d/1000·α(f)`` in dB.

    ``spreading_k`` is 1 for cylindrical, 2 for spherical and 1.5 for "practical" spreading.
    Distances below 1 m are clamped to 1 m (the source level is defined at 1 m).
    """
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), 1.0)
    return spreading_k * 10.0 * np.log10(d) + d / 1000.0 * thorp_absorption_db_per_km(f_khz)


def turbulence_noise_db_per_hz(f_khz: ArrayLike) -> FloatArray:
    """Turbulence noise ``17 − 30 log10 f`` in dB re µPa²/Hz."""
    return 17.0 - 30.0 * np.log10(np.asarray(f_khz, dtype=np.float64))


def shipping_noise_db_per_hz(f_khz: ArrayLike, shipping: float) -> FloatArray:
    """Distant-shipping noise ``40 + 20(s − 0.5) + 26 log10 f − 60 log10(f + 0.03)``.

    ``shipping`` is the activity factor s in [0, 1].
    """
    f = np.asarray(f_khz, dtype=np.float64)
    return 40.0 + 20.0 * (shipping - 0.5) + 26.0 * np.log10(f) - 60.0 * np.log10(f + 0.03)


def wind_noise_db_per_hz(f_khz: ArrayLike, wind_m_s: float) -> FloatArray:
    """Surface (wind-driven) noise ``50 + 7.5 w^½ + 20 log10 f − 40 log10(f + 0.4)``."""
    f = np.asarray(f_khz, dtype=np.float64)
    return 50.0 + 7.5 * np.sqrt(wind_m_s) + 20.0 * np.log10(f) - 40.0 * np.log10(f + 0.4)


def thermal_noise_db_per_hz(f_khz: ArrayLike) -> FloatArray:
    """Thermal noise ``−15 + 20 log10 f`` in dB re µPa²/Hz."""
    return -15.0 + 20.0 * np.log10(np.asarray(f_khz, dtype=np.float64))


def ambient_noise_db_per_hz(
    f_khz: ArrayLike, shipping: float = 0.5, wind_m_s: float = 0.0
) -> FloatArray:
    """Ambient-noise power spectral density N(f) in dB re µPa²/Hz.

    The four Urick/Wenz terms (turbulence, shipping, wind, thermal) summed in linear power.
    """
    terms = (
        turbulence_noise_db_per_hz(f_khz),
        shipping_noise_db_per_hz(f_khz, shipping),
        wind_noise_db_per_hz(f_khz, wind_m_s),
        thermal_noise_db_per_hz(f_khz),
    )
    return 10.0 * np.log10(sum(10.0 ** (t / 10.0) for t in terms))


def noise_level_db(
    f_khz: ArrayLike, bandwidth_hz: float, shipping: float = 0.5, wind_m_s: float = 0.0
) -> FloatArray:
    """In-band noise level ``NL = 10 log10 N(f) + 10 log10 B`` in dB re µPa.

    The spectral density is taken as flat over the band, evaluated at the centre ``f_khz``.
    """
    return ambient_noise_db_per_hz(f_khz, shipping, wind_m_s) + 10.0 * np.log10(bandwidth_hz)


def snr_db(
    source_level_db: ArrayLike, transmission_loss: ArrayLike, noise_level: ArrayLike
) -> FloatArray:
    """Passive sonar equation for a communication link: ``SNR = SL − TL − NL`` in dB."""
    return (
        np.asarray(source_level_db, dtype=np.float64)
        - np.asarray(transmission_loss, dtype=np.float64)
        - np.asarray(noise_level, dtype=np.float64)
    )


def received_level_db(source_level_db: ArrayLike, transmission_loss: ArrayLike) -> FloatArray:
    """Received level ``RL = SL − TL`` in dB re µPa."""
    return np.asarray(source_level_db, dtype=np.float64) - np.asarray(transmission_loss)


@dataclass(frozen=True)
class AcousticConfig:
    """Acoustic modem and channel constants (units in the names; see docs/router.md)."""

    frequency_khz: float = 25.0
    source_level_db: float = 170.0  # dB re 1 µPa at 1 m
    bandwidth_hz: float = 5000.0
    bit_rate: float = 1000.0  # bit/s
    overhead_bits: int = 32  # preamble + header added to every frame's payload bits
    spreading_k: float = 1.5
    shipping: float = 0.5  # shipping activity s in [0, 1]
    wind_m_s: float = 5.0
    modulation: str = "bfsk"
    threshold_db: float = 0.0  # least SINR (dB, after fading) the modem can detect
    rician_k: float = math.inf  # Rician K factor; inf = no fading, 0 = Rayleigh
    shadowing_db: float = 20.0  # extra loss of a path blocked by the seabed
    sound_speed: float | str = "column"  # m/s (fixed), or "column": the [water] column's profile
    max_frame_bytes: int = 256
    deliver_corrupted: bool = False
    interference: bool = True
    half_duplex: bool = True


SOUND_SPEED_PROFILES = ("column", "gsw")
"""Names of the water column's sound-speed profile (``"gsw"`` is the older spelling)."""


def parse(value: Any, where: str) -> AcousticConfig:
    """The ``[channel.acoustic]`` table; bad values raise ScenarioError naming ``where.key``."""
    t = ck.table(value, where)
    ck.known_keys(t, {f.name for f in fields(AcousticConfig)}, where)
    d = AcousticConfig()
    modulation = t.get("modulation", d.modulation)
    if modulation not in MODULATIONS:
        raise ScenarioError(f"{where}.modulation", f"expected one of {MODULATIONS}")
    speed: float | str = t.get("sound_speed", d.sound_speed)
    if isinstance(speed, str):
        if speed not in SOUND_SPEED_PROFILES:
            raise ScenarioError(f"{where}.sound_speed",
                                f"expected a speed in m/s or one of {SOUND_SPEED_PROFILES}, "
                                f"got {speed!r}")
        speed = "column"
    else:
        speed = ck.number(t, "sound_speed", 1500.0, where, low=1300.0, high=1700.0)
    rician = t.get("rician_k", d.rician_k)
    if isinstance(rician, str) and rician.lower() in ("none", "inf"):
        rician = math.inf
    rician = ck.number({"rician_k": rician}, "rician_k", d.rician_k, where, low=0.0,
                       allow_inf=True)
    return AcousticConfig(
        frequency_khz=ck.number(t, "frequency_khz", d.frequency_khz, where, low=0.01,
                                high=1000.0),
        source_level_db=ck.number(t, "source_level_db", d.source_level_db, where),
        bandwidth_hz=ck.number(t, "bandwidth_hz", d.bandwidth_hz, where, low=1.0),
        bit_rate=ck.number(t, "bit_rate", d.bit_rate, where, low=1.0),
        overhead_bits=ck.integer(t, "overhead_bits", d.overhead_bits, where, low=0),
        spreading_k=ck.number(t, "spreading_k", d.spreading_k, where, low=0.0, high=3.0),
        shipping=ck.number(t, "shipping", d.shipping, where, low=0.0, high=1.0),
        wind_m_s=ck.number(t, "wind_m_s", d.wind_m_s, where, low=0.0, high=100.0),
        modulation=modulation,
        threshold_db=ck.number(t, "threshold_db", d.threshold_db, where),
        rician_k=rician,
        shadowing_db=ck.number(t, "shadowing_db", d.shadowing_db, where, low=0.0),
        sound_speed=speed,
        max_frame_bytes=ck.integer(t, "max_frame_bytes", d.max_frame_bytes, where, low=1),
        deliver_corrupted=ck.boolean(t, "deliver_corrupted", d.deliver_corrupted, where),
        interference=ck.boolean(t, "interference", d.interference, where),
        half_duplex=ck.boolean(t, "half_duplex", d.half_duplex, where),
    )


def modem_noise_level_db(cfg: AcousticConfig) -> float:
    """The modem's in-band noise level NL (dB re µPa) from the configured noise conditions."""
    return float(noise_level_db(cfg.frequency_khz, cfg.bandwidth_hz, cfg.shipping, cfg.wind_m_s))


def evaluate(cfg: AcousticConfig, around: Surroundings,
             batch: links.Candidates) -> links.Receptions:
    """Receptions of the acoustic transmissions ``batch``."""
    pos, src, r, distance = batch.pos, batch.src, batch.dst, batch.distance_m
    clear = batch.line_of_sight(around.los, sight=around.sight)
    loss = transmission_loss_db(distance, cfg.frequency_khz, cfg.spreading_k)
    loss = loss + np.where(clear, 0.0, cfg.shadowing_db)
    level = cfg.source_level_db - loss
    noise = modem_noise_level_db(cfg)
    delay = around.sound.travel_time_s(distance, pos[src, 2], pos[r, 2])
    return batch.receptions(clear=clear, level_db=level, snr_db=level - noise, delay_s=delay,
                            bit_rate=cfg.bit_rate)


def decide(
    cfg: AcousticConfig, rec: links.Receptions, interference_rel: FloatArray | float = 0.0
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
    outcome = np.where(errored, links.CORRUPTED if cfg.deliver_corrupted else links.BIT_ERRORS,
                       links.DELIVERED)
    outcome = np.where(sinr < cfg.threshold_db, links.BELOW_THRESHOLD, outcome).astype(np.int8)
    return outcome, sinr


def ber_of(cfg: AcousticConfig, sinr_db: FloatArray) -> FloatArray:
    """Bit error rate at effective SINR ``sinr_db`` for the acoustic modem."""
    ebn0 = ebn0_db_from_snr_db(sinr_db, cfg.bandwidth_hz, cfg.bit_rate)
    return bit_error_rate(cfg.modulation, ebn0)


def corrupt(cfg: AcousticConfig, data: bytes, snr_db: float, seed: int, src: int, dst: int,
            frame: int) -> bytes:
    """``data`` with the bit errors of a reception decided ``corrupted`` at SINR ``snr_db``."""
    ber = float(ber_of(cfg, np.array([snr_db]))[0])
    return flip_bits(data, cfg.overhead_bits, ber, seed, src, dst, frame)


MEDIUM = Medium(parse=parse, evaluate=evaluate, decide=decide, corrupt=corrupt)
