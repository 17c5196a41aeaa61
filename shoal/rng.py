"""Deterministic random streams derived from a scenario's seed.

Every random draw in shoal comes from an explicitly passed ``numpy.random.Generator``. Components
get independent streams keyed by name (and optionally integers such as an agent id or a frame
number), so a run's results do not depend on the order in which components draw.

>>> a = stream(7, "terrain"); b = stream(7, "terrain")
>>> bool(a.random() == b.random())
True
"""

from __future__ import annotations

import hashlib

import numpy as np


def _key_words(key: str | int) -> list[int]:
    if isinstance(key, (int, np.integer)):
        value = int(key)
        if value < 0:
            raise ValueError(f"stream keys must be non-negative integers or strings, got {value}")
        return [value & 0xFFFFFFFF, value >> 32]
    digest = hashlib.blake2b(str(key).encode(), digest_size=8).digest()
    return [int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:], "little")]


def seed_sequence(seed: int, *keys: str | int) -> np.random.SeedSequence:
    """The ``SeedSequence`` for ``seed`` and a path of keys (names or non-negative integers)."""
    words: list[int] = []
    for key in keys:
        words.extend(_key_words(key))
    return np.random.SeedSequence(entropy=int(seed), spawn_key=tuple(words))


def stream(seed: int, *keys: str | int) -> np.random.Generator:
    """An independent ``Generator`` for ``seed`` and a path of keys, e.g. ``stream(s, "world")``."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, *keys)))
