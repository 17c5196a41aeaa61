"""Realtime deadline misses: the default scenario at a 10 ms wall-clock cycle.

Starts ``shoal world`` in realtime mode on a free loopback port, hosts the scenario's agents
(the real SDK and behaviours) in this process, and reads the world's own count of deadline
misses (a cycle whose work ended after the next cycle should have started) from its stop line.
Beside it, the baseline of this machine in the same run: the same pacer
(:class:`shoal.world.runtime.clock.RealtimePacer`) driving an empty cycle in a separate process
for the same number of cycles, so a loaded machine's sleep jitter is visible as such.

During both, a pause probe (a separate process that sleeps 1 ms at a time and notes every
wake-up more than 2 ms late) records when the machine did not run processes at all; each of the
world's ``deadline_miss`` events (read from ``world/events``) is then checked against it. A miss
is *explained by a machine pause* when the pauses overlapping its cycle add up to at least its
overrun: without them the cycle would have ended in time. (The cycle's end is known only to
within the event's delivery, up to 30 ms after a pause: the best fit in that range is taken.)
The rest are the world's own misses.
The probe sees a pause only to within its 1 ms sleep (a wake-up ``g`` late means the machine
stopped for between ``g - 1 ms`` and ``g``), so the world's own count is printed for both ends.

    .venv/bin/python bench/realtime.py               # 2000 cycles (20 s)
    .venv/bin/python bench/realtime.py --ticks 6000  # the scenario's whole minute
    .venv/bin/python bench/realtime.py --n 100       # 100 agents, one Python host (this process)
    .venv/bin/python bench/realtime.py --n 1000      # 1000 agents in Rust hosts (make rust)

``--n N`` grows the default scenario to N agents at its own density (the generator of ``shoal
run --agents N``, :mod:`shoal.scenarios.scale`); its agents run in this process's Python
:class:`~shoal.agents.runner.AgentHost` below 1000 agents and in ``shoal-host`` processes of at
most 500 agents from 1000 on (``--host`` to choose).

Target: fewer than 1 % of cycles missed.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from shoal import protocol, rust
from shoal.agents.cli import behaviour_for
from shoal.agents.runner import AgentHost, AgentSpec
from shoal.argtypes import count
from shoal.bus import net
from shoal.protocol import keys
from shoal.scenarios import default_path, load
from shoal.scenarios.scale import scale_document

PY = sys.executable

BASELINE = r"""
import sys
from shoal.world.runtime.clock import RealtimePacer
pacer = RealtimePacer(%f)
for _ in range(%d):
    pacer.wait_next()
print(pacer.deadline_misses, pacer.cycles, pacer.worst_overrun)
"""

PAUSE_PROBE = r"""
import time
pc = time.perf_counter
last = pc()
while True:
    time.sleep(0.001)
    now = pc()
    if now - last > 0.001 + %f:
        print(f"{last:.6f} {now:.6f}", flush=True)
    last = now
"""
PAUSE_LATE = 0.002  # s: a wake-up this much later than asked counts as a machine pause
DELIVERY_MAX = 0.030  # s: a miss event may be read this long after its cycle ended: it leaves
# with the next cycle's publish and reaches this process's callback thread, which right after
# a pause (when the miss happens) waits behind every process catching up (~20 ms seen)
DELIVERY_STEP = 0.0005  # s: the cycle's end is looked for in steps of this

STOP = re.compile(r"after (\d+) cycles, ([\d.]+) cycles/s \((\d+) deadline misses")


class PauseProbe:
    """A separate process noting the machine's pauses: ``(start, end)`` in perf_counter s."""

    def __init__(self) -> None:
        # a file, not a pipe: on a loaded machine a long start-up fills a pipe's 64 KiB with
        # pauses, the probe then blocks on its print and notes nothing while the run ticks
        self.out = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen([PY, "-c", PAUSE_PROBE % PAUSE_LATE], stdout=self.out,
                                     text=True)

    def stop(self) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
        """The pauses at their shortest and at their longest (the probe's 1 ms of sleep)."""
        self.proc.kill()
        self.proc.wait(timeout=10)
        self.out.seek(0)
        lines = [line.split() for line in self.out.read().splitlines()]
        self.out.close()
        gaps = [(float(x[0]), float(x[1])) for x in lines if len(x) == 2]  # not a cut last one
        return [(a + 0.001, b) for a, b in gaps], gaps


