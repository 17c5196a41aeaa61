"""Underwater acoustic propagation: delay, absorption, transmission loss, ambient noise, SNR.

Every function is vectorised over numpy arrays (scalars work too) and carries its unit in its
name. Conventions:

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

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
