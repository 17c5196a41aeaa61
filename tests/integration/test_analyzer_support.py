"""Helpers for the analyzer's integration tests: world, analyzer and agents as real processes.

Everything on loopback with explicit endpoints (shoal.bus.net keeps multicast scouting off).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack

from shoal.bus.net import NetworkOptions, free_port, open_session

REPO = Path(__file__).resolve().parents[2]
SHOAL = [sys.executable, "-m", "shoal.cli"]
EXPLORER = "shoal.agents.explorer:Explorer"
SUPPORTER = "shoal.agents.supporter:Supporter"


class Run:
    """The processes of one test run (world first); ``stop()`` ends whatever is left."""

    def __init__(self, tmp: Path, sim: str) -> None:
        self.tmp = tmp
        self.sim = sim
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.procs: dict[str, subprocess.Popen] = {}
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", "HOME": str(tmp)}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        out = open(self.tmp / f"{name}.out", "w")  # noqa: SIM115 - closed with the process
        err = open(self.tmp / f"{name}.err", "w")  # noqa: SIM115
        proc = subprocess.Popen(argv, stdout=out, stderr=err, cwd=self.tmp, env=self.env)
        self.procs[name] = proc
        return proc

    def world(self, ticks: int, scenario: str | None = None, *flags: str) -> subprocess.Popen:
        argv = [*SHOAL, "world", *([scenario] if scenario else []), "--sim", self.sim,
                "--listen", self.endpoint, "--ticks", str(ticks), *flags]
        return self.start("world", argv)

    def analyzer(self, *flags: str) -> subprocess.Popen:
        argv = [*SHOAL, "analyze", "--sim", self.sim, "--connect", self.endpoint, *flags]
        proc = self.start("analyzer", argv)
        self.wait_line("analyzer", "ready")
        return proc

    def agents(self, kind: str, first: int, count: int, behaviour: str) -> subprocess.Popen:
        name = f"agent-{first}" if count == 1 else f"agents-{first}-{first + count - 1}"
        return self.start(name, [*SHOAL, "agent", kind, "--id", str(first), "--count",
                                 str(count), "--behaviour", behaviour, "--sim", self.sim,
                                 "--connect", self.endpoint])

    def default_agents(self, groups: list[tuple[int, int]]) -> None:
        """The default scenario's Explorer (id 0) and its Supporters in the given id groups."""
        self.agents("explorer", 0, 1, EXPLORER)
        for first, count in groups:
            self.agents("supporter", first, count, SUPPORTER)

    def text(self, name: str, stream: str = "out") -> str:
        return (self.tmp / f"{name}.{stream}").read_text()

    def wait_line(self, name: str, needle: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.text(name):
                return
            if self.procs[name].poll() is not None:
                raise AssertionError(f"{name} exited: {self.text(name, 'err')[-2000:]}")
            time.sleep(0.05)
        raise AssertionError(f"{name} printed no {needle!r} in {timeout} s")

    def wait(self, name: str, timeout: float = 120.0) -> int:
        try:
            return self.procs[name].wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{name} still running after {timeout} s: "
                                 f"{self.text(name, 'err')[-2000:]}") from None

    def stop(self) -> None:
        for proc in reversed(list(self.procs.values())):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class MetricsWatcher:
    """A Zenoh peer in the test process that records every ``metrics`` message's tick/values."""

    def __init__(self, run: Run) -> None:
        self.session = open_session(NetworkOptions(sim=run.sim, connect=(run.endpoint,)))
        self.lock = threading.Lock()
        self.messages: list[dict] = []
        self.sub = self.session.declare_subscriber(f"shoal/{run.sim}/metrics", self._on)

    def _on(self, sample) -> None:
        msg = msgpack.unpackb(sample.payload.to_bytes())
        with self.lock:
            self.messages.append(msg)

    def wait_tick(self, tick: int, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if self.messages and self.messages[-1]["tick"] >= tick:
                    return
            time.sleep(0.02)
        raise AssertionError(f"no metrics message for tick {tick} within {timeout} s")

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def chatty_supporter():
    """A Supporter that also broadcasts a short acoustic frame every 50 ticks (for links).

    Each id speaks in its own slot (modems are half-duplex: a node sending hears nothing).
    """
    from shoal.agents.behaviour import Tx
    from shoal.agents.supporter import Supporter

    class Chatty(Supporter):
        def setup(self, info):
            self.acts = 0
            self.slot = 4 * info.id
            return super().setup(info)

        def act(self, reading):
            self.acts += 1
            return super().act(reading)

        def messages(self):
            return [Tx(b"here")] if self.acts % 50 == self.slot % 50 else []

    return Chatty


def __getattr__(name: str):
    if name == "Chatty":  # built lazily so that importing this module needs no agent SDK
        return chatty_supporter()
    raise AttributeError(name)