def unexplained(misses: list[tuple[float, float]], pauses: list[tuple[float, float]],
                cycle: float) -> list[tuple[float, float]]:
    """``(overrun, paused)`` s of each miss ``(seen at, overrun)`` that the pauses in its cycle
    do not account for (``paused < overrun``).

    The missed cycle ran from ``end - cycle - overrun`` to its ``end``, which is up to
    :data:`DELIVERY_MAX` before the event was seen; ``paused`` is the most the pauses cover
    over the possible ends. (Only the pauses near each miss are summed: a loaded run has
    thousands of both.)
    """
    out = []
    steps = int(DELIVERY_MAX / DELIVERY_STEP) + 1
    spans = np.array(sorted(pauses), dtype=float).reshape(-1, 2)
    for seen, overrun in misses:
        ends = seen - DELIVERY_STEP * np.arange(steps)
        starts = ends - cycle - overrun
        lo = np.searchsorted(spans[:, 1], starts.min())  # pauses ending after the earliest start
        hi = np.searchsorted(spans[:, 0], seen)  # and starting before the latest end
        near = spans[lo:hi]
        if len(near):
            cover = (np.minimum(near[:, 1][None, :], ends[:, None])
                     - np.maximum(near[:, 0][None, :], starts[:, None]))
            paused = float(np.clip(cover, 0.0, None).sum(axis=1).max())
        else:
            paused = 0.0
        if paused < overrun:
            out.append((overrun, paused))
    return out


def baseline(cycle: float, cycles: int) -> tuple[int, int, float]:
    out = subprocess.run([PY, "-c", BASELINE % (cycle, cycles)], capture_output=True, text=True,
                         check=True).stdout.split()
    return int(out[0]), int(out[1]), float(out[2])


RUST_PER_HOST = 500
"""Agents per ``shoal-host`` process of a Rust-hosted run."""


def scenario_path(n: int | None, folder: Path) -> Path:
    """The default scenario, or (``n``) the default scenario grown to ``n`` agents."""
    if n is None:
        return default_path()
    from shoal.analyzer.study.store import scenario_toml

    base = load(default_path())
    path = folder / f"realtime_{n}.toml"
    path.write_bytes(scenario_toml(scale_document(base.raw, n), Path(base.base_dir)))
    return path


