"""Agent-cycles per second from 10 to 10,000 agents, Python and Rust hosts, against ARGoS's line.

One run prints, for each N (default 10, 100, 1000, 10,000), the lockstep rate of the default
scenario grown to N agents at its own density (``shoal run --agents N``'s generator,
:mod:`shoal.scenarios.scale`), hosted two ways, each measured by the world's own mean cycle
rate:

- **Python**: every agent in one :class:`~shoal.agents.runner.AgentHost` in this process
  (``bench/cycle.py``'s run); skipped above ``--python-max`` (default 1000: a Python host needs
  ~25 µs of the GIL per agent and cycle, so 10,000 agents would spend most of the run joining);
- **Rust**: the agents in ``shoal-host`` processes of at most ``--per-process`` agents
  (``bench/cycle_rust.py``'s run; ``make rust``).

Each row gives agent-cycles per second (cycles/s x N), the world's own work per cycle and per
agent (its sections other than waiting for the acts: sensors, packing and putting the senses,
taking the acts, the step), the peak memory of the world and of each host process, and the
ratio to the raw Zenoh rate measured beside it in the same run: Python-to-Python puts per second
to N keys round robin (``bench/cycle.py``'s raw rate; one agent-cycle is at least two such
puts, a sense and an act). ARGoS's ~140,000 agent-cycles per second (one C++ process, no
network) is printed as the line to cross.

    .venv/bin/python bench/scale.py                  # the whole table (see the end of its output)
    .venv/bin/python bench/scale.py --n 10 100 1000  # no 10,000 row
    .venv/bin/python bench/scale.py --n 10000 --python-max 0   # the 10,000-agent Rust run only
    .venv/bin/python bench/scale.py --twice --python-max 0     # determinism: same states twice

Figures from a loaded machine are marked so (load average before the run above 1.5): they
show ratios, not speeds.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
from cycle import CALM_LOAD, machine_pauses, own_share, raw_rate, run_cycle, rust_available
from cycle_rust import run_rust_cycle, split_text

from shoal.analyzer.study.store import scenario_toml
from shoal.argtypes import count
from shoal.bus import net
from shoal.launch.scaled import lease_network
from shoal.scenarios import load
from shoal.scenarios.scale import scale_document

ARGOS = 140_000
"""ARGoS's agent-cycles per second (one C++ process, no network): the line to cross."""


