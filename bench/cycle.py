"""Lockstep cycle rate end to end: world process + N agents hosted in one process.

For each N the bench writes the default scenario with N agents (1 Explorer, N-1 Supporters),
starts ``shoal world`` on a free loopback port, hosts the N agents here with
:class:`shoal.agents.runner.AgentHost` (the real SDK and behaviours), and measures lockstep
cycles per second from the agents' side: the wall time between the first sense of tick W (after
warm-up) and the last sense of the final tick. The row ``default`` runs the packaged default
scenario unchanged (11 agents). Beside it, the raw Zenoh rate of the same machine in the same
run: a subscriber process counts Python-to-Python puts through a declared publisher to one key,
and to 1000 keys round-robin (BLOCK, as the per-tick streams use).

    .venv/bin/python bench/cycle.py                  # N = default, 10, 100, 1000
    .venv/bin/python bench/cycle.py --n 100 --profile   # cProfile of the agent side
    .venv/bin/python bench/cycle.py --n 0 --repeat 5    # the default scenario, 5 runs

Each row runs ``--repeat`` times (default 3) and reports the median run, the range of the runs,
the rate of a typical (median) cycle and the share of the run lost to stalls: on a shared VM a
whole run moves by 20 % or more from pauses of the machine itself.

Rust-hosted rows (``bench/cycle_rust.py``) run the same scenarios with the agents in
``shoal-host`` processes (the Rust SDK, ``make rust``; ``--no-rust`` to skip them); both rows are
then compared by the world's own mean cycle rate, with the world's split of the cycle, the Rust
hosts' own CPU time per cycle and the world's (its main thread, which runs every section of the
cycle, apart: what bounds the rate once the hosts are fast). Above a load average of 1.5 before
the run (its own processes keep both cores busy, so the load after it is no measure) the
target verdicts are marked ``?``: a loaded run shows ratios, not targets.

Targets (2-core machine): default >= 1000 cycles/s; N = 1000 >= 20 cycles/s (Python host),
>= 60 cycles/s and >= 1.8x the Python host (Rust host), and with the Rust host >= 100 cycles/s
with the world's own work (every section of its cycle but the wait for the acts) <= 3 ms.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh
from cycle_rust import reap, run_rust_cycle, split_text, world_figures

from shoal.agents.cli import behaviour_for
from shoal.agents.runner import DISPATCH, AgentHost, AgentSpec
from shoal.bus import net
from shoal.scenarios import default_path

PY = sys.executable
STALL = 3.0
"""A cycle longer than STALL x the run's median cycle counts as a stall in the report: on the
2-core VM this was measured on, both cores pause together for 5-100 ms a few times a second
(a spinning probe sees the same gaps), which no code of ours causes or can avoid."""

COUNTING_PEER = r"""
import sys, time, zenoh
zenoh.init_log_from_env_or("error")
c = zenoh.Config()
c.insert_json5("listen/endpoints", f'["{sys.argv[1]}"]')
c.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(c)
n = [0]; t = [0.0, 0.0]
def on(sample):
    if n[0] == 0: t[0] = time.perf_counter()
    n[0] += 1; t[1] = time.perf_counter()
