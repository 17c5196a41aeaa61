"""Range-checked argparse types: every number on a shoal command line is checked where it is read.

``type=count(1)`` accepts integers >= 1, ``type=seconds(0.0, open_low=True)`` positive seconds,
``type=PORT`` a TCP port. A bad value is an argparse error (exit status 2) that names the flag
and says what was expected, e.g. ``shoal run: error: argument --ticks: expected an integer >= 1,
got -5``, before any process starts.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def count(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An integer in ``[lo, hi]`` (no upper bound when ``hi`` is None)."""
    want = f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"expected {want}, got {value}")
        return value

    parse.__name__ = "integer"  # what argparse names in its own messages
    return parse


def seconds(lo: float = 0.0, hi: float | None = None, *,
            open_low: bool = False) -> Callable[[str], float]:
    """A finite number of seconds ``>= lo`` (``> lo`` with ``open_low``), at most ``hi``."""
    bound = f"> {lo:g}" if open_low else f">= {lo:g}"
    want = f"a number of seconds {bound}" + ("" if hi is None else f" and <= {hi:g}")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        low_bad = value <= lo if open_low else value < lo
        if not math.isfinite(value) or low_bad or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text}")
        return value

    parse.__name__ = "seconds"
    return parse


PORT = count(1, 65535)
"""A TCP port number."""
SEED = count(0, 2**63 - 1)
"""A scenario seed (seeds are non-negative: they derive numpy Generators)."""
AGENT_ID = count(0, 10**9)
"""An agent id."""
