"""The optical medium: Beer–Lambert attenuation, beam spreading, receiver threshold, decisions.

A transmitter of optical power ``P`` (W) emits a cone of full divergence angle ``θ`` (rad).
At distance ``d`` the beam covers a disc of radius ``r(d) = r₀ + d·tan(θ/2)`` where ``r₀`` is the
radius of the receiver aperture (so the fraction never exceeds 1 at d = 0). A receiver of
aperture area ``A`` collects the fraction ``A / (π r(d)²)`` (at most 1) of the beam's power that
survives absorption and scattering, ``exp(−c·d)`` with the water type's beam attenuation
coefficient ``c`` (m⁻¹):

    P_r = P · exp(−c·d) · min(1, A / (π r(d)²))

A frame is detected when the path is in line of sight and ``P_r ≥ threshold_w``; the reported
SNR is the margin ``10 log10(P_r / threshold_w)`` in dB. Light does not bend round the seabed:
a blocked path delivers nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.errors import ScenarioError
from shoal.router import links
from shoal.router.media import Medium, Surroundings
from shoal.router.media import check as ck

FloatArray = NDArray[np.float64]


# Beam attenuation coefficients c (m⁻¹) by water type (Mobley, "Light and Water"; Hanson &
# Radic 2008): clear ocean ≈ 0.15, coastal ≈ 0.3, turbid harbour ≈ 2.
WATER_TYPE_ATTENUATION_PER_M: dict[str, float] = {
    "pure_sea": 0.043,
    "clear_ocean": 0.15,
    "coastal": 0.3,
    "harbour": 2.0,
}

SPEED_OF_LIGHT_IN_WATER_M_S = 299_792_458.0 / 1.34


def beer_lambert_fraction(distance_m: ArrayLike, attenuation_per_m: float) -> FloatArray:
    """Fraction ``exp(−c·d)`` of optical power surviving ``distance_m`` of water."""
    return np.exp(-attenuation_per_m * np.asarray(distance_m, dtype=np.float64))


def beam_capture_fraction(
    distance_m: ArrayLike, divergence_rad: float, aperture_m2: float
) -> FloatArray:
    """Fraction of a cone of full angle ``divergence_rad`` caught by ``aperture_m2`` of aperture."""
    d = np.asarray(distance_m, dtype=np.float64)
    r0 = np.sqrt(aperture_m2 / np.pi)
    radius = r0 + d * np.tan(0.5 * divergence_rad)
    return np.minimum(1.0, aperture_m2 / (np.pi * radius * radius))


def received_power_w(
    distance_m: ArrayLike,
    power_w: float,
    attenuation_per_m: float,
    divergence_rad: float,
    aperture_m2: float,
) -> FloatArray:
    """Received optical power in W: ``P · exp(−c·d) · min(1, A / (π r(d)²))``."""
    return (
        power_w
        * beer_lambert_fraction(distance_m, attenuation_per_m)
        * beam_capture_fraction(distance_m, divergence_rad, aperture_m2)
    )


def power_db_re_1w(power_w: ArrayLike) -> FloatArray:
    """Optical power level in dB re 1 W (``−inf`` clipped to −300)."""
    return 10.0 * np.log10(np.maximum(np.asarray(power_w, dtype=np.float64), 1e-30))


def optical_delay_s(distance_m: ArrayLike) -> FloatArray:
    """Travel time of light in sea water (refractive index 1.34)."""
    return np.asarray(distance_m, dtype=np.float64) / SPEED_OF_LIGHT_IN_WATER_M_S


@dataclass(frozen=True)
class OpticalConfig:
    """Optical modem and water constants (units in the names; see docs/router.md)."""

    attenuation_per_m: float = 0.15  # beam attenuation c (m⁻¹); or set water_type
    divergence_rad: float = 0.5  # full cone angle
    aperture_m2: float = 0.01
    power_w: float = 1.0
    threshold_w: float = 1e-8
    bit_rate: float = 1.0e6
    overhead_bits: int = 32
    max_frame_bytes: int = 4096
    half_duplex: bool = True

    @property
    def interference(self) -> bool:
        """Light from other senders is not summed: a beam reaches only where it points."""
        return False


def parse(value: Any, where: str) -> OpticalConfig:
    """The ``[channel.optical]`` table; bad values raise ScenarioError naming ``where.key``."""
    t = ck.table(value, where)
    ck.known_keys(t, {f.name for f in fields(OpticalConfig)} | {"water_type"}, where)
    d = OpticalConfig()
    if "water_type" in t and "attenuation_per_m" in t:
        raise ScenarioError(f"{where}.water_type", "give water_type or attenuation_per_m, not both")
    if "water_type" in t:
        kind = t["water_type"]
        if kind not in WATER_TYPE_ATTENUATION_PER_M:
            raise ScenarioError(
                f"{where}.water_type", f"expected one of {sorted(WATER_TYPE_ATTENUATION_PER_M)}"
            )
        attenuation = WATER_TYPE_ATTENUATION_PER_M[kind]
    else:
        attenuation = ck.number(t, "attenuation_per_m", d.attenuation_per_m, where, low=0.0)
    return OpticalConfig(
        attenuation_per_m=attenuation,
        divergence_rad=ck.number(t, "divergence_rad", d.divergence_rad, where, low=1e-6,
                                 high=3.1),
        aperture_m2=ck.number(t, "aperture_m2", d.aperture_m2, where, low=1e-8),
        power_w=ck.number(t, "power_w", d.power_w, where, low=0.0),
        threshold_w=ck.number(t, "threshold_w", d.threshold_w, where, low=1e-30),
        bit_rate=ck.number(t, "bit_rate", d.bit_rate, where, low=1.0),
        overhead_bits=ck.integer(t, "overhead_bits", d.overhead_bits, where, low=0),
        max_frame_bytes=ck.integer(t, "max_frame_bytes", d.max_frame_bytes, where, low=1),
        half_duplex=ck.boolean(t, "half_duplex", d.half_duplex, where),
    )


def evaluate(cfg: OpticalConfig, around: Surroundings,
             batch: links.Candidates) -> links.Receptions:
    """Receptions of the optical transmissions ``batch``; pairs beyond range skip the LOS test."""
    power = received_power_w(
        batch.distance_m, cfg.power_w, cfg.attenuation_per_m, cfg.divergence_rad, cfg.aperture_m2
    )
    in_range = power >= cfg.threshold_w
    clear = np.zeros(batch.index.size, dtype=bool)
    idx = np.flatnonzero(in_range)
    clear[idx] = batch.line_of_sight(around.los, idx, sight=around.sight)
    return batch.receptions(
        clear=clear,
        level_db=power_db_re_1w(power),
        snr_db=power_db_re_1w(power) - power_db_re_1w(cfg.threshold_w),
        delay_s=optical_delay_s(batch.distance_m),
        bit_rate=cfg.bit_rate,
    )


def decide(
    cfg: OpticalConfig, rec: links.Receptions, interference_rel: Any = 0.0
) -> tuple[NDArray[np.int8], FloatArray]:
    """Outcome code and SNR margin (dB) of optical receptions: LOS and power over threshold."""
    outcome = np.where(rec.snr_db >= 0.0, links.DELIVERED, links.BELOW_THRESHOLD)
    outcome = np.where(rec.clear | (outcome != links.DELIVERED), outcome,
                       links.NO_LINE_OF_SIGHT)
    return outcome.astype(np.int8), rec.snr_db


MEDIUM = Medium(parse=parse, evaluate=evaluate, decide=decide)
