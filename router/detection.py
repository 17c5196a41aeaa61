"""From SNR to delivered or lost: Eb/N0, bit error rate by modulation, fading, packet error.

Conversions (documented in docs/router.md):

- The SNR is measured over the modem's band ``B`` (noise level ``NL`` integrates the noise
  density over ``B``). The energy per bit over the noise density is
  ``Eb/N0 = SNR · B / R`` for bit rate ``R`` (signal power S = Eb·R, noise power N = N0·B), so
  ``γ_dB = SNR_dB + 10 log10(B / R)``.
- Coherent BPSK: ``BER = ½ erfc(√γ)``; non-coherent BFSK: ``BER = ½ exp(−γ/2)``
  (γ linear, Proakis, "Digital Communications").
- Packet error: ``PER = 1 − (1 − BER)^bits`` (independent bit errors).
- Rician fading: the received power is multiplied by ``|h|²`` with
  ``h = √(K/(K+1)) + √(1/(K+1))·(n₁ + i n₂)/√2``, ``n₁, n₂`` standard normals, so
  ``E|h|² = 1``; ``K = ∞`` is no fading, ``K = 0`` Rayleigh.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erfc

FloatArray = NDArray[np.float64]

MODULATIONS = ("bpsk", "bfsk")


def ebn0_db_from_snr_db(snr: ArrayLike, bandwidth_hz: float, bit_rate_bps: float) -> FloatArray:
    """Eb/N0 in dB from the in-band SNR in dB: ``SNR + 10 log10(B / R)``."""
    return np.asarray(snr, dtype=np.float64) + 10.0 * np.log10(bandwidth_hz / bit_rate_bps)


def ber_bpsk(gamma: ArrayLike) -> FloatArray:
    """Coherent BPSK bit error rate ``½ erfc(√γ)`` for linear Eb/N0 ``gamma``."""
    return 0.5 * erfc(np.sqrt(np.maximum(np.asarray(gamma, dtype=np.float64), 0.0)))


def ber_bfsk(gamma: ArrayLike) -> FloatArray:
    """Non-coherent BFSK bit error rate ``½ exp(−γ/2)`` for linear Eb/N0 ``gamma``."""
    return 0.5 * np.exp(-0.5 * np.maximum(np.asarray(gamma, dtype=np.float64), 0.0))


def bit_error_rate(modulation: str, ebn0_db: ArrayLike) -> FloatArray:
    """Bit error rate of ``modulation`` ("bpsk" or "bfsk") at Eb/N0 ``ebn0_db`` in dB."""
    gamma = 10.0 ** (np.asarray(ebn0_db, dtype=np.float64) / 10.0)
    if modulation == "bpsk":
        return ber_bpsk(gamma)
    if modulation == "bfsk":
        return ber_bfsk(gamma)
    raise ValueError(f"unknown modulation {modulation!r}; expected one of {MODULATIONS}")


def packet_error_probability(ber: ArrayLike, bits: ArrayLike) -> FloatArray:
    """``1 − (1 − BER)^bits``, computed stably for tiny BER."""
    ber = np.clip(np.asarray(ber, dtype=np.float64), 0.0, 1.0)
    return -np.expm1(np.asarray(bits, dtype=np.float64) * np.log1p(-np.minimum(ber, 1 - 1e-16)))


def normals_from_uniforms(u1: ArrayLike, u2: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Two independent standard normals per pair of uniforms in [0, 1) (Box–Muller)."""
    u1 = np.asarray(u1, dtype=np.float64)
    u2 = np.asarray(u2, dtype=np.float64)
    radius = np.sqrt(-2.0 * np.log1p(-u1))  # 1 − u1 is in (0, 1]
    angle = 2.0 * np.pi * u2
    return radius * np.cos(angle), radius * np.sin(angle)


def rician_power_gain(k_factor: float, n1: ArrayLike, n2: ArrayLike) -> FloatArray:
    """Rician power gain ``|h|²`` (mean 1) for K factor ``k_factor`` from two standard normals."""
    n1 = np.asarray(n1, dtype=np.float64)
    n2 = np.asarray(n2, dtype=np.float64)
    if np.isinf(k_factor):
        return np.ones(np.broadcast(n1, n2).shape)
    los = np.sqrt(k_factor / (k_factor + 1.0))
    scatter = np.sqrt(1.0 / (2.0 * (k_factor + 1.0)))
    return (los + scatter * n1) ** 2 + (scatter * n2) ** 2


def fading_gain_db(k_factor: float, u1: ArrayLike, u2: ArrayLike) -> FloatArray:
    """Rician fading gain in dB drawn from two uniforms per link (0 dB when ``K`` is infinite)."""
    if k_factor is None or np.isinf(k_factor):
        return np.zeros(np.shape(u1))
    n1, n2 = normals_from_uniforms(u1, u2)
    gain = rician_power_gain(k_factor, n1, n2)
    return 10.0 * np.log10(np.maximum(gain, 1e-30))