def ticks_for(n: int) -> int:
    """Lockstep ticks of a row: a few seconds of cycles at every N, and at least 60 (the
    first ticks of a large swarm carry its warm-up: each key's first put computes its route);
    20 at 10,000 agents, whose cycles take seconds (docs/runtime.md, Scale)."""
    return max(60 if n < 10_000 else 20, min(1500, 100_000 // n))


def scenario_for(n: int, folder: Path) -> Path:
    """The default scenario grown to ``n`` agents, written to ``folder``."""
    base = load("explorer_supporters")
    path = folder / f"scale_{n}.toml"
    path.write_bytes(scenario_toml(scale_document(base.raw, n), Path(base.base_dir)))
    return path


def rust_groups(n: int, per_process: int) -> list[tuple[str, int, int]]:
    """``(kind, first id, count)`` per ``shoal-host``: the Explorer, then the Supporters."""
    groups = [("explorer", 0, 1)]
    for first in range(1, n, per_process):
        groups.append(("supporter", first, min(per_process, n - first)))
    return groups


class PeakMemory:
    """Peak resident memory of this process and each process it started, sampled every 0.2 s."""

    def __init__(self) -> None:
        self.peaks: dict[int, tuple[str, int]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        me = psutil.Process()
        while not self._stop.wait(0.2):
            for proc in [me, *me.children(recursive=True)]:
                try:
                    rss = proc.memory_info().rss
                    name = _role(proc.cmdline()) if proc.pid != me.pid else "bench (Python host)"
                except psutil.Error:
                    continue
                if rss > self.peaks.get(proc.pid, ("", 0))[1]:
                    self.peaks[proc.pid] = (name, rss)

    def stop(self) -> dict[int, tuple[str, int]]:
        self._stop.set()
        self._thread.join()
        return self.peaks


def _role(cmdline: list[str]) -> str:
    if any(part.endswith("shoal-host") for part in cmdline[:1]):
        ids = cmdline[cmdline.index("--id") + 1], cmdline[cmdline.index("--count") + 1]
        return f"shoal-host {cmdline[1]} x{ids[1]}"
    return "world" if "world" in cmdline else " ".join(cmdline[:3])


def memory_text(peaks: dict[int, tuple[str, int]], python: bool) -> str:
    """``world 812 MB; hosts 40-61 MB (4)`` from the peaks of one run."""
    world = [rss for name, rss in peaks.values() if name == "world"]
    hosts = sorted(rss for name, rss in peaks.values()
                   if name.startswith("shoal-host") or (python and name.startswith("bench")))
    mb = 1 << 20
    text = f"world {max(world, default=0) / mb:.0f} MB"
    if hosts:
        text += f"; hosts {hosts[0] / mb:.0f}-{hosts[-1] / mb:.0f} MB ({len(hosts)})"
    return text


def run_row(n: int, host: str, path: Path, per_process: int, twice: bool = False) -> dict:
    """One lockstep run of ``path`` with ``n`` agents on ``host``; rate, split, memory.

    ``twice`` (Rust rows): the run is made again with the same seed, both worlds digesting
    every ``world/state`` they put (``shoal world --state-digest``), and ``same_states`` says
    whether the two digests are one.
    """
    ticks = ticks_for(n)
    memory = PeakMemory()
    t0 = time.perf_counter()
    try:
        if host == "python":
            r = run_cycle(path, n, ticks, False, "auto")
        else:
            # a grown swarm's Zenoh lease and queue wait, as `shoal run --agents` gives them
            config = lease_network(net.NetworkOptions(sim="bench"), n, path.parent).config
            runs = [run_rust_cycle(path, rust_groups(n, per_process), ticks,
                                   join_timeout=max(120.0, 0.02 * n),
                                   net_args=("--config", config) if config else (),
                                   world_args=("--state-digest",) if twice else ())
                    for _ in range(2 if twice else 1)]
            r = runs[0]
            if twice:
                digests = {run["state_digest"] for run in runs}
                r["same_states"] = len(digests) == 1 and None not in digests
    finally:
        peaks = memory.stop()
    r.update(host=host, n=n, ticks=ticks, wall=time.perf_counter() - t0,
             memory=memory_text(peaks, host == "python"), own_ms=own_share(r["split"]),
             acting=acting(r.get("world_out", "")))
    r["agent_cycles"] = r["world_cycles"] * n
    return r


def acting(world_out: str) -> float:
    """Acts the world accepted per cycle, from its stop line (0 when it printed none)."""
    match = re.search(r"after (\d+) cycles, .* (\d+) acts accepted", world_out)
    return int(match.group(2)) / max(int(match.group(1)), 1) if match else 0.0


def progress(r: dict) -> None:
    print(f"  N={r['n']:>6} {r['host']:>6}: {r['world_cycles']:8.1f} cycles/s, "
          f"{r['agent_cycles']:10,.0f} agent-cycles/s; world's own {r['own_ms']:.2f} ms/cycle; "
          f"{r['memory']}; {r['ticks']} ticks in {r['wall']:.0f} s wall with start-up "
          f"(world: {split_text(r['split'])})", flush=True)


def print_table(rows: list[dict], raw: dict[int, float], loaded: bool) -> None:
    print(f"\n{'N':>6} {'host':>6} {'cycles/s':>9} {'agent-cycles/s':>15} {'x ARGoS':>8} "
          f"{'raw puts/s':>11} {'/ raw':>6} {'world own ms':>13} {'µs/agent':>9}  "
          "memory (peak RSS)")
    for r in rows:
        if "skipped" in r:
            print(f"{r['n']:>6} {r['host']:>6} {'skipped: ' + r['skipped']}")
            continue
        print(f"{r['n']:>6} {r['host']:>6} {r['world_cycles']:9.1f} {r['agent_cycles']:15,.0f} "
              f"{r['agent_cycles'] / ARGOS:8.3f} {raw[r['n']]:11,.0f} "
              f"{r['agent_cycles'] / raw[r['n']]:6.3f} {r['own_ms']:13.2f} "
              f"{1e3 * r['own_ms'] / r['n']:9.2f}  {r['memory']}{_states_text(r)}")
    print(f"{'ARGoS':>6} {'C++':>6} {'':>9} {ARGOS:15,} {1.0:8.3f}  <- the line to cross "
          "(one process, no network)")
    print("cycles/s: the world's mean lockstep rate; x ARGoS: agent-cycles/s over 140,000; raw "
          "puts/s: Python-to-Python Zenoh puts per second to N keys round robin, measured in this "
          "run (an agent-cycle is at least two puts: a sense and an act); world own: its work per "
          "cycle (every section but the wait for the acts), per agent in µs/agent.")
    if loaded:
        print(f"LOADED: the load average before the run exceeded {CALM_LOAD:g} on 2 cores: these "
              "are ratios under load, not speeds.")


def _states_text(r: dict) -> str:
    if "same_states" not in r:
        return ""
    return "; two runs: " + ("same states" if r["same_states"] else "STATES DIFFER")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=count(2), nargs="+", default=[10, 100, 1000, 10_000],
                        metavar="N", help="agent counts (default: 10 100 1000 10000)")
    parser.add_argument("--python-max", type=count(0), default=1000, metavar="N",
                        help="largest N with a Python-hosted row (default 1000; 0: none)")
    parser.add_argument("--per-process", type=count(1), default=2500, metavar="K",
                        help="agents per shoal-host process (default 2500)")
    parser.add_argument("--no-rust", action="store_true", help="no Rust-hosted rows")
    parser.add_argument("--raw-count", type=count(1000), default=100_000, metavar="PUTS",
                        help="puts per raw Zenoh rate (default 100000)")
    parser.add_argument("--twice", action="store_true",
                        help="run each Rust row twice under one seed and say whether both "
                             "worlds put the same world/state stream (SHA-256 of every "
                             "message); the rows' figures are the first run's")
    args = parser.parse_args()
    start = time.perf_counter()
    load_before = os.getloadavg()[0]
    print(f"load average before: {load_before:.2f} (2 cores); {machine_pauses()}")
    with_rust = not args.no_rust and rust_available()
    rows: list[dict] = []
    raw: dict[int, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.n:
            raw[n] = raw_rate(min(n, 10_000), args.raw_count)
            print(f"N={n}: raw Zenoh {raw[n]:,.0f} puts/s to {min(n, 10_000)} keys", flush=True)
            path = scenario_for(n, Path(tmp))
            for host in ("python", "rust"):
                if host == "python" and n > args.python_max:
                    rows.append({"n": n, "host": host, "skipped": f"N > --python-max "
                                 f"{args.python_max} (one Python host joins and runs 10,000 "
                                 "agents too slowly for this bench)"})
                elif host == "rust" and not with_rust:
                    rows.append({"n": n, "host": host, "skipped": "no Rust rows"})
                else:
                    rows.append(_try_row(n, host, path, args.per_process, args.twice))
    print_table(rows, raw, load_before > CALM_LOAD)
    print(f"total {time.perf_counter() - start:.0f} s wall; load average after "
          f"{os.getloadavg()[0]:.2f}; {machine_pauses()}")
    return 0


def _try_row(n: int, host: str, path: Path, per_process: int, twice: bool) -> dict:
    """A row, or (the run did not complete) a row saying why: the table is printed anyway."""
    try:
        row = run_row(n, host, path, per_process, twice and host == "rust")
    except SystemExit as exc:  # bench/cycle.py's "no complete run", with the world's output
        text = str(exc)
        print(f"  N={n:>6} {host:>6}: FAILED\n{text[-2000:]}", flush=True)
        return {"n": n, "host": host, "skipped": "FAILED: " + text.splitlines()[0][:120]}
    progress(row)
    if "same_states" in row:
        print(f"  N={n:>6} {host:>6}: world/state digests of two runs "
              f"{'the same' if row['same_states'] else 'DIFFERENT'}", flush=True)
    if row["acting"] < 0.99 * n:  # a host left: the rate is not that of n agents
        return {"n": n, "host": host, "skipped": f"FAILED: only {row['acting']:.0f} of {n} "
                "agents acted per cycle (a host left during the run)"}
    return row


if __name__ == "__main__":
    sys.exit(main())
