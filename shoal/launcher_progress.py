"""The launcher's progress display: one refreshing line on a terminal, periodic lines otherwise.

The figures come from the world's ``world/ctl`` status (polled a few times a second, so the
display costs the world nothing per tick): tick, simulated time, alive agents, cycle rate.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import Any, TextIO


def format_progress(status: Mapping[str, Any], total_ticks: int | None) -> str:
    """``tick 1200/6000  t 12.00 s  alive 11/11  1012 cycles/s`` from a ctl status."""
    tick = int(status.get("tick", 0))
    total = f"/{total_ticks}" if total_ticks else ""
    parts = [f"tick {tick}{total}", f"t {float(status.get('time', 0.0)):.2f} s"]
    if "alive" in status:
        parts.append(f"alive {status['alive']}/{status.get('agents', '?')}")
    rate = status.get("cycle_rate")
    if rate is not None:
        parts.append(f"{float(rate):.0f} cycles/s")
    if status.get("paused"):
        parts.append("paused")
    elif not status.get("started", True):
        parts.append(f"waiting for joins ({status.get('joined', 0)}/{status.get('agents', '?')})")
    return "  ".join(parts)


class Progress:
    """Prints progress lines: ``\\r``-refreshed on a TTY, one every ``every`` seconds otherwise."""

    def __init__(self, out: TextIO | None = None, *, every: float = 2.0,
                 quiet: bool = False) -> None:
        self.out = out or sys.stdout
        self.tty = bool(getattr(self.out, "isatty", lambda: False)())
        self.every = every
        self.quiet = quiet
        self._last = -1e9
        self._width = 0

    def restart(self) -> None:
        """Print the next non-TTY update at once."""
        self._last = -1e9

    def update(self, line: str) -> None:
        if self.quiet:
            return
        if self.tty:
            pad = max(0, self._width - len(line))
            self.out.write("\r" + line + " " * pad)
            self.out.flush()
            self._width = len(line)
            return
        now = time.monotonic()
        if now - self._last >= self.every:
            self._last = now
            self.say(line)

    def say(self, line: str) -> None:
        """A line that stays (also breaks a refreshing line on a TTY)."""
        if self.tty and self._width:
            self.out.write("\n")
            self._width = 0
        self.out.write(line + "\n")
        self.out.flush()

    def finish(self, line: str | None = None) -> None:
        if self.tty and self._width:
            self.out.write("\n")
            self._width = 0
        if line and not self.quiet:
            self.say(line)
