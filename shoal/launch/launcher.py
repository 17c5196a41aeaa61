"""``shoal run [SCENARIO]``: launch a scenario, show progress, stop it cleanly, say what happened.

Before any process starts, :func:`shoal.preflight.check_scenario` finds every scenario error in
this process (exit status 2, the file and the key named). Then each of these is its own OS
process (``python -P -m shoal.cli ...``: ``-P`` keeps the working directory off ``sys.path``, so a
folder holding a ``shoal/`` directory cannot shadow the package):

1. the world (``shoal world --wait-go``), on ``tcp/127.0.0.1:0`` (the kernel picks the port as
   Zenoh binds it; ``--listen`` overrides; with ``--discover`` on all interfaces; ``tls/`` when
   secured with certificates);
2. the router (``shoal router``) when the scenario has a ``[channel]`` table, and the analyzer
   (``shoal analyzer``, writing the run log into the run folder; ``--rerun``, ``--save``,
   ``--web``, ``--viewer-url``, ``--grpc-port``, ``--web-port``, ``--no-log`` passed through)
   (``--no-router``, ``--no-analyzer`` skip them);
3. every agent: Python groups through ``shoal agent KIND --id N --behaviour B`` (one process per
   agent, or ``--per-process K`` agents per process; ``--eval-interval`` from ``[metrics]
   eval_interval``; ``--path`` the scenario's folder), other languages through the group's
   ``command`` with ``--id N --connect ENDPOINT --sim NAME`` appended.

``--secure``: each process gets its identity's ``--config`` (:mod:`shoal.launch.secured`).

Start-up cannot race (:mod:`shoal.launch.start`): the world's clock and join timeout start at
the launcher's ``ctl start``, sent once every component reported ready; one that dies first
fails the run at once, named, with its stderr's last lines.

Each run has its own folder, ``runs/<sim>-<UTC time>[-k]/`` (``--runs ROOT``, or ``--run-dir``):
its id, its logs (``logs/<component>.out|.err``), its run-state (:mod:`shoal.runstate`) and the
analyzer's run log. Its world listens on its own port and every child connects to that port
only, so two runs of one scenario at once (same sim name) both run, each in its own Zenoh
network: an agent can only join its own run's world.

Progress: :mod:`shoal.launch.progress`; ``[[faults]]`` on time: :mod:`shoal.launch.faults`
(exact ticks in lockstep) or the ``world/clock`` callback (realtime). The run ends when the
world stops (its duration, ``--ticks``, ``shoal ctl stop``) or on Ctrl-C/SIGTERM: the world is
stopped first, then the rest (SIGINT, SIGTERM, SIGKILL); the summary follows
(:mod:`shoal.launch.report`). Exit status: 0, 1 when a component failed (named, with the last
lines of its stderr), 2 for bad input, 130 when interrupted. docs/runtime.md has the details.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import msgpack

from shoal import rust
from shoal.bus import net
from shoal.errors import ShoalError
from shoal.launch.faults import lockstep_faults
from shoal.launch.options import RunOptions, check_options
from shoal.launch.procs import Component, stop_all, wait_all
from shoal.launch.progress import Progress
from shoal.launch.report import report_exits
from shoal.launch.scaled import lease_network, scaled_scenario
from shoal.launch.secured import identity_net, with_credentials, world_network
from shoal.launch.start import (
    READY_MARKERS,
    StartupFailed,
    wait_ready,
    wait_world_endpoint,
    world_ctl,
)
from shoal.launch.summary import RunTally
from shoal.runstate import RunState, new_run_folder, remove_run_state, write_run_state
from shoal.security.identities import host_chunks, host_name
from shoal.signals import on_stop_signals

PYTHON_SHOAL = [sys.executable, "-P", "-m", "shoal.cli"]
"""How children are started: ``-P`` keeps the working directory off their ``sys.path``."""
_unpackb = msgpack.unpackb
OPTIONAL = {"router": "channel", "analyzer": None}
"""Components a run may leave out (``--no-router``, ``--no-analyzer``): the scenario table that
asks for each (None: always)."""


def plan_world(scenario_arg: str, sim: str, opts: RunOptions, log_dir: Path) -> Component:
    """The world component (not started): it waits for the launcher's go."""
    world_net = world_network(opts.network or net.NetworkOptions(sim=sim), opts, sim)
    argv = [*PYTHON_SHOAL, "world", scenario_arg, "--wait-go",
            "--priority", opts.world_priority, *world_net.to_argv()]
    for flag, value in (("--ticks", opts.ticks), ("--mode", opts.mode), ("--seed", opts.seed)):
        if value is not None:
            argv += [flag, str(value)]
    return Component("world", "world", argv, log_dir)


