"""Analyzer throughput on world/state for 1000 agents: ticks per second against raw Zenoh.

This script plays the world: it listens on a loopback endpoint and puts pre-encoded
``world/state`` messages (1000 agents moving, ticks ascending), one at a time, each only after
the previous tick's reply came back (lockstep-like ping-pong, so nothing queues up):

1. **baseline**: an echo peer (this script with ``--echo``, a separate process) that receives
   each state and answers with a tiny message on ``metrics`` — the raw Zenoh round trip for a
   message of this size between two Python processes;
2. **analyzer**: the real ``shoal analyze`` process (every default metric, the run log on),
   whose ``metrics`` message for tick t is the reply;
3. **analyzer + rerun**: the same with ``--save`` to an .rrd as well.

It prints ticks/s for each and the ratio to the baseline, plus the in-process cost of the
analyzer's per-tick work (decode + metrics + run-log append) on the same messages.

    .venv/bin/python bench/analyzer.py [--agents 1000] [--ticks 500]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import zenoh

from shoal import protocol
from shoal.analyzer.context import Setup
from shoal.analyzer.core import AnalyzerCore
from shoal.analyzer.runlog import RunLog
from shoal.bus import net
from shoal.protocol import keys
from shoal.scenarios import default_path, load

SIM = "bench_analyzer"


def scenario_file(folder: Path, agents: int) -> Path:
    text = default_path().read_text().replace("count = 10", f"count = {agents - 1}")
    path = folder / "bench.toml"
    path.write_text(text.replace('name = "explorer_supporters"', f'name = "{SIM}"'))
    return path


def messages(n: int, ticks: int, seed: int = 1) -> list[bytes]:
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, 128, n), rng.uniform(0, 128, n), rng.uniform(-30, -2, n)])
    vel = rng.normal(0, 0.5, (n, 3))
    kind = np.array([0] + [1] * (n - 1), dtype="<i2")
    out = []
    for t in range(ticks):
        pos = pos + vel * 0.01
        alive = np.ones(n, "u1")
        out.append(protocol.encode("state", {
            "v": 1, "tick": t, "time": t * 0.01, "n": n, "kinds": ["explorer", "supporter"],
            "kind": kind.tobytes(), "pos": pos.astype("<f8").tobytes(),
            "vel": vel.astype("<f8").tobytes(), "heading": np.zeros(n).tobytes(),
            "battery": np.full(n, 1e5).tobytes(), "alive": alive.tobytes(),
            "emitting": np.zeros(n, "u1").tobytes()}))
    return out


def echo(endpoint: str) -> int:
    """The baseline peer: answer every world/state with a tiny metrics message."""
    session = net.open_session(net.NetworkOptions(sim=SIM, connect=(endpoint,)))
    pub = session.declare_publisher(keys.metrics(SIM))

    def on_state(sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        tick = msgpack.unpackb(data)["tick"]
        pub.put(msgpack.packb({"v": 1, "tick": tick, "time": 0.0, "values": {}}))

    sub = session.declare_subscriber(keys.state(SIM), on_state)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the bench ends us by closing stdin
    print("ready", flush=True)
    sys.stdin.read()
    sub.undeclare()
    session.close()
    return 0


class World:
    """The bench's world side: publish a state, wait for that tick's reply."""

    def __init__(self, endpoint: str) -> None:
        self.session = net.open_session(net.NetworkOptions(sim=SIM, listen=(endpoint,)),
                                        role="hub")
        self.pub = self.session.declare_publisher(
            keys.state(SIM), congestion_control=zenoh.CongestionControl.BLOCK)
        self.replied = -1
        self.cond = threading.Condition()
        self.sub = self.session.declare_subscriber(keys.metrics(SIM), self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        tick = msgpack.unpackb(sample.payload.to_bytes())["tick"]
        with self.cond:
            self.replied = max(self.replied, tick)
            self.cond.notify_all()

    def wait_for(self, tick: int, timeout: float) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: self.replied >= tick, timeout)

    def warm_up(self, msg: bytes, timeout: float = 60.0) -> None:
        """Put the first state until the peer answers (its subscription is routed by then)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.pub.put(msg)
            if self.wait_for(0, 0.2):
                return
        raise SystemExit("the peer never answered")

    def lockstep(self, msgs: list[bytes]) -> float:
        """Ticks per second of put -> reply -> next put over ``msgs[1:]``."""
        self.warm_up(msgs[0])
        t0 = time.perf_counter()
        for t, data in enumerate(msgs[1:], start=1):
            self.pub.put(data)
            if not self.wait_for(t, 30.0):
                raise SystemExit(f"no reply for tick {t}")
        return (len(msgs) - 1) / (time.perf_counter() - t0)

    def close(self) -> None:
        self.sub.undeclare()
        self.pub.undeclare()
        self.session.close()


