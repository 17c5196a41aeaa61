"""Chaos: SIGKILL half of a 50-agent swarm at random times in a realtime run at 10 ms.

Writes a scenario (``scenarios/realtime.toml``'s world and kinds, 1 explorer and 49 supporters,
one agent per process) whose ``[[faults]]`` kill ``--fraction`` of the agents, one each, at
times drawn from a ``numpy.random.Generator`` seeded with ``--seed`` (uniform over the middle
of the run), and runs it with ``shoal run`` (the launcher's realtime faults: a real SIGKILL of
the agent's process at the first ``world/clock`` at or after the fault's time). Meanwhile this
process follows the run's ``world/events`` and the launcher's child processes, and the pause
probe of ``bench/realtime.py`` notes when the machine did not run processes at all.

Printed at the end, with what the acceptance of issue 15 asks of each:

- the world's deadline misses (from its stop line), and the world's own ones: the misses that
  the machine's pauses in their cycle do not explain (target < 1 % of cycles);
- which processes ended before the world stopped (only the killed agents may);
- the deaths in the world's events, in the analyzer's run log (``events.arrows``) and in its
  metrics (``alive`` drops by one at each death's tick): each victim exactly once, no survivor;
- what else could be lost: every tick in the run log's state and metrics from the first to the
  last, every survivor alive in the last state, the launcher's exit status 0.

    .venv/bin/python bench/chaos.py                       # 50 agents, kill 25, 20 s
    .venv/bin/python bench/chaos.py --seconds 60 --seed 7

The machine is shared: the figures hold only for the load printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from realtime import PauseProbe, unexplained  # noqa: E402 - this folder's own bench

from shoal import protocol  # noqa: E402
from shoal.bus import net  # noqa: E402
from shoal.protocol import keys  # noqa: E402

PY = sys.executable
SIM = "chaos"
REALTIME = Path(__file__).resolve().parents[1] / "scenarios" / "realtime.toml"
STOP = r"after (\d+) cycles, ([\d.]+) cycles/s \((\d+) deadline misses"


def kill_plan(rng: np.random.Generator, n: int, fraction: float,
              seconds: float) -> list[tuple[float, int]]:
    """``(time s, agent id)`` of each kill: ``round(fraction * n)`` distinct agents, each at a
    uniform time in the middle 80 % of the run (the first and last tenth stay quiet, so deaths
    are seen while the run is steady and before it ends)."""
    victims = rng.choice(n, size=round(fraction * n), replace=False)
    times = rng.uniform(0.1 * seconds, 0.9 * seconds, size=len(victims))
    return sorted((round(float(t), 3), int(v)) for t, v in zip(times, victims, strict=True))


def scenario_text(n: int, seconds: float, kills: list[tuple[float, int]], seed: int,
                  language: str = "python") -> str:
    """The realtime scenario with ``n`` agents and one ``[[faults]]`` table per kill.

    Agent 0 is the explorer, the rest supporters. Each victim is a group of its own (so its
    process hosts it alone and its kill takes nobody else down); the survivors between two
    victims form one group, which ``shoal run --per-process K`` hosts K to a process.
    """
    text = REALTIME.read_text()
    head, _, _ = text.partition("[[agents]]")
    head = head.replace('name = "realtime"', f'name = "{SIM}"')
    head = head.replace("seed = 42", f"seed = {seed}")
    head = head.replace('"1 Explorer + 10 Supporters, realtime at 10 ms"',
                        f'"chaos: 1 Explorer + {n - 1} Supporters, {len(kills)} killed"')
    head = head.replace("duration = 30.0", f"duration = {seconds}")
    victims = {v for _, v in kills}
    groups: list[tuple[int, int]] = []  # (first id, count)
    for i in range(n):
        if i in victims or i <= 1 or (i - 1) in victims:
            groups.append((i, 1))
        else:
            groups[-1] = (groups[-1][0], groups[-1][1] + 1)
    agents = "".join(_group(first, count, language) for first, count in groups)
    faults = "".join(f"\n[[faults]]\nat = {at}\nkill = [{victim}]\n" for at, victim in kills)
    return head + agents + '\n[channel]\nmodel = "acoustic"\n' + faults


def _group(first: int, count: int, language: str) -> str:
    kind = "explorer" if first == 0 else "supporter"
    behaviour = (f'language = "rust"\nbehaviour = "{kind}"' if language == "rust" else
                 f'behaviour = "shoal.agents.{kind}:{kind.title()}"')
    if first == 0:
        return f"""
