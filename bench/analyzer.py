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
analyzer's per-tick work (decode + metrics + run-log append) on the same messages, wall and CPU
time, after a warm-up (the metric kernels compile or load on the first ticks). The rerun rows
run at ``--rerun-agents`` (default 1000, the recorder's target size; with ``--n 10000`` the run
log is measured at 10,000 and the recorder at 1000, each against its own baseline); targets:
≥ 100 ticks/s for both.

    .venv/bin/python bench/analyzer.py [--n 1000] [--ticks 500] [--rerun-agents 1000]
"""

from __future__ import annotations

import argparse
import os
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
WARM_TICKS = 20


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


def in_process(scenario: Path, msgs: list[bytes], tmp: Path) -> tuple[float, float]:
    """Wall and CPU seconds per tick of decode + metrics + run-log append, no network.

    The first ticks (compiling or loading the metric kernels) are not timed.
    """
    core = AnalyzerCore(Setup.from_scenario(load(scenario)))
    log = RunLog(tmp / "inproc", flush_every=0.5)
    warm = min(WARM_TICKS, len(msgs) // 2)
    for data in msgs[:warm]:
        result = core.state(data, time.monotonic())
        log.append(result.frame, result.values)
    t0, c0 = time.perf_counter(), time.process_time()
    for data in msgs[warm:]:
        result = core.state(data, time.monotonic())
        log.append(result.frame, result.values)
    count = len(msgs) - warm
    wall, cpu = (time.perf_counter() - t0) / count, (time.process_time() - c0) / count
    log.close()
    return wall, cpu


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", "--agents", dest="agents", type=int, default=1000,
                   help="agents in world/state for the run-log rows (default 1000)")
    p.add_argument("--rerun-agents", type=int, default=None,
                   help="agents for the rerun rows (default: 1000, or --n if smaller)")
    p.add_argument("--ticks", type=int, default=500)
    p.add_argument("--echo", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.echo:
        return echo(args.echo)
    rerun_n = args.rerun_agents or min(args.agents, 1000)
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores; figures under load are no speed "
          "claim)")
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        rows = [("analyzer (run log)", args.agents, "run")]
        rows.append(("analyzer (run log + rerun .rrd)", rerun_n, "rrd"))
        results: dict[str, tuple[int, float, float]] = {}
        for n in sorted({args.agents, rerun_n}):
            msgs = messages(n, args.ticks + 1)
            (tmp / f"n{n}").mkdir()
            scenario = scenario_file(tmp / f"n{n}", n)
            wall, cpu = in_process(scenario, msgs, tmp / f"n{n}")
            print(f"{n} agents, world/state {len(msgs[0]) / 1024:.0f} KiB, {args.ticks} ticks per "
                  f"measurement; in-process analyzer tick (decode + metrics + run log): "
                  f"{wall * 1e3:.2f} ms wall, {cpu * 1e3:.2f} ms CPU = {1 / cpu:.0f} ticks/s "
                  "of CPU")
            base = measure(tmp / f"n{n}", [sys.executable, __file__, "--echo"], msgs)
            results[f"baseline (raw Zenoh echo), {n} agents"] = (n, base, base)
            shoal = [sys.executable, "-m", "shoal.cli", "analyze", str(scenario), "--sim", SIM]
            for name, rows_n, sink in rows:
                if rows_n != n:
                    continue
                extra = ["--run-dir", str(tmp / f"n{n}" / sink)]
                if sink == "rrd":
                    extra += ["--save", str(tmp / f"n{n}" / "b.rrd")]
                results[f"{name}, {n} agents"] = (n, measure(tmp / f"n{n}", [*shoal, *extra],
                                                             msgs), base)
        for name, (_, rate, base) in results.items():
            print(f"{name:48s} {rate:8.0f} ticks/s   ratio to baseline {rate / base:5.2f}")
        for name, (_, rate, _) in results.items():
            if name.startswith("analyzer"):
                verdict = "meets" if rate >= 100 else "MISSES"
                print(f"{name}: {rate:.0f} ticks/s ({verdict} the 100 ticks/s target"
                      f"{' under this load' if verdict == 'meets' else ''})")
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    return 0


def measure(folder: Path, argv: list[str], msgs: list[bytes]) -> float:
    """Ticks/s of the lockstep ping-pong with the peer ``argv`` (echo or ``shoal analyze``)."""
    folder.mkdir(parents=True, exist_ok=True)
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    full = [*argv, endpoint] if argv[-1] == "--echo" else [*argv, "--connect", endpoint]
    return run_peer(endpoint, full, folder, msgs, "ready")


if __name__ == "__main__":
    sys.exit(main())
