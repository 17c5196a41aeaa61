"""``shoal run [SCENARIO]``: launch a whole scenario, show progress, stop it cleanly.

What it starts, each as its own OS process (``python -m shoal.cli ...``):

1. the world (``shoal world``), listening on ``tcp/127.0.0.1:<port>`` (7447 if free, else any
   free port; ``--listen`` overrides; with ``--discover`` on all interfaces);
2. the router (``shoal router``) when ``shoal.router.process`` exists and the scenario has a
   ``[channel]`` table, and the analyzer (``shoal analyzer``, with ``--rerun``, ``--save``,
   ``--web``, ``--viewer-url``, ``--grpc-port``, ``--web-port``, ``--run-dir``, ``--runs``,
   ``--no-log`` passed through) when ``shoal.analyzer.process`` exists (``--no-router``,
   ``--no-analyzer`` skip them);
3. every agent: Python groups through ``shoal agent KIND --id N --behaviour B`` (one process per
   agent, or ``--per-process K`` agents per process; ``--eval-interval`` from ``[metrics]
   eval_interval``), other languages through the group's
   ``command`` with ``--id N --connect ENDPOINT --sim NAME`` appended.

Every child connects to the world's endpoint (and the peers gossip their own). Nothing waits for
anything at start: agents retry their join until the world answers. The run-state file
(:mod:`shoal.runstate`) maps agent ids to pids for ``shoal kill``; logs go to
``<run dir>/logs/<component>.out|.err``.

Progress (tick, simulated time, alive agents, cycle rate) comes from ``world/ctl`` status.
``[[faults]]`` are executed on time: in lockstep the launcher pauses the world, steps it to the
fault's exact tick through ``world/ctl``, SIGKILLs the listed agents' processes (or the
router/analyzer), waits for the world to count them gone and resumes
(:mod:`shoal.launcher_faults`); in realtime it kills in its ``world/clock`` callback at the
first clock at or after ``at``. The run ends when the world stops (its
duration, ``--ticks``, or ``shoal ctl stop``) or on Ctrl-C/SIGTERM: the world is stopped first,
then everything else (SIGINT, then SIGTERM, then SIGKILL, with timeouts). Exit status: 0, 1 when
a component failed (named, with the last lines of its stderr), 2 for bad input, 130 when
interrupted.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import signal
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import msgpack

from shoal import net, rust
from shoal.errors import ShoalError
from shoal.launcher_faults import fault_tick, step_to, wait_alive_at_most
from shoal.launcher_procs import Component, stop_all, wait_all
from shoal.launcher_progress import Progress, format_progress
from shoal.runstate import RunState, remove_run_state, run_dir, write_run_state

PYTHON_SHOAL = [sys.executable, "-m", "shoal.cli"]
_unpackb = msgpack.unpackb
_STOP_LINE = re.compile(rb"stopped at tick (\d+)")


def _world_stop_tick(lines: list[Any]) -> int | None:
    """The tick in the world's ``stopped at tick N`` line, if it printed one."""
    for line in reversed(lines):
        raw = line.encode() if isinstance(line, str) else line
        match = _STOP_LINE.search(raw)
        if match:
            return int(match.group(1))
    return None


READY_MARKERS = {"router": b": channel ", "analyzer": b": ready"}
"""What the router and the analyzer print once they are up (terrain fetched, kernels compiled,
subscriptions declared): the agents start only then, so no early tick goes unseen."""
SERVICE_READY_TIMEOUT = 120.0
OPTIONAL = {"router": ("shoal.router.process", "channel"),
            "analyzer": ("shoal.analyzer.process", None)}
"""Optional components: the module that must exist and the scenario table that asks for it
(None: always, when the module exists)."""
ANALYZER_FLAGS = (("--rerun", False), ("--save", True), ("--web", False), ("--viewer-url", True),
                  ("--grpc-port", True), ("--web-port", True), ("--run-dir", True),
                  ("--runs", True), ("--no-log", False))
"""``shoal run`` flags passed through to ``shoal analyzer`` (flag, takes a value)."""


@dataclass(frozen=True)
class RunOptions:
    """The launcher's settings (command-line flags)."""

    ticks: int | None = None
    mode: str | None = None
    seed: int | None = None
    sim: str | None = None
    per_process: int = 1
    router: bool = True
    analyzer: bool = True
    quiet: bool = False
    network: net.NetworkOptions | None = None
    analyzer_args: tuple[str, ...] = ()


