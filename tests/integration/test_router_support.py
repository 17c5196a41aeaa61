"""Helpers for the router's integration tests (no tests here).

Run as a script with ``agents``, it hosts agents on the real world (join, token, sense ->
tx every ``--period`` ticks, one agent after another -> act) and records every rx they receive.

Run as a script otherwise, this is a *world-like publisher* speaking SPEC §4.5–4.8 with
real Zenoh: it serves ``world/terrain`` from a ``.npy`` heightfield and publishes
``world/clock`` and ``world/state`` for the positions it is told, one tick per ``step``
command read from stdin (JSON lines: ``{"step": k}``, ``{"pos": [[x, y, z], ...]}``,
``{"alive": [1, 0, ...]}``, ``{"quit": true}``); after each command it prints
``ok <tick> <time>``. The tests drive it tick by tick, so the simulated clock is exactly under
their control.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
PYTHON = str(ROOT / ".venv" / "bin" / "python")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def zenoh_config(connect: str):
    import zenoh

    return zenoh.Config.from_json5(json.dumps({
        "mode": "peer", "connect": {"endpoints": [connect]},
        "listen": {"endpoints": ["tcp/127.0.0.1:0"]},
        "scouting": {"multicast": {"enabled": False}},
    }))  # fmt: skip


SCENARIO = """
[simulation]
name = "{sim}"
seed = {seed}
duration = 100.0
[clock]
mode = "lockstep"
cycle = 0.01
[terrain]
kind = "flat"
size = [100.0, 100.0]
[kinds.node]
mass = 10.0
radius = 0.3
sensors = ["pressure"]
[[agents]]
kind = "node"
count = {n}
behaviour = "tests.none:Node"
placement = {{ kind = "point", pos = [10.0, 10.0, -10.0] }}
{channel}
"""


def write_scenario(path: Path, sim: str, n: int, channel: str, seed: int = 7) -> Path:
    path.write_text(SCENARIO.format(sim=sim, n=n, channel=channel, seed=seed))
    return path


class StubWorld:
    """The world-like publisher as a child process, driven through its stdin."""

    def __init__(self, tmp: Path, sim: str, heights: np.ndarray, spacing: float,
                 pos: np.ndarray, dt: float = 0.01) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        np.save(tmp / "heights.npy", heights)
        self.proc = subprocess.Popen(
            [PYTHON, str(Path(__file__)), "--listen", self.endpoint, "--sim", sim,
             "--heights", str(tmp / "heights.npy"), "--spacing", str(spacing), "--dt", str(dt),
             "--pos", json.dumps(np.asarray(pos).tolist())],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1,
        )  # fmt: skip
        assert self.proc.stdout.readline().startswith("ready")
        self.tick = 0
        self.time = 0.0

    def command(self, **cmd) -> None:
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline().split()
        assert line and line[0] == "ok", f"stub world said {line}"
        self.tick, self.time = int(line[1]), float(line[2])

    def step(self, k: int = 1) -> None:
        self.command(step=k)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.command(quit=True)
            except (AssertionError, BrokenPipeError, ValueError):
                pass
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def start_router(tmp: Path, scenario: Path, sim: str, endpoint: str) -> tuple:
    log = open(tmp / f"router-{time.monotonic_ns()}.log", "w")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [PYTHON, "-m", "shoal.cli", "router", str(scenario), "--sim", sim, "--connect",
         endpoint, "--listen", "tcp/127.0.0.1:0"],
        stdout=log, stderr=subprocess.STDOUT, env=env, cwd=str(ROOT),
    )  # fmt: skip
    path = Path(log.name)
    deadline = time.monotonic() + 30
    while "router " not in path.read_text():
        assert proc.poll() is None, f"router exited: {path.read_text()}"
        if time.monotonic() > deadline:  # do not leave it behind, waiting for its world
            stop_process(proc)
            raise AssertionError(f"router never came up: {path.read_text()}")
        time.sleep(0.05)
    return proc, path


def stop_process(proc) -> int | None:
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait(5)
    return proc.returncode


def _serve(args: argparse.Namespace) -> None:
    import zenoh

    from shoal import protocol
    from shoal.protocol import keys

    zenoh.init_log_from_env_or("error")
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "peer", "listen": {"endpoints": [args.listen]},
        "scouting": {"multicast": {"enabled": False}},
    }))  # fmt: skip
    session = zenoh.open(conf)
    heights = np.load(args.heights)
    pos = np.array(json.loads(args.pos), dtype=np.float64).reshape(-1, 3)
    n = pos.shape[0]
    alive = np.ones(n, dtype=np.uint8)
    terrain = protocol.encode("terrain", {
        "nx": heights.shape[1], "ny": heights.shape[0], "origin": [0.0, 0.0],
        "spacing": [args.spacing, args.spacing],
        "heights": protocol.pack_array(heights, "<f8"),
    })  # fmt: skip
    queryable = session.declare_queryable(
        keys.terrain(args.sim), lambda q: q.reply(q.key_expr, terrain))
    opts = protocol.per_tick_publisher_options()
    state_pub = session.declare_publisher(keys.state(args.sim), **opts)
    clock_pub = session.declare_publisher(keys.clock(args.sim), **opts)
    tick = 0

    def publish() -> None:
        t = tick * args.dt
        clock_pub.put(protocol.encode("clock", {
            "tick": tick, "time": t, "dt": args.dt, "mode": "lockstep", "running": True}))
        zeros = np.zeros((n, 3))
        state_pub.put(protocol.encode("state", {
            "tick": tick, "time": t, "n": n, "kinds": ["node"],
            "kind": protocol.pack_array(np.zeros(n), "<i2"),
            "pos": protocol.pack_array(pos, "<f8"), "vel": protocol.pack_array(zeros, "<f8"),
            "heading": protocol.pack_array(np.zeros(n), "<f8"),
            "battery": protocol.pack_array(np.ones(n), "<f8"),
            "alive": protocol.pack_array(alive, "u1"),
            "emitting": protocol.pack_array(np.zeros(n), "u1"),
        }))  # fmt: skip

    publish()
    print("ready", flush=True)
    for line in sys.stdin:
        cmd = json.loads(line)
        if cmd.get("quit"):
            print(f"ok {tick} {tick * args.dt!r}", flush=True)
            break
        if "pos" in cmd:
            pos = np.array(cmd["pos"], dtype=np.float64).reshape(n, 3)
        if "alive" in cmd:
            alive = np.array(cmd["alive"], dtype=np.uint8)
        for _ in range(int(cmd.get("step", 0))):
            tick += 1
            publish()
        print(f"ok {tick} {tick * args.dt!r}", flush=True)
    queryable.undeclare()
    session.close()


def _agents(argv: list[str]) -> None:
    import signal
    import threading

    import msgpack
    import zenoh

    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--sim", required=True)
    p.add_argument("--kinds", nargs="+", required=True)
    p.add_argument("--period", type=int, default=25)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    zenoh.init_log_from_env_or("error")
    s = zenoh.open(zenoh_config(a.connect))
    pre = f"shoal/{a.sim}"
    lock = threading.Lock()
    received: list[list] = []
    keep: list = []
    clock = {"time": -1.0}  # the latest sense time seen by any of these agents

    def on_rx(sample):
        m = msgpack.unpackb(sample.payload.to_bytes())
        with lock:
            received.append([m["id"], m["src"], m["frame"], m["data"].hex(), m["time"],
                             m["time_sent"], m["snr_db"], m["level_db"], m["corrupted"],
                             clock["time"]])

    keep += [s.declare_subscriber(f"{pre}/rx/{i}", on_rx) for i in range(len(a.kinds))]
    # reach the router itself before joining (peers do not route for each other): then its
    # rx publishers know these subscribers and its tx subscription is known here
    deadline = time.monotonic() + 30
    while not any(r.ok is not None for r in s.get(f"{pre}/router/stats", timeout=1.0)):
        assert time.monotonic() < deadline, "the router never answered"
        time.sleep(0.1)
    time.sleep(0.2)
    for agent_id, kind in enumerate(a.kinds):
        reply = None
        for _ in range(100):
            for r in s.get(f"{pre}/world/join", timeout=2.0,
                           payload=msgpack.packb({"v": 1, "kind": kind, "id": agent_id})):
                reply = msgpack.unpackb(r.ok.payload.to_bytes()) if r.ok else None
            if reply is not None:
                break
            time.sleep(0.1)
        assert reply and reply["ok"], reply
        act = s.declare_publisher(f"{pre}/act/{agent_id}",
                                  congestion_control=zenoh.CongestionControl.BLOCK)
        tx = s.declare_publisher(f"{pre}/tx/{agent_id}",
                                 congestion_control=zenoh.CongestionControl.BLOCK)

        def on_sense(sample, agent_id=agent_id, act=act, tx=tx):
            sense = msgpack.unpackb(sample.payload.to_bytes())
            t = sense["tick"]
            with lock:
                clock["time"] = max(clock["time"], sense["time"])
            if t % a.period == 0 and (t // a.period) % len(a.kinds) == agent_id:
                tx.put(msgpack.packb({"v": 1, "id": agent_id, "frame": t // a.period,
                                      "medium": "acoustic", "dst": -1, "tick": t,
                                      "data": bytes([agent_id]) + t.to_bytes(4, "little")}))
            act.put(msgpack.packb({"v": 1, "id": agent_id, "tick": t}))

        keep += [act, tx, s.declare_subscriber(f"{pre}/sense/{agent_id}", on_sense)]
    keep += [s.liveliness().declare_token(f"{pre}/alive/{i}") for i in range(len(a.kinds))]
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    print("ready", flush=True)
    done.wait(300)
    time.sleep(0.2)
    with lock:
        Path(a.out).write_text(json.dumps(received))
    s.close()


if __name__ == "__main__" and sys.argv[1:2] == ["agents"]:
    _agents(sys.argv[2:])
elif __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--listen", required=True)
    parser.add_argument("--sim", required=True)
    parser.add_argument("--heights", required=True)
    parser.add_argument("--spacing", type=float, required=True)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--pos", required=True)
    _serve(parser.parse_args())
