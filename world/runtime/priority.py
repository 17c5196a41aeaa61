"""The realtime world's scheduling priority (``--priority``; ``shoal run --world-priority``).

A realtime world must start each cycle on time, but on a busy machine its own processes (the
agent hosts, the router, the analyzer) want more CPU than the cores have, and Linux shares the
cores fairly: the world waits its turn and misses deadlines it would have kept alone. Raising
the world above them makes the kernel run it whenever it is ready; the others share what it
leaves (it sleeps most of a cycle), so they slow down a little instead of the world's clock.

- ``rr``: the POSIX round-robin real-time policy (``SCHED_RR``) at its lowest priority, 1: above
  every normal process. The kernel's real-time throttling (by default 95 % of each second) keeps
  a runaway world from locking the machine up.
- ``nice``: a nice value of -10 under the normal policy (about ten times the CPU share of a
  nice-0 process when the cores are contended; no promise of when it runs).
- ``auto`` (the default): ``rr``, else ``nice``, in realtime; nothing in lockstep, where every
  process waits for the slowest anyway.
- ``none``: leave the world as it was started.

Both need privilege (root, ``CAP_SYS_NICE``, or an ``ulimit -r`` / ``ulimit -e`` that allows
it). ``auto`` without it prints one line saying so and runs on at normal priority; an explicit
``rr`` or ``nice`` that cannot be had stops the world (it was asked for).

It is applied to the world's main thread, which runs every section of the cycle, before the
Zenoh session opens: the threads started after it (Zenoh's) inherit it, those started before
(numba's) keep theirs. Linux only; elsewhere the policy calls are missing and ``auto`` does
nothing.
"""

from __future__ import annotations

import argparse
import os

from shoal.errors import ShoalError

CHOICES = ("auto", "rr", "nice", "none")
RR_PRIORITY = 1
NICE = -10
REFUSED = "could not raise its scheduling priority"
"""How the refusal line begins: the launcher finds it in the world's output by this."""
HOW_TO_ALLOW = ("run it as root, give the Python interpreter CAP_SYS_NICE (sudo setcap "
                "cap_sys_nice+ep <python>), or allow it with `ulimit -r 1` / `ulimit -e 30`")


def add_priority_argument(parser: argparse.ArgumentParser, flag: str) -> None:
    """``flag`` (``--priority`` on ``shoal world``, ``--world-priority`` on ``shoal run``)."""
    parser.add_argument(
        flag, choices=CHOICES, default="auto",
        help="the realtime world's scheduling priority, above the agents' processes so that "
             "they cannot make it miss deadlines on a busy machine: rr (SCHED_RR 1), nice "
             "(-10), none; auto (default): rr, else nice, with one line saying so when neither "
             "is permitted (both need root or CAP_SYS_NICE; docs/deploy.md). Lockstep: none")


class PriorityError(ShoalError):
    """An explicitly asked-for priority that this process may not take."""


def raise_priority(choice: str, mode: str) -> str:
    """Apply ``choice`` to this thread for a world in clock ``mode``; a line saying what it did.

    The line is '' when nothing was asked. PriorityError when an explicit ``rr`` or ``nice``
    is refused; ``auto`` falls back to ``nice``, then to nothing, and says so in the line.
    """
    if choice not in CHOICES:
        raise PriorityError(f"--priority: expected one of {', '.join(CHOICES)}, got {choice!r}")
    if choice == "none" or (choice == "auto" and mode != "realtime"):
        return ""
    tries = ("rr", "nice") if choice == "auto" else (choice,)
    refused = []
    for how in tries:
        try:
            _apply(how)
        except (OSError, AttributeError) as exc:  # AttributeError: no such call on this OS
            refused.append(f"{how}: {getattr(exc, 'strerror', None) or exc}")
            continue
        return f"scheduling priority {describe(how)}"
    reasons = "; ".join(refused)
    if choice != "auto":
        raise PriorityError(f"--priority {choice}: not permitted ({reasons}); {HOW_TO_ALLOW}, "
                            "or use auto to run on without it")
    return (f"{REFUSED} ({reasons}): at normal priority it may "
            f"miss deadlines on a busy machine; {HOW_TO_ALLOW}, or pass --priority none "
            "(shoal run: --world-priority none) to leave it as it is without this line")


def describe(how: str) -> str:
    return f"SCHED_RR {RR_PRIORITY}" if how == "rr" else f"nice {NICE}"


def _apply(how: str) -> None:
    if how == "rr":
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(RR_PRIORITY))
    else:
        os.setpriority(os.PRIO_PROCESS, 0, NICE)  # Linux: this thread (and those it starts)