def module_present(name: str) -> bool:
    """Whether ``name`` can be imported (its parent packages are imported to find out)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def choose_endpoints(options: net.NetworkOptions) -> tuple[list[str], str]:
    """The world's listen endpoints and the endpoint every other process connects to."""
    if options.listen:
        first = options.listen[0]
        for any_host in ("0.0.0.0", "[::]"):
            first = first.replace(f"/{any_host}:", f"/{net.LOOPBACK}:")
        return list(options.listen), first
    port = net.DEFAULT_PORT if net.port_free(net.DEFAULT_PORT) else net.free_port()
    host = "0.0.0.0" if options.discover else net.LOOPBACK
    return [f"tcp/{host}:{port}"], f"tcp/{net.LOOPBACK}:{port}"


def plan(scenario: Any, scenario_arg: str, sim: str, opts: RunOptions,
         listen: list[str], endpoint: str, log_dir: Path) -> list[Component]:
    """Every component of the run, world first, agents last (not started)."""
    network = opts.network or net.NetworkOptions(sim=sim)
    child_net = replace(network, sim=sim, listen=(), connect=(endpoint, *network.connect))
    world_net = replace(network, sim=sim, listen=tuple(listen))
    world_argv = [*PYTHON_SHOAL, "world", scenario_arg, *world_net.to_argv()]
    if opts.ticks is not None:
        world_argv += ["--ticks", str(opts.ticks)]
    if opts.mode is not None:
        world_argv += ["--mode", opts.mode]
    if opts.seed is not None:
        world_argv += ["--seed", str(opts.seed)]
    components = [Component("world", "world", world_argv, log_dir)]
    raw: Mapping[str, Any] = scenario.raw
    for name, (module, table) in OPTIONAL.items():
        if getattr(opts, name) and (table is None or table in raw) and module_present(module):
            argv = [*PYTHON_SHOAL, name, scenario_arg, *child_net.to_argv()]
            if opts.seed is not None:
                argv += ["--seed", str(opts.seed)]
            if name == "analyzer":
                argv += list(opts.analyzer_args)
            components.append(Component(name, name, argv, log_dir))
    eval_interval = eval_interval_of(scenario)
    join_timeout = max(30.0, float(scenario.clock.join_timeout) + 10.0)
    per = max(1, int(opts.per_process))
    for group in scenario.agents:
        ids = list(group.ids)
        if group.language == "rust":
            for start in range(0, len(ids), per):
                chunk = ids[start:start + per]
                argv = rust.host_argv(group.kind, str(group.behaviour), chunk,
                                      join_timeout=join_timeout, eval_interval=eval_interval,
                                      network_argv=child_net.to_argv())
                name = f"agent-{chunk[0]}" if len(chunk) == 1 else f"agents-{chunk[0]}-{chunk[-1]}"
                components.append(Component(name, "agent", argv, log_dir, ids=tuple(chunk)))
            continue
        if group.command:
            for i in ids:
                argv = [*group.command, "--id", str(i), "--connect", endpoint, "--sim", sim]
                components.append(Component(f"agent-{i}", "agent", argv, log_dir, ids=(i,)))
            continue
        for start in range(0, len(ids), per):
            chunk = ids[start:start + per]
            argv = [*PYTHON_SHOAL, "agent", group.kind, "--id", str(chunk[0]),
                    "--count", str(len(chunk)), "--behaviour", str(group.behaviour),
                    "--join-timeout", f"{join_timeout:g}", "--eval-interval",
                    f"{eval_interval:g}", *child_net.to_argv()]
            name = f"agent-{chunk[0]}" if len(chunk) == 1 else f"agents-{chunk[0]}-{chunk[-1]}"
            components.append(Component(name, "agent", argv, log_dir, ids=tuple(chunk)))
    return components


def eval_interval_of(scenario: Any) -> float:
    """``[metrics] eval_interval`` as the analyzer reads it (0.1 s without the analyzer)."""
    if module_present("shoal.analyzer.metrics"):
        from shoal.analyzer.metrics import eval_interval

        return float(eval_interval(scenario.metrics))
    return float(scenario.metrics.get("eval_interval", 0.1))


