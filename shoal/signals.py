"""SIGINT/SIGTERM handlers that never take a lock on the thread they interrupt.

A Python signal handler runs on the main thread between two bytecodes, possibly while that
thread holds the very lock the handler needs: ``Event.set`` takes the Event's condition lock,
which ``Event.wait`` holds for a moment on every wake-up. The handler then waits for a lock its
own thread holds, and the process never exits (seen with py-spy in an agent left running after
its launcher was SIGKILLed, and with gdb in a world). So a handler here only hands ``stop`` to a
thread of its own and returns; the first signal acts, later ones find the stop under way.
"""

from __future__ import annotations

import ctypes
import signal
import threading
from collections.abc import Callable
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_PR_SET_PDEATHSIG = 1
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux: no parent-death signal
    _prctl = None


def die_with_parent() -> None:
    """Have the kernel send this process SIGTERM when its parent dies (Linux; else nothing).

    For a child between fork and exec (``preexec_fn``) or a pool worker (``initializer``): a
    launcher or study that dies hard then leaves no orphans running.
    """
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def on_stop_signals(stop: Callable[[], None]) -> dict[int, Any]:
    """Call ``stop`` once, from a new thread, on the first SIGINT or SIGTERM.

    Returns the handlers it replaced (``signal.signal(sig, old)`` puts them back).
    """
    fired: list[int] = []

    def handler(signum: int, frame: object) -> None:
        if fired:
            return
        fired.append(signum)
        threading.Thread(target=stop, name="shoal-stop-signal", daemon=True).start()

    return {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
