"""Chaos: SIGKILL half of a 50-agent swarm at random times in a realtime run at 10 ms.

Writes a scenario (``scenarios/realtime.toml``'s world and kinds, 1 explorer and 49 supporters)
whose ``[[faults]]`` kill ``--fraction`` of the agents, one each, in a random order at times
drawn from a ``numpy.random.Generator`` seeded with ``--seed`` (uniform over the middle 80 % of
the run), and runs it with ``shoal run`` (the launcher's realtime faults: a real SIGKILL of the
agent's process at the first ``world/clock`` at or after the fault's time). Each victim is alone
in its process, so a SIGKILL kills exactly one agent; the survivors share hosts
(``--per-process``). Both are Rust hosts by default (``shoal-host``: a Python agent at 100
cycles/s costs far more CPU, see docs/hardening.md). Meanwhile this process follows the run's
``world/events``, the launcher's children in /proc (exits, CPU, RSS) and, through Zenoh's
transport log, every link that closed (:mod:`chaos_watch`); the pause probe of
``bench/realtime.py`` notes when the machine did not run processes at all.

It prints the CPU each role used per tick against the machine's cores, then a verdict per
acceptance point of issue 15 (exit status 0 when all hold):

- the world's own deadline misses (those the machine's pauses in their cycle do not explain)
  under 1 % of cycles, beside the same-run baseline of the pause probe and their ratio;
- no process but the killed ones exited (and the launcher's status is 0);
- every death on ``world/events``, in the run log (``events.arrows``) and in its ``alive``
  metric, each victim exactly once;
- nothing else lost: no re-join (a lost token), every tick and every agent in the run log's
  state and metrics, every survivor alive at the end, no link closed by an expired lease or a
  blocked put while the world ticked.

    .venv/bin/python bench/chaos.py                       # 50 agents, kill 25, 20 s (~1 min)
    .venv/bin/python bench/chaos.py --survivors python    # the survivors in Python hosts
    .venv/bin/python bench/chaos.py --seconds 60 --seed 7

The machine is shared: the figures hold only for the load printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent))
from chaos_watch import TRANSPORT_LOG, Usage, Watch, link_faults, role_of  # noqa: E402
from realtime import PauseProbe, unexplained  # noqa: E402 - this folder's own bench

from shoal.bus import net  # noqa: E402
from shoal.protocol import keys  # noqa: E402

PY = sys.executable
SIM = "chaos"
REALTIME = Path(__file__).resolve().parents[1] / "scenarios" / "realtime.toml"
STOP = re.compile(r"after (\d+) cycles, ([\d.]+) cycles/s \((\d+) deadline misses")


def kill_plan(rng: np.random.Generator, n: int, fraction: float,
              seconds: float) -> list[tuple[float, int]]:
    """``(time s, agent id)`` of each kill: ``round(fraction * n)`` distinct supporters, killed
    in a random order, each at a uniform time in the middle 80 % of the run (the first and last
    tenth stay quiet, so deaths are seen while the run is steady and before it ends).

    The victims are the last ids (supporters all: the same kind, placed in the same box by the
    seed's draw, so which of them die does not matter to the swarm); that lets
    :func:`scenario_text` put each victim alone in its process and the survivors together.
    """
    count = round(fraction * n)
    if not 0 < count < n:
        raise SystemExit(f"chaos: --fraction {fraction:g} of {n} agents kills {count}; expected "
                         f"between 1 and {n - 1} (agent 0, the explorer, is never killed)")
    victims = rng.permutation(np.arange(n - count, n))
    times = rng.uniform(0.1 * seconds, 0.9 * seconds, size=count)
    return sorted((round(float(t), 3), int(v)) for t, v in zip(times, victims, strict=True))


def scenario_text(n: int, seconds: float, kills: list[tuple[float, int]], seed: int,
                  survivors: str = "rust", victims: str = "rust") -> str:
    """The realtime scenario with ``n`` agents and one ``[[faults]]`` table per kill.

    Agent 0 is the explorer, the rest supporters: first the survivors as one group (which
    ``shoal run --per-process K`` hosts K to a process), then each victim as a group of its own,
    so its process hosts it alone and its SIGKILL takes nobody else down. ``survivors`` and
    ``victims``: the SDK of each (``python`` or ``rust``).
    """
    text = REALTIME.read_text()
    head, _, _ = text.partition("[[agents]]")
    head = head.replace('name = "realtime"', f'name = "{SIM}"')
    head = head.replace("seed = 42", f"seed = {seed}")
    head = head.replace('"1 Explorer + 10 Supporters, realtime at 10 ms"',
                        f'"chaos: 1 Explorer + {n - 1} Supporters, {len(kills)} killed"')
    head = head.replace("duration = 30.0", f"duration = {seconds}")
    first_victim = min(v for _, v in kills)
    groups = [(0, 1)] + ([(1, first_victim - 1)] if first_victim > 1 else [])
    groups += [(i, 1) for i in range(first_victim, n)]
    agents = "".join(_group(first, count, victims if first >= first_victim else survivors)
                     for first, count in groups)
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


@dataclass
class Outcome:
    """What one chaos run left: the launcher's status, the world's stop line, what was seen."""

    exit_code: int
    cycles: int
    misses: int
    rate: float
    world_ms: str
    agent_pids: dict[int, int]
    watch: Watch
    folder: Path  # the run folder (logs, run log)
    out: str  # the launcher's output
    link_faults: list[tuple[float, str, str]] = field(default_factory=list)
    world_sched: str = "not seen"  # the world's scheduling policy while it ticked

    def ticking(self) -> tuple[float, float, float, float, int]:
        """``(perf start, perf end, epoch start, epoch end, ticks)`` of the world's ticking."""
        if len(self.watch.ticks_at) < 2:
            return 0.0, 0.0, 0.0, 0.0, 0
        (p0, e0, k0), (p1, e1, k1) = self.watch.ticks_at[0], self.watch.ticks_at[-1]
        return p0, p1, e0, e1, k1 - k0


def run(n: int = 50, fraction: float = 0.5, seconds: float = 20.0, seed: int = 1,
        folder: Path | None = None, per_process: int = 25, survivors: str = "rust",
        victims: str = "rust", lease_ms: int | None = None
        ) -> tuple[list[tuple[float, int]], Outcome]:
    """Run the chaos scenario once; the kill plan and what was seen.

    ``lease_ms``: every process's Zenoh lease (a ``--config`` file for ``shoal run``), instead
    of shoal's default (:data:`shoal.bus.net.LEASE_MS`).
    """
    folder = Path(folder or tempfile.mkdtemp(prefix="shoal-chaos-"))
    folder.mkdir(parents=True, exist_ok=True)
    kills = kill_plan(np.random.default_rng(seed), n, fraction, seconds)
    path = folder / "chaos.toml"
    path.write_text(scenario_text(n, seconds, kills, seed, survivors, victims))
    run_dir = folder / "run"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.setdefault("RUST_LOG", TRANSPORT_LOG)
    argv = [PY, "-m", "shoal.cli", "run", str(path), "--run-dir", str(run_dir), "--quiet",
            "--per-process", str(per_process)]
    if lease_ms is not None:
        config = folder / "lease.json5"
        config.write_text(f"{{transport: {{link: {{tx: {{lease: {int(lease_ms)}, "
                          "keep_alive: 4}}}}\n")
        argv += ["--config", str(config)]
    watch = Watch()
    with open(folder / "launcher.log", "w") as log:
        launcher = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
        session = None
        try:
            state = _wait_run_state(run_dir, launcher)
            session = net.open_session({"connect": [state["endpoint"]], "sim": SIM})
            session.declare_subscriber(keys.events(SIM), watch.on_events)
            clock = session.declare_subscriber(keys.clock(SIM), zenoh.handlers.RingChannel(1))
            pids = _RunState(run_dir)
            world_sched = scheduling(pids.world())
            watch.follow(launcher, clock, pids.world, round(seconds / 0.01))
            code = launcher.wait(120)
        finally:
            if launcher.poll() is None:
                launcher.kill()
            if session is not None:
                session.close()
    world_out = (run_dir / "logs" / "world.out").read_text(errors="replace")
    stop = STOP.search(world_out)
    cycles, rate, misses = (int(stop.group(1)), float(stop.group(2)),
                            int(stop.group(3))) if stop else (0, 0.0, -1)
    ms = next((line.split("ms per cycle:")[1].strip() for line in world_out.splitlines()
               if "ms per cycle:" in line), "")
    return kills, Outcome(code, cycles, misses, rate, ms, pids.agents, watch, run_dir,
                          (folder / "launcher.log").read_text(errors="replace"),
                          link_faults(folder), world_sched)


def scheduling(pid: int | None) -> str:
    """The policy and nice value of ``pid``'s main thread (``shoal run --world-priority``)."""
    if pid is None:
        return "not seen"
    try:
        policy, nice = os.sched_getscheduler(pid), os.getpriority(os.PRIO_PROCESS, pid)
        rr = os.sched_getparam(pid).sched_priority
    except OSError as exc:
        return f"unknown ({exc.strerror})"
    name = {os.SCHED_RR: f"SCHED_RR {rr}", os.SCHED_FIFO: f"SCHED_FIFO {rr}"}.get(
        policy, "normal (SCHED_OTHER)")
    return f"{name}, nice {nice}"


class _RunState:
    """The launcher's run-state file, read again on each look (the pids appear as they start)."""

    def __init__(self, run_dir: Path) -> None:
        self.path = run_dir / "run-state.json"
        self.agents: dict[int, int] = {}

    def world(self) -> int | None:
        try:
            state = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        self.agents.update({int(k): int(v) for k, v in state.get("agents", {}).items()})
        return int(state["world"]) if state.get("world") else None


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


def own_misses(o: Outcome, pauses, pauses_longest, cycle: float = 0.01
               ) -> tuple[str, bool, str]:
    """The timed acceptance point: the world's own deadline misses beside the pause probe's.

    The world's own misses are those the machine's pauses in their cycle do not explain
    (:func:`realtime.unexplained`, at both ends of the probe's 1 ms resolution). The same-run
    baseline: the cycles of an empty 10 ms loop that a probe stall longer than one cycle would
    have made miss too (one per stall: the schedule restarts after a miss), over the ticking.
    """
    p0, p1, _, _, _ = o.ticking()
    cycles = max(o.cycles, 1)
    short = len(unexplained(o.watch.misses, pauses, cycle))
    least = len(unexplained(o.watch.misses, pauses_longest, cycle))
    inside = [(a, b) for a, b in pauses_longest if b > p0 and a < p1]
    stalls = sum(1 for a, b in inside if b - a > cycle)
    probe_cycles = max((p1 - p0) / cycle, 1.0)
    own, base = 100 * short / cycles, 100 * stalls / probe_cycles
    ratio = f"{own / base:.2f}" if base > 0 else "- (the probe never stalled a cycle)"
    figures = (f"{100 * least / cycles:.2f}-{own:.2f} % ({least}-{short} of {o.cycles} cycles; "
               f"{o.misses} misses in all, {100 * o.misses / cycles:.2f} %); pause probe, same "
               f"run: {stalls} stalls over one cycle ({base:.2f} % of its cycles), "
               f"{len(inside)} pauses, {1e3 * sum(b - a for a, b in inside):.0f} ms in all, "
               f"longest {1e3 * max((b - a for a, b in inside), default=0.0):.0f} ms; "
               f"own misses / probe stalls: {ratio}")
    return "the world's own deadline misses < 1 % of cycles", own < 1.0, figures


def checks(kills: list[tuple[float, int]], o: Outcome, n: int) -> list[tuple[str, bool, str]]:
    """``(what, held, figures)`` of each invariant that does not depend on the machine's load:
    no other process ended, every death recorded once, nothing else lost."""
    victims = sorted(v for _, v in kills)
    victim_pids = {o.agent_pids.get(v) for v in victims}
    ended = o.watch.ended
    others = {pid: cmd for pid, (cmd, _) in ended.items() if pid not in victim_pids}
    killed = sorted(v for v in victims if o.agent_pids.get(v) in ended)
    deaths = sorted(i for _, i in o.watch.deaths)
    out = [("no process but the killed ones exited", not others and killed == victims,
            f"{len(killed)} of {len(victims)} killed processes ended, others: "
            + ("; ".join(f"{pid} {cmd[-60:]}" for pid, cmd in others.items()) or "none")),
           ("launcher exit status 0", o.exit_code == 0, str(o.exit_code)),
           ("deaths on world/events: each victim once, no survivor", deaths == victims,
            f"{len(deaths)} deaths for {len(victims)} kills")]
    if not (o.folder / "events.arrows").exists():
        return [*out, ("the analyzer's run log exists", False, f"none in {o.folder}")]
    return out + _run_log_checks(o, n, victims) + [_links_check(o)]


def _run_log_checks(o: Outcome, n: int, victims: list[int]) -> list[tuple[str, bool, str]]:
    from shoal.analyzer import load_run
    from shoal.analyzer.runlog import load_events

    events = load_events(o.folder).to_pydict()
    logged = sorted(i for t, i in zip(events["type"], events["id"], strict=True) if t == "death")
    joins = sum(1 for t in events["type"] if t == "join")
    out = [("deaths in the run log (events.arrows): each victim once", logged == victims,
            f"{len(logged)} deaths for {len(victims)} kills"),
           ("no token lost: one join per agent in the run log", joins == n,
            f"{joins} joins of {n} agents")]
    state, metrics = load_run(o.folder)
    m = metrics.to_pydict()
    ticks, alive = np.array(m["tick"]), np.array(m["alive"], dtype=float)
    order = np.argsort(ticks)
    ticks, alive = ticks[order], alive[order]
    ok = (len(alive) > 0 and round(alive[0] - alive[-1]) == len(victims)
          and bool((np.diff(alive) <= 0).all()) and alive[-1] == n - len(victims))
    out.append(("deaths in the metrics: 'alive' falls by one per death, never rises", ok,
                f"{alive[0]:g} -> {alive[-1]:g}" if len(alive) else "no metrics"))
    out.append(("no tick lost: one metrics row per tick",
                len(ticks) > 0 and bool((np.diff(ticks) == 1).all()),
                f"ticks {ticks[0]}..{ticks[-1]}, {len(ticks)} rows" if len(ticks) else "none"))
    s = state.to_pydict()
    st, sid, salive = np.array(s["tick"]), np.array(s["id"]), np.array(s["alive"])
    if not len(st):
        return [*out, ("run log state", False, "no rows")]
    per_tick = np.bincount(st - st.min())
    out.append(("no state lost: every tick, every agent in the run log",
                bool((per_tick == n).all()),
                f"ticks {st.min()}..{st.max()}, {int((per_tick != n).sum())} ticks short"))
    dead_last = sorted(sid[(st == st.max()) & ~salive].tolist())
    out.append(("last state: the victims dead, every survivor alive", dead_last == victims,
                f"{len(dead_last)} dead"))
    return out


def _links_check(o: Outcome) -> tuple[str, bool, str]:
    """No link of a live process closed while the world ticked (see chaos_watch.link_faults)."""
    _, _, e0, e1, _ = o.ticking()
    during = [f for f in o.link_faults if not (f[0] < e0 or f[0] > e1)]  # no time: counted
    before = len(o.link_faults) - len(during)
    listed = "; ".join(f"{what} in {name}" for _, what, name in during[:6])
    return ("no link lost: no lease expired, no blocked put closed a link, while ticking",
            not during, f"{len(during)} while ticking{': ' + listed if listed else ''} "
            f"({before} at start-up or shutdown; from the Zenoh logs of the Python processes)")


def usage_lines(o: Outcome, victim_pids: set[int | None]) -> list[str]:
    """CPU ms per tick and RSS of each role while the world ticked, against the machine's
    cores: a run whose own processes need more CPU than the cores give cannot keep time."""
    p0, p1, _, _, ticks = o.ticking()
    if ticks < 1:
        return ["CPU: the world's ticks were not seen"]
    groups: dict[str, list[Usage]] = {}
    for pid, use in o.watch.usage.items():
        if use.cpu0 is None:
            continue
        role = role_of(use.cmd)
        if role == "agents":
            role = "killed agents" if pid in victim_pids else "surviving agents' hosts"
        groups.setdefault(role, []).append(use)
    total = sum(u.cpu - u.cpu0 for us in groups.values() for u in us)
    lines = [f"CPU of the run's processes while ticking ({ticks} ticks in {p1 - p0:.1f} s): "
             f"{1e3 * total / ticks:.1f} ms per tick, {100 * total / (p1 - p0):.0f} % of one "
             f"core ({os.cpu_count()} cores)"]
    if len(o.watch.own_cpu) == 2:
        own = o.watch.own_cpu[1] - o.watch.own_cpu[0]
        lines.append(f"  and this bench's own process (watching, not counted above): "
                     f"{1e3 * own / ticks:.2f} ms CPU per tick")
    for role, uses in groups.items():
        cpu = sum(u.cpu - u.cpu0 for u in uses)
        grow = max(u.rss_max - u.rss0 for u in uses)
        lines.append(f"  {role} ({len(uses)} process{'es' if len(uses) > 1 else ''}): "
                     f"{1e3 * cpu / ticks:.2f} ms CPU per tick; RSS "
                     f"{sum(u.rss0 for u in uses):.0f} MiB at the first tick, largest growth "
                     f"of one {grow:+.1f} MiB")
    return lines


def report(kills: list[tuple[float, int]], o: Outcome, n: int, load: tuple[float, float],
           pauses, pauses_longest, languages: str) -> bool:
    """Print the run's figures and the verdict per invariant; whether every one held."""
    print(f"chaos: {n} agents ({languages}), {len(kills)} SIGKILLed at random times, realtime "
          f"at 10 ms, {o.cycles} cycles ({o.rate:.1f} cycles/s); load average before "
          f"{load[0]:.2f}, after {load[1]:.2f} ({os.cpu_count()} cores, shared with whatever "
          "else runs)")
    print(f"  world's scheduling while it ticked: {o.world_sched} (shoal run "
          "--world-priority, default auto)")
    print(f"  world ms per cycle (wall, by section): {o.world_ms}")
    for line in usage_lines(o, {o.agent_pids.get(v) for _, v in kills}):
        print(f"  {line}")
    print("verdict:")
    ok = True
    for what, held, figures in [own_misses(o, pauses, pauses_longest), *checks(kills, o, n)]:
        ok = ok and held
        print(f"  {'ok ' if held else 'BAD'} {what}: {figures}")
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, default=50)
    parser.add_argument("--fraction", type=float, default=0.5, help="of the agents to kill")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated = wall seconds")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--per-process", type=int, default=25,
                        help="survivors hosted up to K to a process (each victim is alone in "
                             "its own); default 25")
    parser.add_argument("--survivors", choices=("python", "rust"), default="rust",
                        help="the survivors' SDK (default rust: shoal-host, built by `make "
                             "rust`)")
    parser.add_argument("--victims", choices=("python", "rust"), default="rust",
                        help="the killed agents' SDK (default rust)")
    parser.add_argument("--lease", type=int, default=None, metavar="MS",
                        help=f"every process's Zenoh lease in ms (default shoal's "
                             f"{net.LEASE_MS}): a process not run for longer loses its links")
    parser.add_argument("--folder", type=Path, default=None,
                        help="where the scenario, launcher log and run folder go (default: temp)")
    args = parser.parse_args(argv)
    load0 = os.getloadavg()[0]
    probe = PauseProbe()
    kills, outcome = run(args.agents, args.fraction, args.seconds, args.seed, args.folder,
                         args.per_process, args.survivors, args.victims, args.lease)
    pauses, longest = probe.stop()
    ok = report(kills, outcome, args.agents, (load0, os.getloadavg()[0]), pauses, longest,
                f"survivors {args.survivors}, victims {args.victims}, lease "
                f"{args.lease or net.LEASE_MS} ms")
    print(f"  run folder {outcome.folder}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