def run_peer(world_endpoint: str, argv: list[str], tmp: Path, msgs: list[bytes],
             ready: str) -> float:
    world = World(world_endpoint)
    proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            cwd=tmp)
    try:
        while True:
            line = proc.stdout.readline()
            if not line:
                raise SystemExit(f"peer exited: {argv}")
            if ready in line:
                break
        return world.lockstep(msgs)
    finally:
        proc.stdin.close()
        proc.send_signal(2)
        proc.wait(30)
        world.close()


def in_process(scenario: Path, msgs: list[bytes], tmp: Path) -> float:
    """Seconds per tick of decode + metrics + run-log append, no network."""
    core = AnalyzerCore(Setup.from_scenario(load(scenario)))
    log = RunLog(tmp / "inproc", flush_every=0.5)
    t0 = time.perf_counter()
    for data in msgs:
        result = core.state(data, time.monotonic())
        log.append(result.frame, result.values)
    dt = (time.perf_counter() - t0) / len(msgs)
    log.close()
    return dt


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", type=int, default=1000)
    p.add_argument("--ticks", type=int, default=500)
    p.add_argument("--echo", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.echo:
        return echo(args.echo)
    msgs = messages(args.agents, args.ticks + 1)
    print(f"world/state for {args.agents} agents: {len(msgs[0]) / 1024:.0f} KiB per message, "
          f"{args.ticks} ticks per measurement")
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        scenario = scenario_file(tmp, args.agents)
        per_tick = in_process(scenario, msgs, tmp)
        print(f"in-process analyzer tick (decode + metrics + run log): {per_tick * 1e3:.2f} ms "
              f"= {1 / per_tick:.0f} ticks/s")
        results = {}
        shoal = [sys.executable, "-m", "shoal.cli", "analyze", str(scenario), "--sim", SIM]
        runs = {
            "baseline (raw Zenoh echo)": ([sys.executable, __file__, "--echo"], "ready"),
            "analyzer (run log)": ([*shoal, "--run-dir", str(tmp / "run")], "ready"),
            "analyzer (run log + rerun .rrd)": (
                [*shoal, "--run-dir", str(tmp / "run2"), "--save", str(tmp / "b.rrd")],
                "ready"),
        }
        for name, (argv, ready) in runs.items():
            endpoint = f"tcp/127.0.0.1:{net.free_port()}"
            full = [*argv, endpoint] if argv[-1] == "--echo" else [*argv, "--connect", endpoint]
            results[name] = run_peer(endpoint, full, tmp, msgs, ready)
        base = results["baseline (raw Zenoh echo)"]
        for name, rate in results.items():
            print(f"{name:34s} {rate:8.0f} ticks/s   ratio to baseline {rate / base:5.2f}")
        worst = min(v for k, v in results.items() if k.startswith("analyzer"))
        verdict = "meets" if worst >= 100 else "MISSES"
        print(f"slowest analyzer: {worst:.0f} ticks/s ({verdict} the 100 ticks/s target)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