"""
"""The head of a receiving bench peer, listening on ``argv[1]``: ``on`` counts samples into
``n[0]`` and keeps the first and last arrival times in ``t`` (also used by bench/zenoh_keys.py)."""

SUBSCRIBER = COUNTING_PEER + r"""
sub = s.declare_subscriber("bench/raw/**", on)
done = []
fin = s.declare_subscriber("bench/done", lambda smp: done.append(1))
print("ready", flush=True)
while not done: time.sleep(0.01)
time.sleep(0.2)
print(n[0], t[1] - t[0], flush=True)
"""


def raw_rate(keys: int, count: int) -> float:
    """Puts per second received by another Python process, to ``keys`` keys round-robin."""
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    proc = subprocess.Popen([PY, "-c", SUBSCRIBER, endpoint], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        proc.stdout.readline()
        session = net.open_session({"connect": [endpoint], "sim": "bench"})
        pubs = [session.declare_publisher(f"bench/raw/{k}",
                                          congestion_control=zenoh.CongestionControl.BLOCK)
                for k in range(keys)]
        time.sleep(0.5)  # routes settle
        payload = b"x" * 64
        for i in range(count):
            pubs[i % keys].put(payload)
        session.put("bench/done", b"", congestion_control=zenoh.CongestionControl.BLOCK)
        received, elapsed = proc.stdout.readline().split()
        session.close()
        return int(received) / max(float(elapsed), 1e-9)
    finally:
        reap(proc, 10)


def machine_pauses(seconds: float = 2.0, late: float = 0.002) -> str:
    """How much of ``seconds`` of spinning on an otherwise idle machine was lost to pauses.

    A loop that only reads the clock sees a gap wherever the machine did not run it; gaps over
    ``late`` are counted. On the 2-core VM this is 4-12 % and it moves with the host's load: the
    figure says how quiet the machine was around the rows.
    """
    clock = time.perf_counter
    end = clock() + seconds
    last, lost, count = clock(), 0.0, 0
    while last < end:
        now = clock()
        if now - last > late:
            lost += now - last
            count += 1
        last = now
    return f"machine paused {100 * lost / seconds:.1f} % of {seconds:g} s idle ({count} pauses)"


def scenario_with(n: int, folder: Path) -> Path:
    """The default scenario with 1 Explorer and n-1 Supporters."""
    text = default_path().read_text()
    text, k = re.subn(r"(kind = \"supporter\"\nbehaviour = [^\n]+\ncount = )\d+",
                      rf"\g<1>{n - 1}", text)
    if k != 1:
        raise SystemExit("bench/cycle.py: cannot find the supporter group's count")
    path = folder / f"cycle_{n}.toml"
    path.write_text(text)
    return path


class Meter:
    """Wraps ``AgentHost.handle_sense``: timestamps of ticks and (optionally) a profile."""

    def __init__(self, host: AgentHost, n: int, warmup: int, last: int, profile: bool) -> None:
        self.host = host
        self.n = n
        self.warmup = warmup
        self.last = last
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.count_last = 0
        self.busy = 0.0
        self.profiles: dict[int, cProfile.Profile] = {}
        self.profile = profile
        self.starts: list[float] = []  # wall time of each measured tick's first sense
        self.inner = host.handle_sense
        host.handle_sense = self.handle  # type: ignore[method-assign]

    def handle(self, slot, data: bytes) -> None:
        if self.profile:
            ident = threading.get_ident()
            if ident not in self.profiles:
                self.profiles[ident] = cProfile.Profile()
                self.profiles[ident].enable()
        t0 = time.perf_counter()
        self.inner(slot, data)
        t1 = time.perf_counter()
        tick = slot.last_tick
        if tick >= self.warmup:
            self.busy += t1 - t0
            if len(self.starts) <= tick - self.warmup:
                self.starts.append(t0)
            if tick == self.warmup and self.t_first is None:
                self.t_first = t0
            if tick == self.last:
                self.count_last += 1
                self.t_last = t1
                if self.count_last == self.n:
                    for prof in self.profiles.values():
                        prof.disable()


def run_cycle(path: Path, n: int, ticks: int, profile: bool, dispatch: str) -> dict:
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    sim = f"bench-{n}"
    world = subprocess.Popen(
        [PY, "-m", "shoal.cli", "world", str(path), "--sim", sim, "--listen", endpoint,
         "--ticks", str(ticks), "--join-timeout", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    session = net.open_session({"connect": [endpoint], "sim": sim})
    from shoal.scenarios import load

    scenario = load(path)
    specs = [AgentSpec(kind=g.kind, behaviour=behaviour_for(g.kind, g.behaviour), id=i)
             for g in scenario.agents for i in g.ids]
    host = AgentHost(session, sim, specs, join_timeout=120, eval_interval=0, dispatch=dispatch)
    warmup = min(20, ticks // 5)
    meter = Meter(host, len(specs), warmup, ticks - 1, profile)
    try:
        host.join()
        host.run()
    finally:
        host.close()
        session.close()
        out, err = world.communicate(timeout=60)
    if meter.t_first is None or meter.t_last is None:
        raise SystemExit(f"bench/cycle.py: N={n}: no complete run\n{out}\n{err}")
    cycles = (ticks - 1 - warmup) / (meter.t_last - meter.t_first)
    world_ms = next((line.split("ms per cycle:")[1].strip() for line in out.splitlines()
                     if "ms per cycle" in line), "")
    world_cycles, split = world_figures(out)
    periods = sorted(b - a for a, b in zip(meter.starts, meter.starts[1:], strict=False))
    median = periods[len(periods) // 2] if periods else float("nan")
    stalled = sum(p for p in periods if p > STALL * median)
    result = {"n": len(specs), "cycles": cycles, "agent_cycles": cycles * len(specs),
              "agent_share": meter.busy / (meter.t_last - meter.t_first), "world_ms": world_ms,
              "median_cycle": median, "stall_share": stalled / max(sum(periods), 1e-12),
              "world_cycles": world_cycles, "split": split, "world_out": out}
    if profile and meter.profiles:
        stats = io.StringIO()
        merged = pstats.Stats(*meter.profiles.values(), stream=stats)
        merged.sort_stats("cumulative").print_stats(18)
        result["profile"] = stats.getvalue()
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, nargs="*", default=None,
                        help="agent counts (default: default 10 100 1000; 0 = the default)")
    parser.add_argument("--profile", action="store_true", help="cProfile the agent side")
    parser.add_argument("--raw-count", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3, metavar="R",
                        help="runs per row; the row reports the median run (default 3)")
    parser.add_argument("--dispatch", choices=DISPATCH, default="auto",
                        help="where the host handles senses (AgentHost dispatch)")
    parser.add_argument("--no-rust", action="store_true",
                        help="no Rust-hosted rows (they need the release build, make rust)")
    args = parser.parse_args()
    with_rust = not args.no_rust and rust_available()
    load_before = os.getloadavg()[0]
    print(f"load average before: {load_before:.2f} (2 cores shared; noisy when high); "
          f"{machine_pauses()}")
    sizes = args.n if args.n else [0, 10, 100, 1000]
    raw1 = raw_rate(1, args.raw_count)
    raw1000 = raw_rate(1000, args.raw_count)
    print(f"raw Zenoh puts/s, Python -> Python: 1 key {raw1:,.0f}; 1000 keys {raw1000:,.0f}")
    rows: list[dict] = []
    rust_rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            if n == 0:
                path, ticks = default_path(), 3000
            else:
                path = scenario_with(n, Path(tmp))
                ticks = max(60, min(3000, 30_000 // n))
            runs = []
            for k in range(args.repeat):
                r = run_cycle(path, n, ticks, args.profile and k == 0, args.dispatch)
                r["label"] = "default" if n == 0 else str(n)
                runs.append(r)
                print(f"  N={r['label']:>7} run {k + 1}/{args.repeat}: {r['cycles']:8.1f} "
                      f"cycles/s (median cycle {1e3 * r['median_cycle']:.3f} ms, "
                      f"{100 * r['stall_share']:.0f}% of the time in stalls; agent handlers "
                      f"{100 * r['agent_share']:.0f}% of wall; world ms/cycle: {r['world_ms']})",
                      flush=True)
                if "profile" in r:
                    print(r["profile"])
            runs.sort(key=lambda r: r["cycles"])
            row = dict(runs[len(runs) // 2])  # the median run
            row["low"], row["high"] = runs[0]["cycles"], runs[-1]["cycles"]
            rows.append(row)
            if with_rust:
                rust_rows.append(rust_row(path, row["n"], ticks, args.repeat, row["label"]))
    load_after = os.getloadavg()[0]
    # judged by the load before the run: the run's own world and hosts keep both cores busy, so
    # the load after it is ~2 on a quiet machine too (it is printed, not judged)
    loaded = load_before > CALM_LOAD
    print(f"\nload average after: {load_after:.2f}; {machine_pauses()}; "
          f"dispatch {args.dispatch}; "
          f"median of {args.repeat} run(s) per row")
    print(f"{'N':>8} {'cycles/s':>10} {'runs':>15} {'agent-cycles/s':>15} {'/ raw 1 key':>12} "
          f"{'/ raw 1000 keys':>16} {'1/median':>9} {'stalls':>7} {'target':>8}")
    for r in rows:
        target = 1000.0 if r["label"] == "default" else 20.0 if r["n"] >= 1000 else None
        verdict = "" if target is None else _verdict(r["cycles"] >= target, loaded)
        tgt = "" if target is None else f">={target:.0f} {verdict}"
        spread = f"{r['low']:.0f}-{r['high']:.0f}"
        print(f"{r['label']:>8} {r['cycles']:10.1f} {spread:>15} {r['agent_cycles']:15,.0f} "
              f"{r['agent_cycles'] / raw1:12.4f} {r['agent_cycles'] / raw1000:16.4f} "
              f"{1 / r['median_cycle']:9.0f} {100 * r['stall_share']:6.0f}% {tgt:>8}")
    print("cycles/s: whole-run rate of the median run (the target's measure); 1/median: the "
          "rate of a typical cycle; stalls: share of the run in cycles over "
          f"{STALL:g}x the median (machine pauses).")
    if rust_rows:
        print_rust(rows, rust_rows, loaded)
    if loaded:
        print(f"LOADED: the load average before the run exceeded {CALM_LOAD:g} on 2 cores, so a "
              "target verdict "
              "(marked ?) is not a claim either way; read the ratios, and take the targets from "
              "a calm run.")
    return 0


CALM_LOAD = 1.5
"""Above this load average (2 cores) the run shares the machine and its targets are not judged."""


def _verdict(met: bool, loaded: bool) -> str:
    return ("ok" if met else "MISS") + ("?" if loaded else "")


def rust_available() -> bool:
    from shoal import rust

    try:
        rust.binary(rust.HOST)
    except rust.RustBinaryMissing as exc:
        print(f"no Rust-hosted rows: {exc}")
        return False
    return True


def rust_row(path: Path, n: int, ticks: int, repeat: int, label: str) -> dict:
    """The median of ``repeat`` Rust-hosted runs of ``path`` (1 Explorer, n-1 Supporters)."""
    runs = []
    for k in range(repeat):
        r = run_rust_cycle(path, [("explorer", 0, 1), ("supporter", 1, n - 1)], ticks)
        print(f"  N={label:>7} Rust host run {k + 1}/{repeat}: {r['world_cycles']:8.1f} "
              f"cycles/s (host CPU {r['host_cpu_ms']:.2f} ms, world main thread "
              f"{r['world_main_ms']:.2f} ms per cycle; world: {split_text(r['split'])})",
              flush=True)
        runs.append(r)
    runs.sort(key=lambda r: r["world_cycles"])
    row = dict(runs[len(runs) // 2], label=label)
    row["low"], row["high"] = runs[0]["world_cycles"], runs[-1]["world_cycles"]
    return row


OWN_SHARE_MS = 3.0
"""The world's own work per cycle at N >= 1000 (Rust host, with >= 100 cycles/s): issue 16."""


