"""The world's two clocks: wall-clock pacing (realtime) and the lockstep gate.

Realtime: :class:`RealtimePacer` schedules cycle ``k`` to start at ``start + k * cycle`` on the
monotonic clock. A cycle whose work ends after the next cycle's start is a *deadline miss*: it
is counted, and the schedule restarts from now (the world never tries to "catch up" with a
burst of short cycles, which would break the one-action-per-cycle model).

Lockstep: :class:`LockstepGate` is armed at the start of tick ``t`` with the set of live agents
the world waits for; the act ingress calls :meth:`LockstepGate.arrived` with the agents whose acts
with tick ``t`` it accepted and the liveliness tracker calls :meth:`LockstepGate.gone` when a token
disappears. The world drains the act channel on its own thread until the gate is done; when
the channel is empty it blocks in ``recv()``, and :class:`Waker` ends that block on a death, a
stop or the lockstep deadline.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable


class RealtimePacer:
    """Paces cycles of ``cycle`` seconds against ``time.perf_counter`` and counts misses.

    For each miss it keeps what the cycle was made of: ``last_work``, the wall time from the
    cycle's actual start to the end of its work, and ``last_late_start``, how late the cycle
    started against its schedule (a sleep that overslept). A miss whose work fits in the cycle
    is a *late start* (``late_starts``): the process was not run in time (a loaded or paused
    machine), not a cycle whose work is too long.
    """

    def __init__(self, cycle: float, clock=time.perf_counter, sleep=time.sleep) -> None:
        self.cycle = float(cycle)
        self._clock = clock
        self._sleep = sleep
        self.deadline_misses = 0
        self.late_starts = 0
        self.cycles = 0
        self.worst_overrun = 0.0
        self.worst_work = 0.0
        self.last_work = 0.0
        self.last_late_start = 0.0
        self._started = self._clock()
        self._next = self._started + self.cycle

    def restart(self) -> None:
        """Start a fresh schedule from now (after a pause, or when the cycle length changes)."""
        self._started = self._clock()
        self._next = self._started + self.cycle

    def set_cycle(self, cycle: float) -> None:
        self.cycle = float(cycle)
        self.restart()

    def wait_next(self, interrupted: threading.Event | None = None) -> float:
        """End the current cycle: sleep until the next one starts; return the overrun (s, ≥ 0).

        An overrun > 0 is a deadline miss: the work of this cycle ended after the next cycle
        should have started. The schedule then restarts from now.
        """
        self.cycles += 1
        now = self._clock()
        work = now - self._started
        self.worst_work = max(self.worst_work, work)
        overrun = now - self._next
        if overrun > 0.0:
            self.deadline_misses += 1
            self.worst_overrun = max(self.worst_overrun, overrun)
            self.last_work = work
            self.last_late_start = max(0.0, self._started - (self._next - self.cycle))
            if work <= self.cycle:
                self.late_starts += 1
            self._started = now
            self._next = now + self.cycle
            return overrun
        remaining = self._next - now
        if interrupted is not None:
            interrupted.wait(remaining)
        else:
            self._sleep(remaining)
        self._started = self._clock()
        self._next += self.cycle
        return 0.0

    @property
    def miss_fraction(self) -> float:
        return self.deadline_misses / self.cycles if self.cycles else 0.0


class LockstepGate:
    """Waits, for one tick, until every live agent has sent an act for that tick."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._pending: set[int] = set()
        self._tick = -1
        self.timeouts = 0
        self.late_agents = 0

    def arm(self, tick: int, waiting_for: Iterable[int]) -> None:
        """Start waiting for ``waiting_for``'s acts with ``tick``."""
        with self._lock:
            self._tick = int(tick)
            self._pending = set(waiting_for)
            if self._pending:
                self._done.clear()
            else:
                self._done.set()

    def arrived(self, agent_ids: Iterable[int], tick: int) -> None:
        """Acts with ``tick`` from ``agent_ids`` arrived (the act intake, once per batch)."""
        with self._lock:
            if tick != self._tick or not self._pending:
                return
            self._pending.difference_update(agent_ids)
            if not self._pending:
                self._done.set()

    def gone(self, agent_id: int) -> None:
        """``agent_id`` died: stop waiting for it (callback thread)."""
        with self._lock:
            self._pending.discard(agent_id)
            if not self._pending:
                self._done.set()

    def done(self) -> bool:
        """Whether nobody is pending any more (or the wait was interrupted)."""
        return self._done.is_set()

    def interrupt(self) -> None:
        """Wake a waiting :meth:`wait` at once (stop, pause, signal)."""
        self._done.set()

    def wait(self, timeout: float) -> list[int]:
        """Block until nobody is pending or ``timeout`` passes; return who never answered."""
        self._done.wait(timeout)
        with self._lock:
            missing = sorted(self._pending)
            self._pending = set()
            self._tick = -1
        if missing:
            self.timeouts += 1
            self.late_agents += len(missing)
        return missing