[[agents]]
kind = "explorer"
{behaviour}
placement = {{ kind = "point", pos = [64.0, 64.0, -10.0] }}
"""
    return f"""
[[agents]]
kind = "supporter"
{behaviour}
count = {count}
placement = {{ kind = "random_box", min = [24.0, 24.0, -14.0], max = [104.0, 104.0, -6.0], \
heading = "random" }}
params = {{ range = 10.0, tolerance = 1.0 }}
"""


def children(pid: int) -> dict[int, str]:
    """Every descendant of ``pid``: pid -> its command line (from /proc)."""
    out: dict[int, str] = {}
    todo = [pid]
    while todo:
        parent = todo.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            for kid in kids:
                try:
                    cmd = Path(f"/proc/{kid}/cmdline").read_bytes().replace(b"\0", b" ")
                except OSError:
                    continue
                out[kid] = cmd.decode(errors="replace").strip()
                todo.append(kid)
    return out


def running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie (a killed child not yet reaped)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


@dataclass
class Watch:
    """What this process saw of the run: world events and which children ended when."""

    misses: list[tuple[float, float]] = field(default_factory=list)
    deaths: list[tuple[int, int]] = field(default_factory=list)  # (tick, id)
    ended: dict[int, tuple[str, int]] = field(default_factory=dict)  # pid -> (cmd, tick)
    tick: int = -1
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_events(self, sample) -> None:
        seen = time.perf_counter()
        msg = protocol.decode("events", sample.payload.to_bytes())
        with self.lock:
            for event in msg["events"]:
                if event.get("type") == "deadline_miss":
                    self.misses.append((seen, float(event["overrun"])))
                elif event.get("type") == "death":
                    self.deaths.append((int(msg["tick"]), int(event["id"])))

    def on_clock(self, sample) -> None:
        self.tick = int(protocol.decode("clock", sample.payload.to_bytes())["tick"])


@dataclass
class Outcome:
    exit_code: int
    cycles: int
    misses: int
    rate: float
    seen_misses: list[tuple[float, float]]
    early_exits: dict[int, tuple[str, int]]
    agent_pids: dict[int, int]
    deaths_seen: list[tuple[int, int]]
    folder: Path
    out: str


def run(n: int = 50, fraction: float = 0.5, seconds: float = 20.0, seed: int = 1,
        folder: Path | None = None, per_process: int = 5, language: str = "python",
        lease_ms: int | None = None) -> tuple[list[tuple[float, int]], Outcome]:
    """Run the chaos scenario once; the kill plan and what was seen.

    ``lease_ms``: every process's Zenoh lease (a ``--config`` file for ``shoal run``), instead
    of shoal's 1000 ms default.
    """
    folder = Path(folder or tempfile.mkdtemp(prefix="shoal-chaos-"))
    folder.mkdir(parents=True, exist_ok=True)
    kills = kill_plan(np.random.default_rng(seed), n, fraction, seconds)
    path = folder / "chaos.toml"
    path.write_text(scenario_text(n, seconds, kills, seed, language))
    run_dir = folder / "run"
    log = open(folder / "launcher.log", "w")  # noqa: SIM115 - closed below
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    argv = [PY, "-m", "shoal.cli", "run", str(path), "--run-dir", str(run_dir), "--quiet",
            "--per-process", str(per_process)]
    if lease_ms is not None:
        config = folder / "lease.json5"
        config.write_text(f"{{transport: {{link: {{tx: {{lease: {int(lease_ms)}, "
                          "keep_alive: 4}}}}\n")
        argv += ["--config", str(config)]
    launcher = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
    watch = Watch()
    session = None
    try:
        state = _wait_run_state(run_dir, launcher)
        session = net.open_session({"connect": [state["endpoint"]], "sim": SIM})
        session.declare_subscriber(keys.events(SIM), watch.on_events)
        session.declare_subscriber(keys.clock(SIM), watch.on_clock)
        agent_pids = _follow(launcher, run_dir, watch, round(seconds / 0.01))
        code = launcher.wait(120)
    finally:
        if launcher.poll() is None:
            launcher.kill()
        log.close()
        if session is not None:
            session.close()
    out = (folder / "launcher.log").read_text()
    world_out = (run_dir / "logs" / "world.out").read_text()
    import re

    stop = re.search(STOP, world_out)
    cycles, rate, misses = (int(stop.group(1)), float(stop.group(2)),
                            int(stop.group(3))) if stop else (0, 0.0, -1)
    return kills, Outcome(code, cycles, misses, rate, list(watch.misses), dict(watch.ended),
                          agent_pids, list(watch.deaths), run_dir, out)


def _wait_run_state(run_dir: Path, launcher: subprocess.Popen, timeout: float = 300.0) -> dict:
    path = run_dir / "run-state.json"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if launcher.poll() is not None:
            raise SystemExit(f"chaos: the launcher exited ({launcher.returncode}) before its run "
                             f"started; see {run_dir}")
        try:
            state = json.loads(path.read_text())
            if state.get("endpoint") and state.get("agents"):
                return state
        except (OSError, ValueError):
            pass
        time.sleep(0.2)
    raise SystemExit(f"chaos: no run-state in {run_dir} after {timeout:g} s")


def _follow(launcher: subprocess.Popen, run_dir: Path, watch: Watch,
            last_tick: int) -> dict[int, int]:
    """Until the world's last tick: note each child that ends, with the tick it ended at."""
    procs: dict[int, str] = {}
    agent_pids: dict[int, int] = {}
    world_pid = None
    while launcher.poll() is None:
        for pid, cmd in children(launcher.pid).items():
            procs.setdefault(pid, cmd)
        try:
            state = json.loads((run_dir / "run-state.json").read_text())
            agent_pids = {int(k): int(v) for k, v in state["agents"].items()} or agent_pids
            world_pid = state.get("world") or world_pid
        except (OSError, ValueError, KeyError):
            pass
        if watch.tick >= last_tick - 1 or (world_pid is not None
                                           and not running(int(world_pid))):
            break  # the world stops: from here on every process ends, as it should
        for pid, cmd in procs.items():
            if pid not in watch.ended and not running(pid):
                watch.ended[pid] = (cmd, watch.tick)
        time.sleep(0.05)
    return agent_pids


