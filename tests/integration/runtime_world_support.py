"""Helpers for the world-process integration tests: ports, configs, processes, listeners."""

from __future__ import annotations

import hashlib
import os
import socket
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import msgpack
import zenoh

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
PYTHON = sys.executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def peer_config(listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    listen_eps = f'["{listen}"]' if listen else "[]"
    connect_eps = f'["{connect}"]' if connect else "[]"
    return zenoh.Config.from_json5(
        f"""{{mode: "peer", listen: {{endpoints: {listen_eps}}},
        connect: {{endpoints: {connect_eps}, retry: {{period_init_ms: 100, period_max_ms: 500}}}},
        scouting: {{multicast: {{enabled: false}}, gossip: {{enabled: true}}}},
        transport: {{link: {{tx: {{lease: 1000, keep_alive: 4}}}}}}}}"""
    )


def start(args: list[str], log: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", RUST_LOG="error", **(env or {}))
    out = open(log, "wb")  # noqa: SIM115 - closed with the process by the OS
    return subprocess.Popen([PYTHON, *args], stdout=out, stderr=subprocess.STDOUT, env=env,
                            cwd=REPO)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    if proc.poll() is None:
        proc.terminate()
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(5)


class Watcher:
    """A test peer that records world/state, world/clock, world/events and error/*."""

    def __init__(self, sim: str, connect: str) -> None:
        self.session = zenoh.open(peer_config(connect=connect))
        p = f"shoal/{sim}"
        self.prefix = p
        self.lock = threading.Lock()
        self.states: list[dict] = []
        self.state_hash = hashlib.sha256()
        self.clocks: list[dict] = []
        self.events: list[dict] = []
        self.errors: dict[int, list[dict]] = defaultdict(list)
        self._subs = [
            self.session.declare_subscriber(f"{p}/world/state", self._on_state),
            self.session.declare_subscriber(f"{p}/world/clock", self._on_clock),
            self.session.declare_subscriber(f"{p}/world/events", self._on_events),
            self.session.declare_subscriber(f"{p}/error/*", self._on_error),
        ]

    def _on_state(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        msg = msgpack.unpackb(data)
        with self.lock:
            self.states.append(msg)
            self.state_hash.update(data)

    def _on_clock(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.clocks.append(msgpack.unpackb(sample.payload.to_bytes()))

    def _on_events(self, sample: zenoh.Sample) -> None:
        msg = msgpack.unpackb(sample.payload.to_bytes())
        with self.lock:
            for event in msg["events"]:
                self.events.append(dict(event, at_tick=msg["tick"]))

    def _on_error(self, sample: zenoh.Sample) -> None:
        msg = msgpack.unpackb(sample.payload.to_bytes())
        with self.lock:
            self.errors[int(str(sample.key_expr).rpartition("/")[2])].append(msg)

    def last_tick(self) -> int:
        with self.lock:
            return self.clocks[-1]["tick"] if self.clocks else -1

    def wait_for(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self):
                    return True
            time.sleep(0.02)
        return False

    def ctl(self, request: dict, timeout: float = 5.0) -> dict:
        replies = self.session.get(f"{self.prefix}/world/ctl",
                                   payload=msgpack.packb({"v": 1, **request}), timeout=timeout)
        for reply in replies:
            if reply.ok:
                return msgpack.unpackb(reply.ok.payload.to_bytes())
            return {"ok": False, "error": reply.err.payload.to_string()}
        return {"ok": False, "error": "no reply"}

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


def wait_world_answers(watcher: Watcher, world: subprocess.Popen, timeout: float) -> None:
    """Until the world answers ``world/ctl`` (its subscriptions are then in place)."""
    deadline = time.monotonic() + timeout
    while not watcher.ctl({"cmd": "status"}, timeout=1.0).get("ok"):
        assert time.monotonic() < deadline and world.poll() is None, "no world"
        time.sleep(0.1)