class SectionTimes:
    """Wall time spent per named section of the cycle (for ``status.cycle_ms``).

    ``mark(name)`` charges the time since the previous mark to ``name``; a mark is one clock
    read and one dict update, cheap enough to leave on in every run.
    """

    def __init__(self) -> None:
        self.total: dict[str, float] = {}
        self.cycles = 0
        self._last = time.perf_counter()

    def start(self) -> None:
        self._last = time.perf_counter()

    def mark(self, name: str) -> None:
        now = time.perf_counter()
        self.total[name] = self.total.get(name, 0.0) + (now - self._last)
        self._last = now

    def mean_ms(self) -> dict[str, float]:
        """Mean milliseconds per cycle of every section so far."""
        n = max(self.cycles, 1)
        return {name: round(1e3 * t / n, 4) for name, t in self.total.items()}


class Waker:
    """Ends a blocking ``recv()`` on the act channel: a session-local put on a wake key.

    The lockstep wait drains the act channel on the world's own thread and blocks in
    ``recv()`` when it is empty; a death, a stop or the lockstep deadline must end that block.
    :meth:`wake` puts an empty message on ``key`` (delivered only inside this session);
    :meth:`arm` makes a watchdog thread call it at a deadline unless :meth:`disarm` comes first.
    """

    def __init__(self, put: Callable[[], None]) -> None:
        self._put = put
        self._cond = threading.Condition()
        self._deadline: float | None = None
        self._sleeping_until: float | None = None  # the watchdog's own wake time (None: untimed)
        self._closed = False
        self._thread = threading.Thread(target=self._watch, name="shoal-world-waker",
                                        daemon=True)
        self._thread.start()

    def wake(self) -> None:
        try:
            self._put()
        except Exception:  # noqa: BLE001, S110 - the session is closing: nobody to wake
            pass

    def arm(self, deadline: float) -> None:
        """Wake at ``deadline`` (``time.perf_counter`` seconds).

        The watchdog is only notified when it would otherwise sleep past ``deadline``: in a
        lockstep run every cycle arms (about now + 0.2 s) and disarms, and a notify per cycle
        was one extra thread wake-up (and GIL hand-off) per cycle.
        """
        with self._cond:
            self._deadline = deadline
            if self._sleeping_until is None or self._sleeping_until > deadline:
                self._cond.notify()

    def disarm(self) -> None:
        """Do not wake (the watchdog finds nothing to do when its own timed wait ends)."""
        with self._cond:
            self._deadline = None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(2.0)

    def _watch(self) -> None:
        with self._cond:
            while not self._closed:
                if self._deadline is None:
                    self._sleeping_until = None
                    self._cond.wait()
                    continue
                remaining = self._deadline - time.perf_counter()
                if remaining > 0:
                    self._sleeping_until = self._deadline
                    self._cond.wait(remaining)
                    continue
                self._sleeping_until = None
                self._deadline = None
                self._cond.release()
                try:
                    self.wake()
                finally:
                    self._cond.acquire()
