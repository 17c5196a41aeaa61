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


DEFAULT_SCENARIO = "explorer_supporters"
"""The packaged scenario a command runs when none is named (``shoal.scenarios.DEFAULT``)."""
OVERRIDE_SEED = "override [simulation] seed"
"""The help of ``--seed`` for the commands whose seed replaces the scenario's."""


def add_scenario_arguments(parser: argparse.ArgumentParser, *, seed: str | None = None,
                           lists: bool = False) -> None:
    """The optional ``scenario`` positional every command that runs a scenario takes.

    With ``seed`` (its help text), also ``--seed``. :data:`DEFAULT_SCENARIO` is
    :data:`shoal.scenarios.DEFAULT` spelt again (a test keeps them equal): importing the
    scenarios imports numpy, and a command's ``--help`` stays quick without it.
    """
    tail = "; `shoal scenarios` lists them" if lists else ""
    parser.add_argument("scenario", nargs="?", default=None,
                        help=f"scenario file or packaged name (default: {DEFAULT_SCENARIO}{tail})")
    if seed is not None:
        parser.add_argument("--seed", type=SEED, default=None, help=seed)
