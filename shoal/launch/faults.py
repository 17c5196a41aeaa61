"""Exact-tick faults in lockstep: pause the world, step it to the fault's tick, kill, resume.

The launcher follows ``world/clock`` with some latency (its own process has to be scheduled), and
a lockstep world may run hundreds of ticks per second, so killing "when the clock says T" lands
some ticks late on a busy machine. In lockstep the launcher instead drives ``world/ctl``:

1. ``pause`` — as soon as the world answers, usually while it still waits for its agents to
   join, so it starts paused at tick 0 — and wait until its tick stops moving (it finishes any
   cycle in flight);
2. ``step N`` with ``N = fault tick - current tick``, where the fault tick is
   ``ceil(at / dt)``: the world runs N cycles at full speed and pauses again *before* publishing
   the fault tick's senses;
3. SIGKILL the fault's processes and wait (up to ``death_wait`` s) until the world's status counts
   them gone (their liveliness tokens go within milliseconds);
4. the next fault the same way, or ``resume``.

So the world marks the agents dead at exactly the fault tick, whatever the machine's load.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

Status = Callable[[], dict[str, Any] | None]
Command = Callable[[dict[str, Any]], bool]

MAX_STEP = 1_000_000


def fault_tick(at: float, dt: float) -> int:
    """The first tick whose time ``tick * dt`` is at or after ``at`` simulated seconds."""
    return max(0, math.ceil(at / dt - 1e-9))


def quiet_tick(status: Status, *, settle: float = 0.03, timeout: float = 5.0) -> int | None:
    """The tick of a paused world once two readings ``settle`` s apart agree (None: no reply)."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        st = status()
        if st is None:
            return None
        tick = int(st.get("tick", -1))
        if tick == last and st.get("paused"):
            return tick
        last = tick
        time.sleep(settle)
    return last


def step_to(target: int, status: Status, command: Command, *, timeout: float = 600.0,
            stopped: Callable[[], bool] = lambda: False,
            seen: Callable[[dict[str, Any]], None] = lambda st: None) -> int | None:
    """Step a paused world until its tick is ``target``; the tick reached (None: no reply)."""
    tick = quiet_tick(status)
    if tick is None:
        return None
    deadline = time.monotonic() + timeout
    while tick < target and time.monotonic() < deadline and not stopped():
        if not command({"v": 1, "cmd": "step", "n": min(MAX_STEP, target - tick)}):
            return tick
        while time.monotonic() < deadline and not stopped():
            st = status()
            if st is None:
                return None
            seen(st)
            reached = int(st.get("tick", -1))
            if reached >= target:
                break
            time.sleep(0.005 if target - reached < 50 else 0.02)
        quiet = quiet_tick(status)
        if quiet is None:
            return None
        tick = quiet
    return tick


def wait_alive_at_most(status: Status, expected: int, timeout: float) -> bool:
    """Wait until the world counts at most ``expected`` alive agents."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = status()
        if st is not None and int(st.get("alive", expected + 1)) <= expected:
            return True
        time.sleep(0.005)
    return False


def lockstep_faults(self: Any) -> None:
    """Pause, step to each fault's exact tick, kill, wait for the deaths, resume.

    ``self`` is the :class:`~shoal.launch.launcher.Launcher` (its ctl, faults, progress).
    """
    if not self.command({"cmd": "pause"}):
        return
    try:
        while self.faults and not self.stop_event.is_set():
            fault = self.faults[0]
            target = fault_tick(fault.at, self.dt)
            if self.total_ticks is not None and target >= self.total_ticks:
                self.faults.clear()  # the run ends first
                break
            tick = step_to(target, self.status, self.command,
                           stopped=self.stop_event.is_set, seen=lambda st: _show(self, st))
            if tick is None or self.stop_event.is_set():
                break
            self.started = True
            self.faults.pop(0)
            alive = int((self.status() or {}).get("alive", 0))
            victims = {i for t in fault.kill if isinstance(t, int)
                       for i in (self._by_id[t].ids if t in self._by_id else ())
                       if self._by_id[i].running}
            self.progress.say(self.execute(fault, tick * self.dt, tick))
            wait_alive_at_most(self.status, alive - len(victims), 2.0)
    finally:
        self.command({"cmd": "resume"})


def _show(self: Any, status: dict[str, Any]) -> None:
    status = dict(self._fresh(status), paused=False)  # paused only between fault steps
    if status.get("started"):
        self.last_status = status
    self.progress.ticks(int(status.get("tick", 0)), self.total_ticks, status)