def run_world(path: Path, ticks: int, cycle: float, host_kind: str):
    """The realtime world's stop figures, its last status and the misses seen on its events."""
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    sim = "bench-realtime"
    world = subprocess.Popen(
        [PY, "-m", "shoal.cli", "world", str(path), "--sim", sim, "--listen", endpoint,
         "--mode", "realtime", "--cycle", str(cycle), "--ticks", str(ticks),
         "--join-timeout", "300"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    session = net.open_session({"connect": [endpoint], "sim": sim})
    misses: list[tuple[float, float]] = []
    session.declare_subscriber(keys.events(sim),
                               lambda sample: _note_misses(sample, misses))
    status: dict = {}
    scenario = load(path)
    watcher = threading.Thread(target=_last_status, args=(session, sim, status), daemon=True)
    try:
        if host_kind == "rust":
            watcher.start()
            _run_rust_hosts(scenario, endpoint, sim)
        else:
            specs = [AgentSpec(kind=g.kind, behaviour=behaviour_for(g.kind, g.behaviour), id=i)
                     for g in scenario.agents for i in g.ids]
            host = AgentHost(session, sim, specs, join_timeout=300, eval_interval=0)
            try:
                host.join()
                watcher.start()
                host.run()
            finally:
                host.close()
    finally:
        session.close()
        out, err = world.communicate(timeout=120)
    match = STOP.search(out)
    if match is None:
        raise SystemExit(f"bench/realtime.py: the world did not report its stop\n{out}\n{err}")
    ms = next((line.split("ms per cycle:")[1].strip() for line in out.splitlines()
               if "ms per cycle" in line), "")
    return int(match.group(1)), int(match.group(3)), float(match.group(2)), ms, status, misses


def _run_rust_hosts(scenario, endpoint: str, sim: str) -> None:
    """Every agent of ``scenario`` in ``shoal-host`` processes until the world stops."""
    hosts = []
    for group in scenario.agents:
        ids = list(group.ids)
        for start in range(0, len(ids), RUST_PER_HOST):
            chunk = ids[start:start + RUST_PER_HOST]
            argv = [str(rust.binary(rust.HOST)), group.kind, "--id", str(chunk[0]), "--count",
                    str(len(chunk)), "--eval-interval", "0", "--join-timeout", "300",
                    "--connect", endpoint, "--sim", sim]
            hosts.append(subprocess.Popen(argv, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
    for proc in hosts:
        try:
            proc.wait(900)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _note_misses(sample, misses: list[tuple[float, float]]) -> None:
    """Record ``(when seen, overrun s)`` of each ``deadline_miss`` in a world/events sample."""
    seen = time.perf_counter()
    for event in protocol.decode("events", sample.payload.to_bytes())["events"]:
        if event.get("type") == "deadline_miss":
            misses.append((seen, float(event["overrun"])))


def _last_status(session, sim: str, status: dict) -> None:
    """Keep the world's latest ``world/ctl`` status in ``status`` (every 0.5 s) while it runs."""
    from shoal.protocol import decode, encode, keys

    request = encode("ctl_request", {"v": 1, "cmd": "status"})
    while True:
        try:
            replies = list(session.get(keys.ctl(sim), payload=request, timeout=1.0))
        except Exception:  # noqa: BLE001 - the session is closing
            return
        for reply in replies:
            if reply.ok is not None:
                status.update(decode("ctl_reply", reply.ok.payload.to_bytes())["status"])
        time.sleep(0.5)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--cycle", type=float, default=0.01)
    parser.add_argument("--n", type=count(2), default=None, metavar="N",
                        help="agents: the default scenario grown to N (default: the default "
                             "scenario's 11)")
    parser.add_argument("--host", choices=("auto", "python", "rust"), default="auto",
                        help="where the agents run (auto: Python below 1000 agents, Rust "
                             "shoal-host processes from 1000)")
    args = parser.parse_args()
    n = args.n or 11
    host = args.host if args.host != "auto" else "rust" if n >= 1000 else "python"
    if host == "rust":
        rust.binary(rust.HOST)  # RustBinaryMissing names `make rust`
    folder = tempfile.TemporaryDirectory()
    path = scenario_path(args.n, Path(folder.name))
    probe = PauseProbe()
    t0 = time.perf_counter()
    cycles, misses, rate, ms, status, seen = run_world(path, args.ticks, args.cycle, host)
    t1 = time.perf_counter()
    folder.cleanup()
    base_misses, base_cycles, worst = baseline(args.cycle, args.ticks)
    t2 = time.perf_counter()
    pauses, pauses_longest = probe.stop()
    frac = misses / max(cycles, 1)
    base_frac = base_misses / max(base_cycles, 1)
    what = "default scenario" if args.n is None else f"default scenario grown to {n} agents"
    print(f"realtime, {what}, {host} host{'s' if host == 'rust' else ''}, cycle "
          f"{1e3 * args.cycle:g} ms, {cycles} cycles ({rate:.1f} cycles/s)")
    print(f"  world deadline misses: {misses} ({100 * frac:.2f} %)  target < 1 %: "
          f"{'ok' if frac < 0.01 else 'MISSED'}")
    late = status.get("late_start_misses")
    if late is not None:
        print(f"  of which late starts (the cycle's own work fitted, the process was run late): "
              f"{late} (status before the last 0.5 s); the longest work of one cycle: "
              f"{status.get('worst_cycle_work_ms', float('nan')):.2f} ms of {1e3 * args.cycle:g}")
    own_misses = unexplained(seen, pauses, args.cycle)
    own, own_least = len(own_misses), len(unexplained(seen, pauses_longest, args.cycle))
    print(f"  explained by a machine pause (pauses in the cycle >= its overrun): "
          f"{len(seen) - own}-{len(seen) - own_least} of the {len(seen)} miss events read; the "
          f"world's own: {own_least}-{own} ({100 * own_least / max(cycles, 1):.2f}-"
          f"{100 * own / max(cycles, 1):.2f} %)  target < 1 %: "
          f"{'ok' if own / max(cycles, 1) < 0.01 else 'MISSED'}")
    if own_misses:
        listed = ", ".join(f"{1e3 * o:.2f}/{1e3 * p:.2f}" for o, p in own_misses[:12])
        print(f"    not explained by the shortest pauses (overrun / pause in the cycle, ms): "
              f"{listed}")
    for label, a, b in (("world run", t0, t1), ("baseline run", t1, t2)):
        inside = [(max(x, a), min(y, b)) for x, y in pauses if y > a and x < b]
        total = sum(y - x for x, y in inside)
        longest = max((y - x for x, y in inside), default=0.0)
        print(f"  machine pauses during the {label}: {len(inside)}, {1e3 * total:.0f} ms of "
              f"{b - a:.1f} s ({100 * total / (b - a):.1f} %), longest {1e3 * longest:.1f} ms")
    print(f"  baseline (empty cycle, same pacer): {base_misses} of {base_cycles} "
          f"({100 * base_frac:.2f} %, worst overrun {1e3 * worst:.2f} ms)")
    print(f"  world ms per cycle: {ms}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
