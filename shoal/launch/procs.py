"""The launcher's child processes: start, watch, signal and stop them, and read their logs.

Every component (world, router, analyzer, each agent process) is a :class:`Component`: its own OS
process in its own session (so a terminal's Ctrl-C reaches only the launcher, which then stops
the children in order). So that a launcher that dies hard leaves no orphans, the components
started before the launcher opens its Zenoh session get ``PR_SET_PDEATHSIG`` (SIGTERM), and every
child gets ``SHOAL_LAUNCHER_PID``: Python and Rust agents stop when their parent is no longer
that process. Standard output and error go to ``<log dir>/<name>.out`` and
``.err``; a failure report quotes the last lines of the latter.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shoal.signals import die_with_parent

LAUNCHER_PID_ENV = "SHOAL_LAUNCHER_PID"
"""Every child gets the launcher's pid here; Python and Rust agents stop when their parent
changes."""


@dataclass
class Component:
    """One child process of a run. ``ids`` are the agent ids it hosts (empty for others)."""

    name: str
    role: str  # "world", "router", "analyzer", "agent"
    argv: list[str]
    log_dir: Path
    ids: tuple[int, ...] = ()
    process: subprocess.Popen | None = None
    killed: bool = False  # deliberately killed (fault or shoal kill): not a failure
    stopping: bool = False  # asked to stop by the launcher
    forced: bool = False  # needed SIGKILL to stop
    started_at: float = 0.0
    ready: bytes | None = None  # what it prints on stdout once ready (None: says nothing)
    env: dict[str, str] | None = field(default=None, repr=False)

    @property
    def err_path(self) -> Path:
        return self.log_dir / f"{self.name}.err"

    @property
    def out_path(self) -> Path:
        return self.log_dir / f"{self.name}.out"

    @property
    def pid(self) -> int | None:
        return None if self.process is None else self.process.pid

    def start(self, *, pdeathsig: bool = True) -> None:
        """Start the process (its own session, logs to files).

        ``pdeathsig`` only while the launcher has no other threads: a ``preexec_fn`` run after
        other threads exist could deadlock the child.
        """
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = dict(self.env if self.env is not None else os.environ)
        env[LAUNCHER_PID_ENV] = str(os.getpid())
        with open(self.out_path, "wb") as out, open(self.err_path, "wb") as err:
            self.process = subprocess.Popen(
                self.argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                start_new_session=True, preexec_fn=die_with_parent if pdeathsig else None, env=env,
            )
        self.started_at = time.monotonic()

    def wait_ready(self, marker: bytes, timeout: float, stop: Any) -> bool:
        """Wait until the process has printed ``marker`` on stdout.

        False if it exited first, ``stop`` (a ``threading.Event``) was set, or ``timeout`` wall
        seconds passed.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not stop.is_set():
            try:
                if marker in self.out_path.read_bytes():
                    return True
            except OSError:
                pass
            if not self.running:
                return False
            stop.wait(0.05)
        return False

    def poll(self) -> int | None:
        """The exit status once exited (negative: killed by that signal), else None."""
        return None if self.process is None else self.process.poll()

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def signal(self, signum: int) -> bool:
        """Send ``signum`` to the process; False if it had already exited."""
        if not self.running:
            return False
        try:
            os.kill(self.process.pid, signum)  # type: ignore[union-attr]
        except ProcessLookupError:
            return False
        return True

    def kill(self) -> bool:
        """SIGKILL, marked deliberate (a fault or ``shoal kill``)."""
        self.killed = True
        return self.signal(signal.SIGKILL)

    @property
    def failed(self) -> bool:
        """Exited on its own with a non-zero status (or was killed by someone else)."""
        code = self.poll()
        if code is None or code == 0 or self.killed:
            return False
        if self.stopping and code in (-signal.SIGINT, -signal.SIGTERM, -signal.SIGKILL):
            return False
        return not (code == -signal.SIGKILL and self.role == "agent")

    def describe_exit(self) -> str:
        code = self.poll()
        if code is None:
            return "running"
        if code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit status {code}"

    def stderr_tail(self, lines: int = 12) -> list[str]:
        try:
            text = self.err_path.read_text(errors="replace")
        except OSError:
            return []
        return [line for line in text.splitlines() if line.strip()][-lines:]

    def stdout_lines(self) -> list[str]:
        try:
            return self.out_path.read_text(errors="replace").splitlines()
        except OSError:
            return []


def wait_all(components: Iterable[Component], timeout: float) -> list[Component]:
    """Wait up to ``timeout`` seconds for every component to exit; return those still running."""
    pending = [c for c in components if c.running]
    deadline = time.monotonic() + timeout
    while pending and time.monotonic() < deadline:
        time.sleep(0.02)
        pending = [c for c in pending if c.running]
    return pending


def stop_all(components: Sequence[Component], *, grace: float = 3.0, term: float = 2.0,
             kill: float = 2.0) -> None:
    """SIGINT every running component; after ``grace`` s SIGTERM, after ``term`` s SIGKILL.

    ``kill`` is how long to wait for the SIGKILLed ones to be reaped.
    """
    live = [c for c in components if c.running]
    for c in live:
        c.stopping = True
        c.signal(signal.SIGINT)
    live = wait_all(live, grace)
    for c in live:
        c.signal(signal.SIGTERM)
    live = wait_all(live, term)
    for c in live:
        c.forced = True
        c.signal(signal.SIGKILL)
    wait_all(live, kill)
