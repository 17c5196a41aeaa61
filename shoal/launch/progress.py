"""The launcher's progress display, drawn by rich: a bar with percentage, elapsed time and ETA.

On a terminal it is one live line (``rich.progress``) under the lines that stay (start-up,
faults, the summary); otherwise (a pipe, a log file, CI) the same figures are printed as a plain
line every ``every`` seconds. Either way rich's task keeps the counts, so the percentage and the
ETA (from rich's speed estimate over the last ticks) are the same in both. rich was chosen over
tqdm because its live display keeps lines printed above it intact and it has no extra deps here.

The figures come from the world's ``world/ctl`` status and ``world/clock`` (polled a few times
a second, so the display costs the world nothing per tick): tick, simulated time, alive agents,
cycle rate.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Mapping
from datetime import timedelta
from typing import Any, TextIO

from rich.console import Console
from rich.progress import (
    BarColumn,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.progress import Progress as RichProgress


def format_status(status: Mapping[str, Any]) -> str:
    """``t 12.00 s  alive 11/11  1012/s`` (cycles per wall second) from a ctl status."""
    parts = [f"t {float(status.get('time', 0.0)):.2f} s"]
    if "alive" in status:
        parts.append(f"alive {status['alive']}/{status.get('agents', '?')}")
    rate = status.get("cycle_rate")
    if rate:
        parts.append(f"{float(rate):.0f}/s")
    if status.get("paused"):
        parts.append("paused")
    return "  ".join(parts)


def _clock(seconds: float | None) -> str:
    return "-:--:--" if seconds is None else str(timedelta(seconds=int(seconds)))


class Progress:
    """Progress of one run: ``starting`` lines, then ``ticks``; ``say`` for lines that stay."""

    def __init__(self, out: TextIO | None = None, *, every: float = 2.0,
                 quiet: bool = False) -> None:
        self.out = out or sys.stdout
        self.tty = bool(getattr(self.out, "isatty", lambda: False)())
        self.every = every
        self.quiet = quiet
        self._last = -1e9
        self._last_start = ""
        live = self.tty and not quiet
        self.bar = RichProgress(  # fits 80 columns: "3998/6000 ━━━ 67% 0:00:39 ETA 0:00:20 t ..."
            TextColumn("{task.description}"), BarColumn(bar_width=10), TaskProgressColumn(),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            TextColumn("{task.fields[info]}"),
            console=Console(file=self.out, force_terminal=live or None), disable=not live,
            transient=False, refresh_per_second=4)
        self.task: Any = None
        self._live = False

    def _console_print(self, line: str) -> None:
        if self._live:
            self.bar.console.print(line, markup=False, highlight=False, soft_wrap=True)
        else:
            self.out.write(line + "\n")
            self.out.flush()

    def starting(self, line: str) -> None:
        """A start-up line: refreshed in place on a terminal, every few seconds otherwise."""
        if self.quiet:
            return
        if self.tty:  # one terminal line, refreshed in place (a wrapped line would not be)
            line = line[:max(20, shutil.get_terminal_size().columns - 1)]
            self.out.write("\r" + line.ljust(len(self._last_start)))
            self.out.flush()
            self._last_start = line
            return
        self._periodic(line)

    def _periodic(self, line: str) -> None:
        now = time.monotonic()
        if now - self._last >= self.every:
            self._last = now
            self._console_print(line)

    def ticks(self, tick: int, total: int | None, status: Mapping[str, Any]) -> None:
        """The run is at ``tick`` of ``total``."""
        if self.quiet:
            return
        info = format_status(status)
        if self.task is None:
            self._end_starting()
            self.task = self.bar.add_task("tick", total=total, info=info)
            if self.tty:
                self.bar.start()
                self._live = True
            self._last = -1e9
        self.bar.update(self.task, completed=tick, info=info,
                        description=f"{tick}" + (f"/{total}" if total else ""))
        if not self.tty:
            task = self.bar.tasks[0]
            pct = f"  {task.percentage:3.0f}%" if total else ""
            self._periodic(f"tick {tick}{f'/{total}' if total else ''}{pct}  {info}  elapsed "
                           f"{_clock(task.elapsed)}  ETA {_clock(task.time_remaining)}")

    def _end_starting(self) -> None:
        if self.tty and self._last_start:
            self.out.write("\r" + " " * len(self._last_start) + "\r")
            self.out.flush()
            self._last_start = ""

    def say(self, line: str) -> None:
        """A line that stays (printed above the live bar on a terminal)."""
        self._end_starting()
        self._console_print(line)

    def finish(self) -> None:
        """Stop the live display (its last frame stays on screen)."""
        self._end_starting()
        if self._live:
            self.bar.stop()
            self._live = False
