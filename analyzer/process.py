"""``shoal analyze`` and ``shoal view``: the analyzer as its own Zenoh peer.

Subscribes to ``world/state``, ``world/events``, ``eval/*``, ``router/links`` and the ``alive/*``
liveliness tokens. Zenoh's callback threads only copy the payload into one FIFO queue (so the
world, which publishes with BLOCK, never waits on the analyzer); a single worker thread takes
messages in arrival order, computes the metrics of every state tick (:class:`AnalyzerCore`),
publishes them on ``metrics``, appends state, metrics and events to the run log and hands the
tick to the rerun :class:`Recorder` (which drops scene frames rather than lag).

It stops on SIGINT/SIGTERM, or when the world's last events message (type ``stop``) has been
processed, closing the run log and the recording cleanly. ``shoal view`` is the same peer with
rerun on, no run log and nothing published (for a run already going). The peer itself is
:mod:`.peer`; this module imports it (and pyarrow, rerun) only when a command runs, so that
building the ``shoal`` parser stays cheap for every other command.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shoal import protocol
from shoal.argtypes import PORT, add_scenario_arguments
from shoal.bus import flags, net
from shoal.errors import ShoalError
from shoal.protocol import keys
from shoal.signals import on_stop_signals

READY_TIMEOUT = 30.0
"""Wall seconds the analyzer waits for the world to answer before it says it is ready anyway
(``shoal view`` may start before the world)."""

if TYPE_CHECKING:
    import zenoh

    from shoal.analyzer.viewer import ViewerOptions


def main(scenario_name: str | None, *, config: zenoh.Config, sim: str | None = None,
         run_dir: str | None = None, runs_root: str = "runs", log_run: bool = True,
         publish: bool = True, viewer: ViewerOptions | None = None, quiet: bool = False,
         name: str = "analyzer") -> int:
    """Run until SIGINT/SIGTERM or the world's stop; returns the exit code."""
    from shoal.analyzer.context import Setup
    from shoal.analyzer.core import AnalyzerCore
    from shoal.analyzer.peer import AnalyzerProcess
    from shoal.analyzer.viewer import Recorder
    from shoal.scenarios import load

    try:
        scenario = load(scenario_name)
        sim = net.check_sim_name(sim or scenario.name)
        setup = Setup.from_scenario(scenario, sim=sim)
        core = AnalyzerCore(setup)
        from shoal.analyzer.kernels import warm_up

        warm_up()  # compiled before "ready" (a cold numba cache takes seconds)
    except ShoalError as exc:
        print(f"shoal {name}: {exc}", file=sys.stderr)
        return 2
    runlog = recorder = None
    try:
        if log_run:
            runlog = _run_log(scenario, setup, sim, run_dir, runs_root)
        if viewer is not None and viewer.enabled:
            families = list(dict.fromkeys(m.prefix or m.name for m in core.metrics))
            recorder = Recorder(setup, viewer, families=families)
            recorder.start()
    except (OSError, ShoalError, RuntimeError) as exc:
        what = "--run-dir" if recorder is None and runlog is None and log_run else "rerun"
        print(f"shoal {name}: {what}: {exc}", file=sys.stderr)
        if runlog is not None:
            runlog.close()
        return 2
    session = net.open_session(config)
    process = AnalyzerProcess(core, session, publish=publish, runlog=runlog, recorder=recorder)
    on_stop_signals(process.stop.set)
    try:
        process.declare()
        # "ready" means the world routes to us: a lockstep world does not wait for the analyzer
        status = protocol.encode("ctl_request", {"v": 1, "cmd": "status"})
        net.wait_until_reachable(session, keys.ctl(sim), READY_TIMEOUT, process.stop, status)
        if not quiet:
            where = f", run log {runlog.folder}" if runlog is not None else ""
            web = f", web viewer {recorder.web_url}" if recorder and recorder.web_url else ""
            print(f"{name} {sim}: ready, {len(core.metrics)} metrics{where}{web}", flush=True)
        process.run()
    finally:
        process.close()
        session.close()
        if not quiet:
            kinds = ", ".join(f"{kind} {count}" for kind, count in sorted(core.bad.items()))
            print(f"{name} {sim}: stopped after {core.ticks} ticks, {core.rejected} rejected "
                  f"messages{f' ({kinds})' if kinds else ''}, {process.dropped} dropped states",
                  flush=True)
    return 0