class Launcher:
    """One run: start the components, watch them, execute faults, stop, report."""

    def __init__(self, scenario: Any, components: list[Component], sim: str, endpoint: str,
                 opts: RunOptions, total_ticks: int | None) -> None:
        self.scenario = scenario
        self.components = components
        self.world = components[0]
        self.sim = sim
        self.endpoint = endpoint
        self.opts = opts
        self.total_ticks = total_ticks
        self.progress = Progress(quiet=opts.quiet)
        self.stop_event = threading.Event()
        self.interrupted = False
        self.started = False
        self.faults = sorted(scenario.faults, key=lambda f: f.at)
        self.lockstep = (opts.mode or scenario.clock.mode) == "lockstep"
        self.dt = float(scenario.clock.cycle)
        self.fault_log: list[str] = []
        self._reported: set[str] = set()
        self._by_id = {i: c for c in components for i in c.ids}
        self._session: Any = None
        self.clock: tuple[int, float] | None = None  # the latest world/clock (tick, time)
        self.last_status: dict[str, Any] = {}

    # -- faults (Zenoh callback thread) ------------------------------------------------------
    def _on_clock(self, sample: Any) -> None:
        try:
            msg = _unpackb(sample.payload.to_bytes())
            now = float(msg["time"])
            self.clock = (int(msg["tick"]), now)
        except Exception:  # noqa: BLE001 - a bad clock message is not ours to judge
            return
        while not self.lockstep and self.faults and now >= self.faults[0].at - 1e-9:
            fault = self.faults.pop(0)
            self.fault_log.append(self.execute(fault, now, int(msg.get("tick", -1))))

    def execute(self, fault: Any, now: float, tick: int) -> str:
        """Kill what ``fault`` names; the line that reports it."""
        done = []
        for target in fault.kill:
            component = self._by_id.get(target) if isinstance(target, int) else next(
                (c for c in self.components if c.role == target), None)
            if component is None:
                done.append(f"{target} (not running here)")
                continue
            component.kill()
            done.append(str(target) if not component.ids or len(component.ids) == 1
                        else f"{target} (with {component.name})")
        return (f"fault at {fault.at:g} s: killed {', '.join(done)} "
                f"(clock tick {tick}, t {now:.3f} s)")

    # -- the run -----------------------------------------------------------------------------
    def start(self) -> None:
        """Start world, router, analyzer, the launcher's session, then the agents.

        With lockstep faults due, the world is paused (at tick 0) before the agents start.
        """
        services = [c for c in self.components if c.role != "agent"]
        agents = [c for c in self.components if c.role == "agent"]
        for c in services:
            c.start()
        for c in services:  # before any agent joins: a lockstep world does not wait for them
            marker = READY_MARKERS.get(c.role)
            if marker is not None:
                c.wait_ready(marker, SERVICE_READY_TIMEOUT, self.stop_event)
        # Opened only now, after those forks: no Zenoh threads existed while they were made.
        network = self.opts.network or net.NetworkOptions(sim=self.sim)
        self._session = net.open_session(replace(
            network, sim=self.sim, listen=(), connect=(self.endpoint, *network.connect)))
        from shoal.protocol import keys

        self._clock_sub = self._session.declare_subscriber(keys.clock(self.sim), self._on_clock)
        if self.lockstep and self.faults:
            self._pause_before_start()
        for c in agents:
            c.start(pdeathsig=False)
        write_run_state(RunState(
            sim=self.sim, launcher=os.getpid(), endpoint=self.endpoint, world=self.world.pid,
            agents={i: c.pid for c in self.components for i in c.ids if c.pid is not None}))

    def _pause_before_start(self, timeout: float = 120.0) -> None:
        """Wait until the world answers ``world/ctl``, and pause it (it starts at tick 0)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.stop_event.is_set():
            if self.world.poll() is not None or self.command({"cmd": "pause"}):
                return
            self.stop_event.wait(0.05)

    def ctl(self, request: dict[str, Any]) -> dict[str, Any] | None:
        """The world's reply to a ``world/ctl`` request (None: no reply)."""
        from shoal.protocol import decode, encode, keys

        payload = encode("ctl_request", {"v": 1, **request})
        try:
            for reply in self._session.get(keys.ctl(self.sim), payload=payload, timeout=0.5):
                if reply.ok is not None:
                    return decode("ctl_reply", reply.ok.payload.to_bytes())
        except Exception:  # noqa: BLE001 - progress and faults are best effort
            return None
        return None

    def status(self) -> dict[str, Any] | None:
        reply = self.ctl({"cmd": "status"})
        return None if reply is None else reply.get("status")

    def command(self, request: dict[str, Any]) -> bool:
        reply = self.ctl(request)
        return bool(reply and reply.get("ok"))

    def lockstep_faults(self) -> None:
        """Pause, step to each fault's exact tick, kill, wait for the deaths, resume."""
        if not self.command({"cmd": "pause"}):
            return
        try:
            while self.faults and not self.stop_event.is_set():
                fault = self.faults[0]
                target = fault_tick(fault.at, self.dt)
                if self.total_ticks is not None and target >= self.total_ticks:
                    self.faults.clear()  # the run ends first
                    break
                tick = step_to(target, self.status, self.command,
                               stopped=self.stop_event.is_set, seen=self._show)
                if tick is None or self.stop_event.is_set():
                    break
                self.started = True
                self.faults.pop(0)
                alive = int((self.status() or {}).get("alive", 0))
                victims = {i for t in fault.kill if isinstance(t, int)
                           for i in (self._by_id[t].ids if t in self._by_id else ())
                           if self._by_id[i].running}
                self.progress.say(self.execute(fault, tick * self.dt, tick))
                wait_alive_at_most(self.status, alive - len(victims), 2.0)
        finally:
            self.command({"cmd": "resume"})

    def _show(self, status: dict[str, Any]) -> None:
        status = dict(self._fresh(status), paused=False)  # paused only between fault steps
        if status.get("started"):
            self.last_status = status
        self.progress.update(format_progress(status, self.total_ticks))

    def watch(self) -> None:
        """Until the world exits, the launcher is signalled, or start-up fails."""
        next_poll = 0.0
        while not self.stop_event.is_set():
            if self.world.poll() is not None:
                return
            while self.fault_log:
                self.progress.say(self.fault_log.pop(0))
            for c in self.components[1:]:
                if c.failed and c.name not in self._reported:
                    self._reported.add(c.name)
                    self.progress.say(f"{c.name} failed ({c.describe_exit()})")
                    if not self.started:
                        self.progress.say("a component failed during start-up: stopping the run")
                        return
            now = time.monotonic()
            if now >= next_poll:
                next_poll = now + 0.25
                status = self.status()
                if status:
                    if self.lockstep and self.faults:
                        self.lockstep_faults()  # pauses at once: before the world starts ticking
                        continue
                    if status.get("started") and not self.started:
                        self.started = True
                        self.progress.restart()  # the first line once ticking starts
                    status = self._fresh(status)
                    ending = self.total_ticks is not None and \
                        int(status.get("tick", 0)) >= self.total_ticks
                    if (status.get("running") and not ending) or not self.last_status:
                        self.last_status = status  # the finish line: the last one mid-run
                    self.progress.update(format_progress(status, self.total_ticks))
            self.stop_event.wait(0.05)

    def _fresh(self, status: dict[str, Any]) -> dict[str, Any]:
        """``status`` with the tick and time of the latest clock, if that is newer."""
        clock = self.clock
        if clock is not None and clock[0] > int(status.get("tick", -1)):
            status = dict(status, tick=clock[0], time=clock[1])
        return status

    def stop(self) -> None:
        """World first (so it publishes its stop), then the rest: settle, INT, TERM, KILL."""
        stop_all([self.world], grace=5.0)
        others = self.components[1:]
        wait_all(others, 3.0)  # agents stop on the world's stop event by themselves
        stop_all(others)
        while self.fault_log:
            self.progress.say(self.fault_log.pop(0))

    def close(self) -> None:
        if self._session is not None:
            try:
                self._session.close()
            except Exception:  # noqa: BLE001, S110
                pass
            self._session = None
        remove_run_state(self.sim, os.getpid())

    def report(self) -> int:
        final = dict(self.last_status, cycle_rate=None, paused=False, started=True)
        final = self._fresh(final)
        stopped = _world_stop_tick(self.world.stdout_lines())
        if stopped is not None and stopped > int(final.get("tick", -1)):
            # the world's own stop line is the authority: its last clock may not reach us
            # before our session closes
            final["tick"] = stopped
            final["time"] = stopped * float(self.scenario.clock.cycle)
        if "tick" in final:
            self.progress.finish("finished: " + format_progress(final, self.total_ticks))
        else:
            self.progress.finish()
        for line in self.world.stdout_lines()[-3:]:
            self.progress.say(line)
        failed = [c for c in self.components if c.failed]
        forced = [c.name for c in self.components if c.forced]
        if forced:
            self.progress.say(f"had to SIGKILL: {', '.join(forced)}")
        for c in failed:
            print(f"shoal run: {c.name} failed ({c.describe_exit()}); last lines of "
                  f"{c.err_path}:", file=sys.stderr)
            for line in c.stderr_tail():
                print(f"    {line}", file=sys.stderr)
        if failed:
            return 1
        return 130 if self.interrupted else 0