def plan(scenario: Any, scenario_arg: str, sim: str, opts: RunOptions, endpoint: str,
         log_dir: Path, run_folder: Path | None = None) -> list[Component]:
    """Router, analyzer and every agent of the run, connected to ``endpoint`` (not started)."""
    network = opts.network or net.NetworkOptions(sim=sim)
    child_net = replace(network, sim=sim, listen=(), connect=(endpoint, *network.connect))
    components = []
    raw: Mapping[str, Any] = scenario.raw
    for name, table in OPTIONAL.items():
        if getattr(opts, name) and (table is None or table in raw):
            argv = [*PYTHON_SHOAL, name, scenario_arg,
                    *identity_net(child_net, opts, name).to_argv()]
            if opts.seed is not None:
                argv += ["--seed", str(opts.seed)]
            if name == "analyzer":
                if run_folder is not None and "--no-log" not in opts.analyzer_args:
                    argv += ["--run-dir", str(run_folder)]
                argv += list(opts.analyzer_args)
            components.append(Component(name, name, argv, log_dir,
                                        ready=READY_MARKERS[name]))
    eval_interval = eval_interval_of(scenario)
    join_timeout = max(30.0, float(scenario.clock.join_timeout) + 10.0)
    base = str(scenario.base_dir)
    for group in scenario.agents:
        ids = list(group.ids)
        chunks = [list(c) for c in host_chunks([(ids, opts.per_process)])]
        if group.language == "rust":
            for chunk in chunks:
                net_argv = identity_net(child_net, opts, chunk).to_argv()
                argv = rust.host_argv(group.kind, str(group.behaviour), chunk,
                                      join_timeout=join_timeout, eval_interval=eval_interval,
                                      network_argv=net_argv, own_keys=opts.secure,
                                      realtime=(opts.mode or scenario.clock.mode) == "realtime")
                components.append(Component(host_name(chunk), "agent", argv, log_dir,
                                            ids=tuple(chunk)))
            continue
        if group.command:
            for i in ids:  # secured: its identity's --config too
                argv = [*group.command, "--id", str(i), "--connect", endpoint, "--sim", sim,
                        *identity_net(net.NetworkOptions(sim=sim), opts, [i]).to_argv()[2:]]
                components.append(Component(f"agent-{i}", "agent", argv, log_dir, ids=(i,)))
            continue
        for chunk in chunks:
            argv = [*PYTHON_SHOAL, "agent", group.kind, "--id", str(chunk[0]),
                    "--count", str(len(chunk)), "--behaviour", str(group.behaviour),
                    "--path", base, "--join-timeout", f"{join_timeout:g}", "--eval-interval",
                    f"{eval_interval:g}", *identity_net(child_net, opts, chunk).to_argv()]
            components.append(Component(host_name(chunk), "agent", argv, log_dir, ids=tuple(chunk),
                                        ready=READY_MARKERS["agent"]))
    return components


def eval_interval_of(scenario: Any) -> float:
    """``[metrics] eval_interval`` as the analyzer reads it."""
    from shoal.analyzer.metrics import eval_interval

    return float(eval_interval(scenario.metrics))


