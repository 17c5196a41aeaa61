"""SIGINT/SIGTERM handlers that never take a lock on the thread they interrupt.

A Python signal handler runs on the main thread between two bytecodes, possibly while that
thread holds the very lock the handler needs: ``Event.set`` takes the Event's condition lock,
which ``Event.wait`` holds for a moment on every wake-up. The handler then waits for a lock its
own thread holds, and the process never exits (seen with py-spy in an agent left running after
its launcher was SIGKILLed, and with gdb in a world). So a handler here only hands ``stop`` to a
thread of its own and returns; the first signal acts, later ones find the stop under way.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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
