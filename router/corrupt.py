"""Bit errors in a frame delivered corrupted (``deliver_corrupted = true``).

The keyed error draw decides *whether* a frame has errors (probability ``PER``). Given that it
has, the number of bit errors ``k`` follows the binomial law of ``bits`` trials at ``BER``
conditioned on ``k ≥ 1`` (drawn by inverting its CDF), and the ``k`` positions are uniform
without replacement over the frame's bits (overhead bits first, then the payload; errors in
the overhead leave the payload intact but the frame is still reported corrupted). The draws
come from ``shoal.rng.stream(seed, "router", src, dst, frame)``, so they too depend only on the
reception's key.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import binom

from shoal.rng import stream


def error_count(bits: int, ber: float, u: float) -> int:
    """Number of bit errors ``k ≥ 1`` of ``Binomial(bits, ber)`` given ``k ≥ 1``, from ``u``."""
    if bits <= 0:
        return 0
    p0 = float(binom.pmf(0, bits, ber))
    k = int(binom.ppf(p0 + u * (1.0 - p0), bits, ber))
    return int(min(max(k, 1), bits))


def flip_bits(
    data: bytes, overhead_bits: int, ber: float, seed: int, src: int, dst: int, frame: int
) -> bytes:
    """``data`` with the bit errors of one corrupted reception applied."""
    total = overhead_bits + 8 * len(data)
    rng = stream(seed, "router", src, dst, frame)
    k = error_count(total, ber, float(rng.random()))
    positions = rng.choice(total, size=k, replace=False) - overhead_bits
    positions = positions[positions >= 0]
    buf = np.frombuffer(data, dtype=np.uint8).copy()
    np.bitwise_xor.at(buf, positions // 8, (1 << (positions % 8)).astype(np.uint8))
    return buf.tobytes()