def report(kills: list[tuple[float, int]], o: Outcome, n: int, load: tuple[float, ...],
           pauses, pauses_longest, cycle: float = 0.01) -> bool:
    """Print the figures and checks; whether every invariant held."""
    print(f"chaos: {n} agents, {len(kills)} SIGKILLed at random times, realtime at "
          f"{1e3 * cycle:g} ms, {o.cycles} cycles ({o.rate:.1f} cycles/s); load average "
          f"before {load[0]:.2f}, after {load[1]:.2f} (2 cores, shared)")
    frac = o.misses / max(o.cycles, 1)
    own_short = unexplained(o.seen_misses, pauses, cycle)
    own_long = unexplained(o.seen_misses, pauses_longest, cycle)
    print(f"  world deadline misses: {o.misses} ({100 * frac:.2f} %); not explained by a machine "
          f"pause: {len(own_long)}-{len(own_short)} "
          f"({100 * len(own_long) / max(o.cycles, 1):.2f}-"
          f"{100 * len(own_short) / max(o.cycles, 1):.2f} %)  target < 1 %: "
          f"{'ok' if len(own_short) / max(o.cycles, 1) < 0.01 else 'MISSED'}")
    total = sum(b - a for a, b in pauses)
    print(f"  machine pauses seen by the probe: {len(pauses)}, {1e3 * total:.0f} ms in all, "
          f"longest {1e3 * max((b - a for a, b in pauses), default=0.0):.1f} ms")
    ok = True
    for what, held, figures in checks(kills, o, n):
        ok = ok and held
        print(f"  {'ok ' if held else 'BAD'} {what}: {figures}")
    return ok


