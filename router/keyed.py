"""Counter-based random draws keyed by (seed, sender, receiver, frame, draw).

Every random decision the router makes about one reception — the fading gain, the error draw —
is a pure function of the scenario seed, the sender id, the receiver id, the sender's frame
number and a small draw index. Results therefore do not depend on the order in which frames
arrive or on how many other frames the router handles; two runs with the same seed and the same
transmissions make exactly the same decisions.

Creating a ``numpy.random.Generator`` per reception (``shoal.rng.stream(seed, "router", src,
dst, frame)``) is far too slow for a million link evaluations a second (bench/README.md), so
the keyed stream is a counter-based hash: SplitMix64's finaliser (Steele, Lea & Flood, "Fast
splittable pseudorandom number generators", 2014; the same mixer that seeds xoshiro) applied in
a chain::

    k₀ = word(seed)                    # 64 bits from shoal.rng.seed_sequence(seed, "router")
    h  = mix(mix(mix(k₀ ⊕ src) ⊕ frame) ⊕ mix(dst + φ))
    uᵢ = (mix(h + (i+1)·φ) >> 11) · 2⁻⁵³   # uniform in [0, 1), 53 bits

with ``φ = 0x9E3779B97F4A7C15``. ``tests/test_router_keyed.py`` checks uniformity (χ²),
independence between draws, keys and neighbouring frames, and order independence. The bit
flips of a frame delivered corrupted, which are rare and need many draws, come from the
ordinary ``shoal.rng.stream(seed, "router", src, dst, frame)`` generator.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.rng import seed_sequence

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_S11 = np.uint64(11)
_TO_UNIT = 1.0 / float(1 << 53)

# Draw indices within one reception's stream.
DRAW_FADING_1 = 0
DRAW_FADING_2 = 1
DRAW_ERROR = 2


@numba.njit(inline="always")
def _mix(z):
    """SplitMix64's finaliser of one 64-bit word (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True, nogil=True)
def _mix64_kernel(x: NDArray[np.uint64], add: np.uint64, out: NDArray[np.uint64]) -> None:
    for i in range(x.size):
        out[i] = _mix(x[i] + add)


@numba.njit(cache=True, nogil=True)
def _candidate_keys(senders, frame_word, receivers, receiver_word, f_out, r_out, key_out):
    """Every (transmission, other receiver) pair of a batch and its key, in one pass.

    Transmission-major, receivers in the order given, a sender never its own receiver: the
    pairs and order of ``np.repeat`` / ``np.tile`` masked by ``r != src``, with the key
    ``mix(frame_word ⊕ receiver_word)`` of :func:`reception_words`. Returns how many.
    """
    m = 0
    for i in range(senders.size):
        s, fw = senders[i], frame_word[i]
        for j in range(receivers.size):
            if receivers[j] != s:
                f_out[m] = i
                r_out[m] = receivers[j]
                key_out[m] = _mix(fw ^ receiver_word[j])
                m += 1
    return m


def candidate_keys(senders: NDArray[np.int64], frame_word: NDArray[np.uint64],
                   receivers: NDArray[np.int64]) -> tuple[NDArray, NDArray, NDArray[np.uint64]]:
    """``(transmission index, receiver, key)`` of every transmission and every other receiver.

    The key of each pair is ``reception_words(frame_word[f], receiver_words(r))``; one compiled
    pass instead of a dozen array passes over the batch's receptions.
    """
    senders = np.ascontiguousarray(senders, np.int64)
    receivers = np.ascontiguousarray(receivers, np.int64)
    n = senders.size * receivers.size
    f, r, key = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.uint64)
    m = _candidate_keys(senders, np.ascontiguousarray(frame_word, np.uint64), receivers,
                        receiver_words(receivers), f, r, key)
    return f[:m], r[:m], key[:m]


def mix64(x: NDArray[np.uint64], add: int | np.uint64 = 0) -> NDArray[np.uint64]:
    """SplitMix64's finaliser of ``x + add``: a bijective avalanche mix of 64-bit words.

    Wrapping arithmetic, one compiled loop; tests/reference/keyed.py is its numpy twin.
    """
    shape = np.shape(x)
    z = np.ascontiguousarray(x, dtype=np.uint64).reshape(-1)
    out = np.empty_like(z)
    _mix64_kernel(z, np.uint64(add), out)
    return out.reshape(shape)


def seed_word(seed: int) -> np.uint64:
    """The 64-bit key word of the router's keyed stream for a scenario ``seed``."""
    return np.uint64(seed_sequence(seed, "router", "keyed").generate_state(1, np.uint64)[0])


def _u64(values: ArrayLike) -> NDArray[np.uint64]:
    return np.asarray(values, dtype=np.int64).astype(np.uint64)


def receiver_words(dst: ArrayLike) -> NDArray[np.uint64]:
    """Per-receiver words ``mix(dst + φ)`` (cache them: they depend on the id only)."""
    return mix64(_u64(dst), GOLDEN)


def frame_words(key: np.uint64, src: ArrayLike, frame: ArrayLike) -> NDArray[np.uint64]:
    """Per-transmission words ``mix(mix(k₀ ⊕ src) ⊕ frame)``."""
    return mix64(mix64(np.uint64(key) ^ _u64(src)) ^ _u64(frame))


def reception_words(
    frame_word: NDArray[np.uint64], receiver_word: NDArray[np.uint64]
) -> NDArray[np.uint64]:
    """The key ``h`` of one reception: ``mix(frame_word ⊕ receiver_word)`` (broadcasts)."""
    return mix64(np.asarray(frame_word, np.uint64) ^ np.asarray(receiver_word, np.uint64))


def uniform(h: NDArray[np.uint64], draw: int) -> NDArray[np.float64]:
    """Draw number ``draw`` (0, 1, 2, ...) of the keyed streams ``h``: uniforms in [0, 1)."""
    with np.errstate(over="ignore"):
        offset = np.uint64(draw + 1) * GOLDEN
    z = mix64(np.asarray(h, np.uint64), offset)
    return (z >> _S11).astype(np.float64) * _TO_UNIT


def keyed_uniform(
    seed: int, src: ArrayLike, dst: ArrayLike, frame: ArrayLike, draw: int = 0
) -> NDArray[np.float64]:
    """Uniform in [0, 1) for (seed, src, dst, frame, draw), broadcasting over the arrays."""
    h = reception_words(frame_words(seed_word(seed), src, frame), receiver_words(dst))
    return uniform(h, draw)