class Launcher:
    """One run: start the components, watch them, execute faults, stop, report."""

    def __init__(self, scenario: Any, scenario_path: str, sim: str, opts: RunOptions,
                 total_ticks: int | None, folder: Path) -> None:
        self.scenario = scenario
        self.scenario_path = scenario_path
        self.folder = folder
        self.log_dir = folder / "logs"
        self.world = plan_world(scenario_path, sim, opts, self.log_dir)
        self.components = [self.world]
        self.sim = sim
        self.endpoint = ""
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
        self.killed: dict[int, str] = {}  # agent id -> what killed it
        self._reported: set[str] = set()
        self._by_id: dict[int, Component] = {}
        self._session: Any = None
        self._subs: list[Any] = []
        self.tally = RunTally()
        self.clock: tuple[int, float] | None = None  # the latest world/clock (tick, time)
        self.last_status: dict[str, Any] = {}
        self.state: RunState | None = None
        self.wall_start = time.monotonic()
        self.wall_ticking: float | None = None
        self.wall_end: float | None = None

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
            for i in component.ids:
                self.killed[i] = f"fault at {fault.at:g} s"
            done.append(str(target) if not component.ids or len(component.ids) == 1
                        else f"{target} (with {component.name})")
        return (f"fault at {fault.at:g} s: killed {', '.join(done)} "
                f"(clock tick {tick}, t {now:.3f} s)")

    # -- the run -----------------------------------------------------------------------------
    def start(self) -> None:
        """World; once it listens, everything else; once all are ready, the go.

        Every child is started before the launcher opens its Zenoh session (so each gets the
        parent-death signal: no Zenoh threads exist yet while they are forked). With lockstep
        faults due, the world is paused before the go, so it starts paused at tick 0.
        """
        stopped = self.stop_event.is_set
        self.world.start()
        self.endpoint = wait_world_endpoint(self.world, stopped, self.progress.starting,
                                            self.progress.say)
        self.components += plan(self.scenario, self.scenario_path, self.sim, self.opts,
                                self.endpoint, self.log_dir, self.folder)
        self._by_id = {i: c for c in self.components for i in c.ids}
        for c in self.components[1:]:
            c.start()
        network = self.opts.network or net.NetworkOptions(sim=self.sim)
        self._session = net.open_session(identity_net(replace(
            network, sim=self.sim, listen=(), connect=(self.endpoint, *network.connect)),
            self.opts, "operator"))
        self._write_state()
        wait_ready(self.components, len(self._by_id), self.status, stopped,
                   self.progress.starting)
        from shoal.protocol import keys

        s, sim, tally = self._session, self.sim, self.tally
        self._subs = [s.declare_subscriber(keys.clock(sim), self._on_clock),
                      s.declare_subscriber(keys.events(sim), tally.on_world_events),
                      s.declare_subscriber(keys.router_events(sim), tally.on_router_events),
                      s.declare_subscriber(keys.metrics(sim), tally.on_metrics)]
        if self.lockstep and self.faults:
            self.command({"cmd": "pause"})
        deadline = time.monotonic() + 10.0
        while not self.command({"cmd": "start"}):
            if time.monotonic() > deadline or self.world.poll() is not None:
                raise StartupFailed(self.world, "the world did not take the go")
            time.sleep(0.05)
        self.wall_ticking = time.monotonic()

    def _write_state(self) -> None:
        self.state = RunState(
            sim=self.sim, launcher=os.getpid(), endpoint=self.endpoint, world=self.world.pid,
            agents={i: c.pid for c in self.components for i in c.ids if c.pid is not None},
            run_id=self.folder.name, folder=str(self.folder))
        write_run_state(self.state)

    def ctl(self, request: dict[str, Any]) -> dict[str, Any] | None:
        """The world's reply to a ``world/ctl`` request (None: no reply)."""
        return world_ctl(self._session, self.sim, request)

    def status(self) -> dict[str, Any] | None:
        reply = self.ctl({"cmd": "status"})
        return None if reply is None else reply.get("status")

    def command(self, request: dict[str, Any]) -> bool:
        reply = self.ctl(request)
        return bool(reply and reply.get("ok"))

    def lockstep_faults(self) -> None:
        """Pause, step to each fault's exact tick, kill, wait for the deaths, resume."""
        lockstep_faults(self)

    def watch(self) -> None:
        """Until the world exits or the launcher is signalled."""
        next_poll = 0.0
        while not self.stop_event.is_set():
            if self.world.poll() is not None:
                break
            while self.fault_log:
                self.progress.say(self.fault_log.pop(0))
            report_exits(self)
            now = time.monotonic()
            if now >= next_poll:
                next_poll = now + 0.25
                status = self.status()
                if status:
                    if self.lockstep and self.faults:
                        self.lockstep_faults()  # the world starts paused: step to each fault
                        continue
                    self.started = self.started or bool(status.get("started"))
                    status = self._fresh(status)
                    ending = self.total_ticks is not None and \
                        int(status.get("tick", 0)) >= self.total_ticks
                    if (status.get("running") and not ending) or not self.last_status:
                        self.last_status = status
                        self.progress.ticks(int(status.get("tick", 0)), self.total_ticks,
                                            status)
            self.stop_event.wait(0.05)
        self.wall_end = time.monotonic()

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
        net.undeclare_all(self._subs)
        if self._session is not None:
            try:
                self._session.close()
            except Exception:  # noqa: BLE001, S110
                pass
            self._session = None
        if self.state is not None:
            remove_run_state(self.state)

    def report(self) -> int:
        """The finish line and the summary; the exit status."""
        from shoal.launch.report import report

        return report(self)