def own_share(split: dict[str, float]) -> float:
    """The world's own ms per cycle: every section of its cycle but the wait for the acts."""
    return sum(v for k, v in split.items() if k not in ("wait_acts", "acts handled"))


def print_rust(rows: list[dict], rust_rows: list[dict], loaded: bool) -> None:
    """Python- and Rust-hosted rows side by side, by the world's own mean cycle rate."""
    print(f"\n{'N':>8} {'Python host':>12} {'Rust host':>10} {'runs':>13} {'Rust/Python':>12} "
          f"{'target':>17} {'world own':>10} {'own target':>11} {'host CPU':>9} "
          f"{'world CPU':>14}  where a Rust-hosted cycle goes (world sections, ms per cycle)")
    for py, rs in zip(rows, rust_rows, strict=True):
        ratio = rs["world_cycles"] / max(py["world_cycles"], 1e-9)
        tgt = own_tgt = ""
        own = own_share(rs["split"])
        if py["n"] >= 1000:
            ok = rs["world_cycles"] >= 60.0 and ratio >= 1.8
            tgt = f">=60, >=1.8x {_verdict(ok, loaded)}"
            fast = rs["world_cycles"] >= 100.0 and own <= OWN_SHARE_MS
            own_tgt = f"<={OWN_SHARE_MS:g} ms {_verdict(fast, loaded)}"
        spread = f"{rs['low']:.0f}-{rs['high']:.0f}"
        print(f"{py['label']:>8} {py['world_cycles']:12.1f} {rs['world_cycles']:10.1f} "
              f"{spread:>13} {ratio:11.2f}x {tgt:>17} {own:7.2f} ms {own_tgt:>11} "
              f"{rs['host_cpu_ms']:6.2f} ms "
              f"{rs['world_main_ms']:6.2f}+{rs['world_other_ms']:.2f} ms  "
              f"{split_text(rs['split'])}")
    print("Python host / Rust host: the world's mean lockstep cycles/s with the agents in one "
          "Python AgentHost / in shoal-host processes (median run); host CPU: the shoal-host "
          "processes' own CPU time per cycle from their joins to the world's last cycle, the "
          "part of wait_acts that was the host working; world CPU: the world's main thread "
          "(the cycle's serial path: 1000 / this is the most cycles/s any host can get; it "
          "includes up to ~1 ms a cycle of polling the act channel before blocking, after a "
          "short wait only) + its "
          "other threads (Zenoh's I/O), on the same two cores as the hosts; sections as the "
          "world reports them in its stop line (wait_acts includes the world handling the acts "
          "as they arrive); world own: the sum of those sections but wait_acts, the world's "
          "own work per cycle (sensors, packing, puts, taking the acts, the step), with its "
          "target at N >= 1000 (and >= 100 cycles/s).")


if __name__ == "__main__":
    sys.exit(main())
