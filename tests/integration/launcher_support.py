"""Helpers for the launcher's integration tests: a small scenario, a launcher process, a watcher."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import zenoh

REPO = Path(__file__).resolve().parents[2]
SHOAL = [str(Path(sys.executable).with_name("shoal"))]
"""The ``shoal`` entry point a user runs (unlike ``python -m``, it keeps the working directory
off ``sys.path``)."""

SMALL = """
[simulation]
name = "{sim}"
seed = 7
duration = {duration}

[clock]
mode = "lockstep"
cycle = 0.01
lockstep_timeout = 1.0
join_timeout = 30.0

[features]
collision = true
currents = false
contaminants = false
slick = false
surface = true
docking = false

[terrain]
kind = "random"
size = [64.0, 64.0]
resolution = 33
roughness = 0.5
depth = 30.0
relief = 10.0

[sensors.signal]
max_range = 80.0

[kinds.explorer]
mass = 20.0
radius = 0.4
buoyancy = 0.01
speed_max = 1.5
emits_signal = true
sensors = ["pressure", "compass", "sonar"]

[kinds.supporter]
mass = 15.0
radius = 0.35
buoyancy = 0.01
speed_max = 2.0
sensors = ["pressure", "compass", "sonar", "signal"]

[[agents]]
kind = "explorer"
behaviour = "shoal.agents.explorer:Explorer"
count = 1
placement = {{ kind = "point", pos = [32.0, 32.0, -10.0], heading = 0.0 }}

[[agents]]
kind = "supporter"
behaviour = "{supporter}"
count = {supporters}
placement = {{ kind = "random_box", min = [22.0, 22.0, -14.0], max = [42.0, 42.0, -6.0] }}
params = {{ range = 8.0, tolerance = 1.0 }}
{extra}
"""


def small_scenario(path: Path, sim: str, *, duration: float = 60.0, supporters: int = 3,
                   supporter: str = "shoal.agents.supporter:Supporter", extra: str = "") -> Path:
    path.write_text(SMALL.format(sim=sim, duration=duration, supporters=supporters,
                                 supporter=supporter, extra=extra))
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def env_for(run_dir: Path) -> dict[str, str]:
    return dict(os.environ, XDG_RUNTIME_DIR=str(run_dir), PYTHONUNBUFFERED="1",
                RUST_LOG="error")


class LauncherProcess:
    """``shoal run`` as a real process, its stdout collected line by line."""

    def __init__(self, args: list[str], run_dir: Path, *, cwd: Path = REPO,
                 env: dict[str, str] | None = None) -> None:
        self.run_dir = run_dir
        if "--run-dir" not in args and "--runs" not in args:
            args = [*args, "--runs", str(run_dir / "runs")]  # never into the repository
        shoal = SHOAL if cwd != REPO else [sys.executable, "-m", "shoal.cli"]
        self.proc = subprocess.Popen(
            [*shoal, "run", *args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, env=env or env_for(run_dir), cwd=cwd, text=True)
        self.lines: list[str] = []
        self.err_lines: list[str] = []
        self._reader = threading.Thread(target=self._read, args=(self.proc.stdout, self.lines),
                                        daemon=True)
        self._reader.start()
        self._err_reader = threading.Thread(target=self._read,
                                            args=(self.proc.stderr, self.err_lines), daemon=True)
        self._err_reader.start()

    @staticmethod
    def _read(stream, lines: list[str]) -> None:
        for line in stream:
            lines.append(line.rstrip("\n"))

    @property
    def stderr(self) -> str:
        return "\n".join(self.err_lines)

    def wait_for_line(self, needle: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if needle in line:
                    return line
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.05)
        raise AssertionError(f"no line with {needle!r} in {self.lines!r}\n{self.stderr}")

    def wait(self, timeout: float) -> int:
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise
        self._reader.join(5)
        self._err_reader.join(5)
        return self.proc.returncode

    def interrupt(self) -> None:
        self.proc.send_signal(signal.SIGINT)

    def run_state(self, sim: str) -> dict:
        """This launcher's run-state (the registry entry of its run, found by its pid)."""
        for path in (self.run_dir / "shoal-runs").glob("*.json"):
            state = json.loads(path.read_text())
            if state["sim"] == sim and state["launcher"] == self.proc.pid:
                return state
        raise OSError(f"no run-state of sim {sim} by launcher {self.proc.pid}")

    def wait_run_state(self, sim: str, timeout: float = 30.0) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                return self.run_state(sim)
            except (OSError, ValueError):
                time.sleep(0.05)
        raise AssertionError("the launcher wrote no run-state file")


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still "exists": check its state
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"
    except OSError:
        return False


class EventWatcher:
    """A test peer recording ``world/events`` of one sim."""

    def __init__(self, sim: str, endpoint: str) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/retry",
                          '{"period_init_ms": 100, "period_max_ms": 500}')
        zenoh.init_log_from_env_or("error")
        self.session = zenoh.open(conf)
        self.events: list[dict] = []
        self.sub = self.session.declare_subscriber(f"shoal/{sim}/world/events", self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        msg = msgpack.unpackb(sample.payload.to_bytes())
        for event in msg.get("events", []):
            self.events.append(dict(event, msg_tick=msg["tick"], msg_time=msg["time"]))

    def wait_for(self, predicate, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for event in list(self.events):
                if predicate(event):
                    return event
            time.sleep(0.05)
        raise AssertionError(f"no matching event in {self.events[-20:]!r}")

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()