def main(scenario_arg: str | None = None, opts: RunOptions | None = None) -> int:
    """Run a scenario (path or packaged name; None: the default) with its agents."""
    from shoal.preflight import check_scenario
    from shoal.scenarios import DEFAULT

    opts = (opts or RunOptions()).folder_options()
    scenario_arg = scenario_arg or DEFAULT
    try:
        check_options(opts)
        scenario = check_scenario(scenario_arg, seed=opts.seed, mode=opts.mode).scenario
        sim = net.check_sim_name(opts.sim or scenario.simulation.name)
        network = replace(opts.network or net.NetworkOptions(), sim=sim)
        network.check()
        folder = Path(opts.run_dir).resolve() if opts.run_dir else new_run_folder(sim, opts.runs)
        folder.mkdir(parents=True, exist_ok=True)
        if opts.agents is not None or opts.language is not None:
            scenario = scaled_scenario(scenario, opts, folder)
        rust.require(scenario)  # never compile at run time: fail now, naming the cargo command
        if opts.secure:
            opts = with_credentials(opts, network, sim, scenario)
    except (ShoalError, OSError) as exc:
        print(f"shoal run: {exc}", file=sys.stderr)
        return 2
    opts = replace(opts, network=lease_network(network, scenario.num_agents, folder, opts.secure))
    path = str(scenario.path) if scenario.path is not None else scenario_arg
    total = opts.ticks if opts.ticks is not None else scenario.simulation.total_ticks(
        scenario.clock.cycle)
    launcher = Launcher(scenario, path, sim, opts, total, folder)
    groups = plan(scenario, path, sim, opts, "tcp/127.0.0.1:0", launcher.log_dir)
    agents = sum(len(c.ids) for c in groups)
    launcher.progress.say(
        f"shoal run {scenario.label}: sim {sim}, {agents} agents in "
        f"{sum(1 for c in groups if c.role == 'agent')} processes"
        + "".join(f", {c.role}" for c in groups if c.role in OPTIONAL)
        + f"; run folder {folder}"
        + (f"; secured ({opts.security.auth}, {opts.security.folder})" if opts.security else ""))

    def on_signal() -> None:
        launcher.interrupted = True
        launcher.stop_event.set()

    previous = on_stop_signals(on_signal)
    try:
        try:
            launcher.start()
        except StartupFailed as exc:
            from shoal.launch.report import startup_failed

            return startup_failed(launcher, exc)
        launcher.watch()
        launcher.stop()
        return launcher.report()
    finally:
        launcher.progress.finish()
        stop_all(launcher.components, grace=0.5, term=1.0)  # nothing outlives the launcher
        launcher.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
