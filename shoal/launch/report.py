"""The end of a run: how it ended (finished, interrupted, stopped early), what happened, where.

The finish line is the world's own final tick (its ``stopped at tick N`` line is the authority:
its last clock may not reach the launcher before the session closes); the alive count on it
is the last one seen while the run was going (after the stop every agent leaves, and "alive 0"
would say nothing). Then the summary: simulated and wall time, deaths and what caused them,
dockings, message deliveries and losses, the headline metrics, the run folder.
"""

from __future__ import annotations

import re
import sys
import time
from typing import Any

from shoal.launch.procs import stop_all

STOP_LINE = re.compile(rb"stopped at tick (\d+)")


def world_stop_tick(lines: list[Any]) -> int | None:
    """The tick in the world's ``stopped at tick N`` line, if it printed one."""
    for line in reversed(lines):
        raw = line.encode() if isinstance(line, str) else line
        match = STOP_LINE.search(raw)
        if match:
            return int(match.group(1))
    return None


def ending(launcher: Any, tick: int | None) -> str:
    """``finished``, ``interrupted`` or ``stopped early`` for the final tick."""
    if launcher.interrupted:
        return "interrupted"
    total = launcher.total_ticks
    if tick is not None and total is not None and tick < total:
        return "stopped early (shoal ctl stop, or a signal to the world)"
    return "finished"


def report(launcher: Any) -> int:
    """Print the finish line and the summary; return the exit status."""
    p = launcher.progress
    p.finish()
    final = launcher._fresh(dict(launcher.last_status))
    stopped = world_stop_tick(launcher.world.stdout_lines())
    if stopped is not None and stopped > int(final.get("tick", -1)):
        final["tick"] = stopped
    tick = int(final["tick"]) if "tick" in final else None
    total = launcher.total_ticks
    dt = launcher.dt
    wall = (launcher.wall_end or time.monotonic()) - (launcher.wall_ticking
                                                       or launcher.wall_start)
    if tick is not None:
        of = f"/{total}" if total else ""
        p.say(f"{ending(launcher, tick)}: tick {tick}{of}, {tick * dt:.2f} s simulated in "
              f"{wall:.1f} s wall ({tick / max(wall, 1e-9):.0f} ticks/s), alive "
              f"{final.get('alive', '?')}/{final.get('agents', '?')}")
    elif launcher.interrupted:
        p.say("interrupted before the first tick")
    router = any(c.role == "router" for c in launcher.components)
    for line in launcher.tally.lines(killed=launcher.killed, router=router):
        p.say(f"  {line}")
    for line in launcher.world.stdout_lines()[-2:]:
        p.say(f"  {line}")
    p.say(f"  run folder {launcher.folder}")
    failed = [c for c in launcher.components if c.failed]
    forced = [c.name for c in launcher.components if c.forced]
    if forced:
        p.say(f"had to SIGKILL: {', '.join(forced)}")
    for c in failed:
        print(f"shoal run: {c.name} failed ({c.describe_exit()}); last lines of "
              f"{c.err_path}:", file=sys.stderr)
        for line in c.stderr_tail():
            print(f"    {line}", file=sys.stderr)
    if failed:
        return 1
    return 130 if launcher.interrupted else 0


def startup_failed(launcher: Any, exc: Any) -> int:
    """Report a start-up that did not complete; stop what did start; the exit status."""
    launcher.progress.finish()
    stop_all(launcher.components, grace=1.0, term=1.0)
    if launcher.interrupted:
        print("shoal run: interrupted during start-up", file=sys.stderr)
        return 130
    print(f"shoal run: {exc}", file=sys.stderr)
    c = exc.component
    if c is not None:
        print(f"shoal run: {c.name} {c.describe_exit()}; last lines of {c.err_path}:",
              file=sys.stderr)
        for line in c.stderr_tail():
            print(f"    {line}", file=sys.stderr)
        if c.poll() == 2:
            return 2  # the component said: bad input
    return 1


def report_exits(self: Any) -> None:
    """Say once how each child of ``launcher`` (``self``) that ended mid-run ended."""
    for c in self.components[1:]:
        if c.name in self._reported or c.poll() is None:
            continue
        if c.failed:
            self._reported.add(c.name)
            self.progress.say(f"{c.name} failed ({c.describe_exit()})")
        elif not c.killed and c.poll() and c.poll() < 0:
            self._reported.add(c.name)
            for i in c.ids:
                self.killed[i] = f"{c.describe_exit()} from outside the launcher"
            self.progress.say(f"{c.name} was {c.describe_exit()} from outside the launcher"
                              " (shoal kill?)")