def _run_log(scenario: Any, setup: Any, sim: str, run_dir: str | None, runs_root: str) -> Any:
    """The run's log: in ``run_dir``, else a new folder under ``runs_root`` (OSError if not)."""
    from shoal.analyzer.runlog import RunLog, new_run_dir

    folder = Path(run_dir) if run_dir else new_run_dir(sim, runs_root)
    return RunLog(folder, scenario_path=scenario.path, meta={
        "sim": sim, "scenario": str(scenario.path) if scenario.path else scenario.label,
        "agents": setup.n_agents, "agent_kinds": list(setup.agent_kinds),
        "cycle": setup.cycle, "mode": setup.mode, **sensor_meta(scenario)})


def sensor_meta(scenario: Any) -> dict[str, Any]:
    """What the run log's ``run.json`` records of the sensors.

    Each kind's suite, and every carried sensor's ``"module:attr"`` (a scenario's own, named
    by ``use``, included), read from the scenario's tables without importing its own modules.
    """
    from shoal.world.sensors.registry import uses

    suites = {name: list(table.get("sensors", ())) for name, table in scenario.kinds.items()}
    carried = {s for suite in suites.values() for s in suite}
    return {"kind_sensors": suites, "sensors": uses(scenario.sensors, carried)}


def _add_viewer_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("rerun")
    g.add_argument("--rerun", action="store_true",
                   help="stream to a native rerun viewer (started here)")
    g.add_argument("--viewer-url", metavar="URL", default=None,
                   help="stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    g.add_argument("--save", metavar="FILE.rrd", default=None, help="record to an .rrd file")
    g.add_argument("--web", action="store_true",
                   help="serve the web viewer (gRPC + web server, no browser opened)")
    g.add_argument("--grpc-port", type=PORT, default=9876, metavar="PORT")
    g.add_argument("--web-port", type=PORT, default=9090, metavar="PORT")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal analyze`` (alias ``analyzer``) and ``shoal view``."""
    p = subparsers.add_parser(
        "analyze", aliases=["analyzer"], help="compute live metrics, log the run, show rerun",
        description="Subscribe to a running simulation, compute the scenario's [metrics] every "
                    "tick, publish them on shoal/<sim>/metrics and append state and metrics to "
                    "a run log (runs/<sim>-<time>/). See docs/analyzer.md.")
    add_scenario_arguments(
        p, seed="accepted for symmetry with the world (the analyzer draws no numbers)")
    p.add_argument("--run-dir", metavar="DIR", default=None,
                   help="write the run log into DIR (default: runs/<sim>-<UTC time>/)")
    p.add_argument("--runs", metavar="ROOT", default="runs",
                   help="folder for new run folders (default: runs)")
    p.add_argument("--no-log", action="store_true", help="keep no run log")
    p.add_argument("--quiet", action="store_true", help="no start/stop lines on stdout")
    _add_viewer_flags(p)
    flags.add_network_arguments(p)
    p.set_defaults(func=_run_analyze)

    v = subparsers.add_parser(
        "view", help="show a running simulation in rerun",
        description="Subscribe to a running simulation and stream it to rerun (the native "
                    "viewer by default; --save, --web or --viewer-url instead). Publishes "
                    "nothing and keeps no run log.")
    add_scenario_arguments(v)
    v.add_argument("--quiet", action="store_true", help="no start/stop lines on stdout")
    _add_viewer_flags(v)
    flags.add_network_arguments(v)
    v.set_defaults(func=_run_view)
    return p


def _viewer_options(args: argparse.Namespace, *, default_spawn: bool) -> ViewerOptions:
    from shoal.analyzer.viewer import ViewerOptions

    spawn = args.rerun or (default_spawn and not (args.save or args.web or args.viewer_url))
    return ViewerOptions(save=args.save, spawn=spawn, connect=args.viewer_url, web=args.web,
                         grpc_port=args.grpc_port, web_port=args.web_port)


def _config(args: argparse.Namespace, name: str) -> zenoh.Config | None:
    from shoal.scenarios import load

    try:
        if args.sim is None:
            args.sim = load(args.scenario).name
        return net.config_from_args(args)
    except ShoalError as exc:
        print(f"shoal {name}: {exc}", file=sys.stderr)
        return None


def _run_analyze(args: argparse.Namespace) -> int:
    config = _config(args, "analyze")
    if config is None:
        return 2
    code = main(args.scenario, config=config, sim=args.sim, run_dir=args.run_dir,
                runs_root=args.runs, log_run=not args.no_log,
                viewer=_viewer_options(args, default_spawn=False), quiet=args.quiet)
    from shoal.bus.worldwatch import exit_at_once

    exit_at_once(code)  # run log and recording are closed: skip the interpreter teardown
    return code


def _run_view(args: argparse.Namespace) -> int:
    config = _config(args, "view")
    if config is None:
        return 2
    return main(args.scenario, config=config, sim=args.sim, log_run=False, publish=False,
                viewer=_viewer_options(args, default_spawn=True), quiet=args.quiet, name="view")
