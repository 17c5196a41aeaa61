"""Keep Zenoh's I/O threads from preempting the simulation's own thread at every wake-up.

Zenoh runs its transport on a few Rust threads of our process (named ``app-0``, ``acc-0``,
``tx-0``, ``rx-0``, ``rx-1``, ``net-0``, ...). A put into an idle link wakes the ``tx`` thread;
Linux places a woken thread beside the one that woke it and lets it preempt that thread at
once, so the Python thread that is putting a cycle's messages is pushed off its core while
``tx`` writes the first message alone, then again for the second, and so on until the puts
outrun the writes. In the agent host of the default scenario (11 acts a cycle) the first four
puts of each burst took 62, 39, 32 and 23 µs of wall time for 14, 7, 6 and 4 µs of the
thread's own CPU time (the rest ~1.3 µs); the host's main thread was preempted ~6 times a
cycle.

:func:`batch_zenoh_threads` gives those threads the ``SCHED_BATCH`` policy (same nice value,
no privilege needed): a woken batch thread does not preempt the running one, so it runs on
the other core or as soon as the Python thread waits, and a cycle's messages leave in one
write. With it the host's first put took 5.6 µs and the rest under 1 µs, and
``bench/cycle.py``'s default scenario went from a median of 1088 to 1186 lockstep cycles/s over
five alternating runs with the host's threads set, 1243 with the world's set as well (at that
time only those that had started: ``tx`` and ``rx`` start with the first link, so the world now
sets them once its agents have joined); the next full bench run gave 1232-1337. Linux only;
elsewhere it does nothing.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

log = logging.getLogger("shoal.iothreads")

ZENOH_THREAD_PREFIXES: tuple[str, ...] = ("app-", "acc-", "tx-", "rx-", "net-")
"""How Zenoh's runtimes name their worker threads (``<runtime>-<n>``)."""

_TASKS = Path("/proc/self/task")


def zenoh_threads() -> list[tuple[int, str]]:
    """``(thread id, name)`` of this process's Zenoh runtime threads (empty off Linux)."""
    found: list[tuple[int, str]] = []
    try:
        tids = sorted(_TASKS.iterdir(), key=lambda p: int(p.name))
    except OSError:
        return found
    for task in tids:
        try:
            name = (task / "comm").read_text().strip()
        except OSError:  # the thread ended while we looked
            continue
        if name.startswith(ZENOH_THREAD_PREFIXES):
            found.append((int(task.name), name))
    return found


def batch_zenoh_threads() -> list[str]:
    """Give every Zenoh runtime thread of this process ``SCHED_BATCH``; the names it set.

    Call it once the session has its links: Zenoh starts the ``tx`` and ``rx`` runtimes (and
    their threads) with the first link, not when the session opens. Calling it again is
    harmless. A thread the kernel refuses is logged and left as it was: this is tuning, never
    a reason to fail.
    """
    policy = getattr(os, "SCHED_BATCH", None)
    if policy is None or not hasattr(os, "sched_setscheduler"):
        return []
    done: list[str] = []
    for tid, name in zenoh_threads():
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(0))
        except OSError as exc:
            log.debug("cannot set SCHED_BATCH on %s (%d): %s", name, tid, exc)
            continue
        done.append(name)
    return done