def main(scenario_arg: str | None = None, opts: RunOptions | None = None) -> int:
    """Run a scenario (path or packaged name; None: the default) with its agents."""
    from shoal.scenarios import DEFAULT, load

    opts = opts or RunOptions()
    scenario_arg = scenario_arg or DEFAULT
    try:
        scenario = load(scenario_arg)
        sim = net.check_sim_name(opts.sim or scenario.simulation.name)
        network = replace(opts.network or net.NetworkOptions(), sim=sim)
        network.check()
        listen, endpoint = choose_endpoints(network)
        if opts.per_process < 1:
            raise ShoalError(f"--per-process: expected at least 1, got {opts.per_process}")
        rust.require(scenario)  # never compile at run time: fail now, naming the cargo command
    except ShoalError as exc:
        print(f"shoal run: {exc}", file=sys.stderr)
        return 2
    path = str(scenario.path) if scenario.path is not None else scenario_arg
    log_dir = run_dir(sim) / "logs"
    shutil.rmtree(log_dir, ignore_errors=True)
    components = plan(scenario, path, sim, replace(opts, network=network), listen, endpoint,
                      log_dir)
    total = opts.ticks if opts.ticks is not None else scenario.simulation.total_ticks(
        scenario.clock.cycle)
    launcher = Launcher(scenario, components, sim, endpoint, replace(opts, network=network),
                        total)
    agents = sum(len(c.ids) for c in components)
    launcher.progress.say(
        f"shoal run {scenario.label}: sim {sim}, world on {endpoint}, {agents} agents in "
        f"{sum(1 for c in components if c.role == 'agent')} processes"
        + "".join(f", {c.role}" for c in components if c.role in OPTIONAL)
        + f"; logs in {log_dir}")

    def on_signal(signum: int, frame: object) -> None:
        launcher.interrupted = True
        launcher.stop_event.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        launcher.start()
        launcher.watch()
        launcher.stop()
        return launcher.report()
    finally:
        stop_all(launcher.components, grace=0.5, term=1.0)  # nothing outlives the launcher
        launcher.close()
        for s, handler in previous.items():
            signal.signal(s, handler)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal run``."""
    p = subparsers.add_parser(
        "run", help="launch a scenario: world, router, analyzer and every agent",
        description="Start the world, the router and analyzer (when present) and every agent "
                    "of a scenario as separate processes; show progress; stop cleanly.")
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario file or packaged name (default: explorer_supporters)")
    p.add_argument("--ticks", type=int, default=None, metavar="N",
                   help="stop after N ticks (default: the scenario's duration)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="clock mode (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="override [simulation] seed")
    p.add_argument("--sim", default=None, help="simulation name (default: the scenario's)")
    p.add_argument("--per-process", type=int, default=1, metavar="K",
                   help="host up to K Python agents of a group per process (default 1)")
    p.add_argument("--no-router", action="store_true", help="do not start the router")
    p.add_argument("--no-analyzer", action="store_true", help="do not start the analyzer")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    g = p.add_argument_group("analyzer (passed to shoal analyzer; see docs/analyzer.md)")
    g.add_argument("--rerun", action="store_true", help="stream to a native rerun viewer")
    g.add_argument("--save", metavar="FILE.rrd", help="record the run to an .rrd file")
    g.add_argument("--web", action="store_true", help="serve the rerun web viewer")
    g.add_argument("--viewer-url", metavar="URL", help="stream to a running rerun viewer")
    g.add_argument("--grpc-port", type=int, metavar="PORT")
    g.add_argument("--web-port", type=int, metavar="PORT")
    g.add_argument("--run-dir", metavar="DIR", help="write the run log into DIR")
    g.add_argument("--runs", metavar="ROOT", help="folder for new run folders")
    g.add_argument("--no-log", action="store_true", help="keep no run log")
    net.add_network_arguments(p)
    p.set_defaults(func=_run_cli)
    return p


def _run_cli(args: argparse.Namespace) -> int:
    try:
        network = net.NetworkOptions.coerce(args)
    except ShoalError as exc:
        print(f"shoal run: {exc}", file=sys.stderr)
        return 2
    passed: list[str] = []
    for flag, takes_value in ANALYZER_FLAGS:
        value = getattr(args, flag[2:].replace("-", "_"))
        if takes_value and value is not None:
            passed += [flag, str(value)]
        elif not takes_value and value:
            passed.append(flag)
    opts = RunOptions(ticks=args.ticks, mode=args.mode, seed=args.seed, sim=args.sim,
                      per_process=args.per_process, router=not args.no_router,
                      analyzer=not args.no_analyzer, quiet=args.quiet, network=network,
                      analyzer_args=tuple(passed))
    return main(args.scenario, opts)
