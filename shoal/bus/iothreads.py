"""Keep Zenoh's I/O threads from preempting the simulation's own thread at every wake-up.

Zenoh runs its transport on a few Rust threads of our process (named ``app-0``, ``acc-0``,
``tx-0``, ``rx-0``, ``rx-1``, ``net-0``, ...). A put into an idle link wakes the ``tx`` thread;
Linux places a woken thread beside the one that woke it and lets it preempt that thread at
once, so the Python thread that is putting a cycle's messages is pushed off its core while
``tx`` writes the first message alone, then again for the second, and so on until the puts
outrun the writes.

:func:`batch_zenoh_threads` gives those threads the ``SCHED_BATCH`` policy (same nice value,
no privilege needed): a woken batch thread does not preempt the running one, so it runs on
the other core or as soon as the Python thread waits, and a cycle's messages leave in one
write (the puts' wall times and ``bench/cycle.py``'s cycle rates before and after are in
bench/README.md). ``tx`` and ``rx`` start with the first link, so the world sets them once its
agents have joined. Linux only; elsewhere it does nothing.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

log = logging.getLogger("shoal.bus.iothreads")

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


_threads_seen = -1


def batch_new_zenoh_threads() -> None:
    """:func:`batch_zenoh_threads` again if this process's thread count changed since last time.

    Zenoh starts threads after the first links too (a runtime first used later, a blocking
    pool growing), and a world with the native front runs a second Zenoh beside
    zenoh-python's. The world calls this once a second: counting ``/proc/self/task`` is one
    directory listing, and the threads are only walked when the count moved.
    """
    global _threads_seen
    try:
        count = len(os.listdir(_TASKS))
    except OSError:
        return
    if count != _threads_seen:
        _threads_seen = count
        batch_zenoh_threads()
