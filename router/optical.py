"""Underwater optical links: Beer–Lambert attenuation, beam spreading, receiver threshold.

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

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