def checks(kills: list[tuple[float, int]], o: Outcome, n: int) -> list[tuple[str, bool, str]]:
    """``(what, held, figures)`` of each invariant: deaths recorded, no other exit, no loss."""
    from shoal.analyzer import load_run
    from shoal.analyzer.runlog import load_events

    victims = sorted(v for _, v in kills)
    out = [("launcher exit status 0", o.exit_code == 0, str(o.exit_code))]
    victim_pids = {o.agent_pids.get(v) for v in victims}
    others = {pid: cmd for pid, (cmd, _) in o.early_exits.items() if pid not in victim_pids}
    out.append(("no process but the killed ones ended before the world stopped", not others,
                "; ".join(f"{pid} {cmd[-60:]}" for pid, cmd in others.items()) or "none"))
    killed = sorted(v for v in victims if o.agent_pids.get(v) in o.early_exits)
    out.append(("every killed agent's process ended", killed == victims,
                f"{len(killed)} of {len(victims)}"))
    out.append(("deaths on world/events: the victims, once each",
                sorted(i for _, i in o.deaths_seen) == victims, f"{len(o.deaths_seen)} deaths"))
    if not (o.folder / "events.arrows").exists():
        return [*out, ("the analyzer's run log exists", False, f"none in {o.folder}")]
    events = load_events(o.folder).to_pydict()
    logged = sorted(i for t, i in zip(events["type"], events["id"], strict=True) if t == "death")
    out.append(("deaths in the run log (events.arrows): the victims, once each",
                logged == victims, f"{len(logged)} deaths"))
    state, metrics = load_run(o.folder)
    m = metrics.to_pydict()
    ticks, alive = np.array(m["tick"]), np.array(m["alive"], dtype=float)
    order = np.argsort(ticks)
    ticks, alive = ticks[order], alive[order]
    ok = (len(alive) > 0 and round(alive[0] - alive[-1]) == len(victims)
          and bool((np.diff(alive) <= 0).all()) and alive[-1] == n - len(victims))
    out.append(("metrics: 'alive' falls by one per death, never rises", ok,
                f"{alive[0]:g} -> {alive[-1]:g}" if len(alive) else "no metrics"))
    out.append(("metrics: one row per tick, none missing",
                len(ticks) > 0 and bool((np.diff(ticks) == 1).all()),
                f"ticks {ticks[0]}..{ticks[-1]}, {len(ticks)} rows" if len(ticks) else "none"))
    s = state.to_pydict()
    st, sid, salive = np.array(s["tick"]), np.array(s["id"]), np.array(s["alive"])
    if not len(st):
        return [*out, ("run log state", False, "no rows")]
    per_tick = np.bincount(st - st.min())
    out.append(("run log state: every tick, every agent", bool((per_tick == n).all()),
                f"ticks {st.min()}..{st.max()}, {int((per_tick != n).sum())} ticks short"))
    last = st == st.max()
    dead_last = sorted(sid[last & ~salive].tolist())
    out.append(("last state: the victims dead, every survivor alive", dead_last == victims,
                f"{len(dead_last)} dead"))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, default=50)
    parser.add_argument("--fraction", type=float, default=0.5)
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated = wall seconds")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--per-process", type=int, default=5,
                        help="survivors hosted up to K to a process (each victim is alone in "
                             "its own); default 5")
    parser.add_argument("--folder", type=Path, default=None,
                        help="where the scenario, launcher log and run folder go (default: temp)")
    parser.add_argument("--language", choices=("python", "rust"), default="python",
                        help="the agents' SDK (rust: shoal-host, built by `make rust`)")
    parser.add_argument("--lease", type=int, default=None, metavar="MS",
                        help="every process's Zenoh lease in ms (default shoal's 1000): a "
                             "machine that stalls processes for longer drops their links")
    args = parser.parse_args(argv)
    load0 = os.getloadavg()[0]
    probe = PauseProbe()
    kills, outcome = run(args.agents, args.fraction, args.seconds, args.seed, args.folder,
                         args.per_process, args.language, args.lease)
    pauses, longest = probe.stop()
    ok = report(kills, outcome, args.agents, (load0, os.getloadavg()[0]), pauses, longest)
    print(f"  run folder {outcome.folder}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
