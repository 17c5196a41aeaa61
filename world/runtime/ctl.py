"""The ``world/ctl`` queryable: status, start, pause, resume, step N, stop, set a parameter.

Requests are ``{v, cmd, n?, param?, value?}``; every reply is ``{v, ok, status, error?}``. The
queryable thread only checks a request and records it: pause/resume/stop flip flags, ``step``
adds to a budget of cycles to run while paused, ``set`` is checked at once (an unknown parameter
or a bad value is an error reply) and applied by the world at its next cycle boundary. The
status in a reply is the snapshot the world published after its latest cycle. ``start`` is the
launcher's "go" for a world started with ``--wait-go`` (its join timeout and clock start then);
for any other world it is accepted and changes nothing.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

MAX_CTL_BYTES = 4096
MAX_STEP = 1_000_000
COMMANDS = ("status", "start", "pause", "resume", "step", "stop", "set")
CLOCK_PARAMS = ("cycle", "lockstep_timeout")
"""The world process's own settable parameters (every other one is the model's)."""


def clock_param_problem(value: Any) -> str | None:
    """Why ``value`` cannot be a clock parameter (seconds in [1e-4, 3600]); None: it can."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"expected a number of seconds, got {type(value).__name__}"
    if not math.isfinite(float(value)) or not 1e-4 <= float(value) <= 3600.0:
        return f"expected seconds in [0.0001, 3600], got {value}"
    return None


class CtlDesk:
    """Thread-safe control state shared by the ``world/ctl`` queryable and the world loop.

    ``check_set(param, value) -> error or None`` validates a ``set`` without applying it.
    """

    def __init__(self, check_set: Callable[[str, Any], str | None], paused: bool = False) -> None:
        self._check_set = check_set
        self._lock = threading.Lock()
        self.wake = threading.Event()  # set whenever a command may let a paused world move
        self.stop_requested = threading.Event()
        self.go = threading.Event()  # ``start`` received (a --wait-go world waits for it)
        self.paused = paused
        self.step_budget = 0
        self._sets: list[tuple[str, Any]] = []
        self.status: dict[str, Any] = {}
        self.requests = 0
        self.errors = 0

    def handle(self, request: Any) -> tuple[bool, str | None]:
        """Apply one decoded request; return (ok, error)."""
        self.requests += 1
        if not isinstance(request, dict):
            return self._fail(f"ctl: expected a map, got {type(request).__name__}")
        cmd = request.get("cmd")
        if cmd not in COMMANDS:
            return self._fail(f"ctl: unknown cmd {cmd!r:.40} (one of {', '.join(COMMANDS)})")
        if cmd == "status":
            return True, None
        if cmd == "start":
            self.go.set()
            self.wake.set()
            return True, None
        if cmd == "stop":
            self.stop_requested.set()
            self.wake.set()
            return True, None
        with self._lock:
            if cmd == "pause":
                self.paused = True
                self.step_budget = 0
            elif cmd == "resume":
                self.paused = False
                self.step_budget = 0
                self.wake.set()
            elif cmd == "step":
                n = request.get("n", 1)
                if n is None:
                    n = 1
                if type(n) is not int or not 1 <= n <= MAX_STEP:
                    return self._fail(f"ctl step: n must be an integer in 1..{MAX_STEP}, "
                                      f"got {n!r:.40}")
                if not self.paused:
                    return self._fail("ctl step: the world is running; pause it first")
                self.step_budget += n
                self.wake.set()
            else:  # set
                param, value = request.get("param"), request.get("value")
                if type(param) is not str or not param:
                    return self._fail(f"ctl set: param must be a non-empty string, got "
                                      f"{param!r:.40}")
                problem = self._check_set(param, value)
                if problem:
                    return self._fail(f"ctl set {param[:60]}: {problem}")
                self._sets.append((param, value))
        return True, None

    def _fail(self, error: str) -> tuple[bool, str]:
        self.errors += 1
        return False, error

    def take_sets(self) -> list[tuple[str, Any]]:
        with self._lock:
            sets, self._sets = self._sets, []
        return sets

    def may_run(self) -> bool:
        """Whether the world may run one more cycle now (consumes one step while paused)."""
        with self._lock:
            if not self.paused:
                return True
            if self.step_budget > 0:
                self.step_budget -= 1
                return True
            self.wake.clear()
            return False

    def reply(self, ok: bool, error: str | None) -> dict[str, Any]:
        msg: dict[str, Any] = {"v": 1, "ok": ok, "status": dict(self.status)}
        if error:
            msg["error"] = error
        return msg
