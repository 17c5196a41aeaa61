"""``shoal analyze`` and ``shoal view``: the analyzer as its own Zenoh peer.

Subscribes to ``world/state``, ``world/events``, ``eval/*``, ``router/links`` and the ``alive/*``
liveliness tokens. Zenoh's callback threads only copy the payload into one FIFO queue (so the
world, which publishes with BLOCK, never waits on the analyzer); a single worker thread takes
messages in arrival order, computes the metrics of every state tick (:class:`AnalyzerCore`),
publishes them on ``metrics``, appends state, metrics and events to the run log and hands the
tick to the rerun :class:`Recorder` (which drops scene frames rather than lag).

It stops on SIGINT/SIGTERM, or when the world's last events message (type ``stop``) has been
processed, closing the run log and the recording cleanly. ``shoal view`` is the same peer with
rerun on, no run log and nothing published (for a run already going).
"""

from __future__ import annotations

import argparse
import logging
import queue
import signal
import sys
import threading
import time as wallclock
from pathlib import Path
from typing import Any

import zenoh
from shoal.analyzer.context import LinkReport, Setup
from shoal.analyzer.core import AnalyzerCore, TickResult
from shoal.analyzer.runlog import RunLog, new_run_dir
from shoal.analyzer.viewer import Recorder, ViewerOptions
from shoal.protocol import keys

from shoal import net, protocol
from shoal.errors import ShoalError

log = logging.getLogger("shoal.analyzer")
ENCODING = "application/msgpack"
MAX_BACKLOG = 20000  # queued messages beyond which new states are dropped (counted)


class AnalyzerProcess:
    """Session-side declarations, the worker loop and the sinks of one analyzer."""

    def __init__(self, core: AnalyzerCore, session: zenoh.Session, *, publish: bool = True,
                 runlog: RunLog | None = None, recorder: Recorder | None = None) -> None:
        self.core = core
        self.session = session
        self.sim = core.setup.sim
        self.publish = publish
        self.runlog = runlog
        self.recorder = recorder
        self.inbox: queue.SimpleQueue[tuple[str, Any, float]] = queue.SimpleQueue()
        self.stop = threading.Event()
        self.world_stopped = False
        self.dropped = 0
        self.declared: list[Any] = []
        self.metrics_pub: zenoh.Publisher | None = None
        self.new_links: list[LinkReport] = []
        self.first_tick: int | None = None

    def declare(self) -> None:
        s, sim = self.session, self.sim
        if self.publish:
            self.metrics_pub = s.declare_publisher(
                keys.metrics(sim), encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.DROP)
            self.declared.append(self.metrics_pub)
        for kind, key in (("state", keys.state(sim)), ("events", keys.events(sim)),
                          ("eval", keys.eval_wildcard(sim)), ("links", keys.links(sim))):
            self.declared.append(s.declare_subscriber(key, self._on(kind)))
        self.declared.append(s.liveliness().declare_subscriber(
            keys.alive_wildcard(sim), self._on_token, history=True))

    def _on(self, kind: str):
        put = self.inbox.put
        monotonic = wallclock.monotonic

        def callback(sample: zenoh.Sample) -> None:
            if kind == "state" and self.inbox.qsize() > MAX_BACKLOG:
                self.dropped += 1
                return
            put((kind, sample.payload.to_bytes(), monotonic()))
        return callback

    def _on_token(self, sample: zenoh.Sample) -> None:
        try:
            agent_id = keys.parse_id(str(sample.key_expr), "alive")
        except Exception:  # noqa: BLE001 - a foreign token under alive/ is ignored
            return
        self.inbox.put(("token", (agent_id, sample.kind == zenoh.SampleKind.PUT),
                        wallclock.monotonic()))

    def fetch_terrain(self, timeout: float = 60.0) -> dict[str, Any] | None:
        """The world's terrain (query retried until it answers, ``stop`` or ``timeout``)."""
        deadline = wallclock.monotonic() + timeout
        while not self.stop.is_set() and wallclock.monotonic() < deadline:
            for reply in self.session.get(keys.terrain(self.sim), timeout=5.0):
                if reply.ok is not None:
                    try:
                        return protocol.decode("terrain", reply.ok.payload.to_bytes())
                    except ShoalError as exc:
                        log.warning("analyzer: bad terrain reply: %s", exc)
            self.stop.wait(0.25)
        return None

    def _terrain_thread(self) -> None:
        msg = self.fetch_terrain()
        if msg is not None and self.recorder is not None:
            try:
                self.recorder.set_terrain(msg)
            except Exception as exc:  # noqa: BLE001 - the viewer must not stop the analyzer
                log.warning("analyzer: could not log the terrain: %s", exc)

    def handle(self, kind: str, data: Any, wall: float) -> None:
        core = self.core
        if kind == "state":
            result = core.state(data, wall)
            if result is not None:
                self._tick(result)
        elif kind == "events":
            got = core.events(data)
            if got is not None:
                tick, time, events = got
                if self.runlog is not None:
                    self.runlog.append_events(tick, time, events)
                if any(e.get("type") == "stop" for e in events):
                    self.world_stopped = True
        elif kind == "eval":
            core.eval(data)
        elif kind == "links":
            report = core.links(data)
            if report is not None:
                self.new_links.append(report)
        elif kind == "token":
            core.token(*data)

    def _tick(self, result: TickResult) -> None:
        if self.first_tick is None:
            self.first_tick = result.frame.tick
        if self.metrics_pub is not None:
            self.metrics_pub.put(result.payload)
        if self.runlog is not None:
            self.runlog.append(result.frame, result.values)
        if self.recorder is not None:
            self.recorder.submit(result.frame, result.values, self.new_links)
        self.new_links = []

    def run(self, *, linger: float = 0.3) -> None:
        """Process messages until ``stop``, or until the world stopped and the queue is quiet."""
        if self.recorder is not None:
            threading.Thread(target=self._terrain_thread, name="terrain", daemon=True).start()
        while not self.stop.is_set():
            try:
                kind, data, wall = self.inbox.get(timeout=linger if self.world_stopped else 0.2)
            except queue.Empty:
                if self.world_stopped:
                    break
                if self.runlog is not None:
                    self.runlog.maybe_flush()
                continue
            self.handle(kind, data, wall)

    def close(self) -> None:
        self.stop.set()
        for entity in self.declared:
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001, S110 - shutting down anyway
                pass
        self.declared = []
        if self.runlog is not None:
            self.runlog.close()
        if self.recorder is not None:
            self.recorder.close()


def main(scenario_name: str | None, *, config: zenoh.Config, sim: str | None = None,
         run_dir: str | None = None, runs_root: str = "runs", log_run: bool = True,
         publish: bool = True, viewer: ViewerOptions | None = None, quiet: bool = False,
         name: str = "analyzer") -> int:
    """Run until SIGINT/SIGTERM or the world's stop; returns the exit code."""
    from shoal.scenarios import load

    try:
        scenario = load(scenario_name)
        sim = net.check_sim_name(sim or scenario.name)
        setup = Setup.from_scenario(scenario, sim=sim)
        core = AnalyzerCore(setup)
    except ShoalError as exc:
        print(f"shoal {name}: {exc}", file=sys.stderr)
        return 2
    runlog = None
    if log_run:
        folder = Path(run_dir) if run_dir else new_run_dir(sim, runs_root)
        runlog = RunLog(folder, scenario_path=scenario.path, meta={
            "sim": sim, "scenario": str(scenario.path) if scenario.path else scenario.label,
            "agents": setup.n_agents, "agent_kinds": list(setup.agent_kinds),
            "cycle": setup.cycle, "mode": setup.mode})
    recorder = None
    if viewer is not None and viewer.enabled:
        families = list(dict.fromkeys(m.prefix or m.name for m in core.metrics))
        recorder = Recorder(setup, viewer, families=families)
        recorder.start()
    session = net.open_session(config)
    process = AnalyzerProcess(core, session, publish=publish, runlog=runlog, recorder=recorder)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: process.stop.set())
    try:
        process.declare()
        if not quiet:
            where = f", run log {runlog.folder}" if runlog is not None else ""
            web = f", web viewer {recorder.web_url}" if recorder and recorder.web_url else ""
            print(f"{name} {sim}: ready, {len(core.metrics)} metrics{where}{web}", flush=True)
        process.run()
    finally:
        process.close()
        session.close()
        if not quiet:
            print(f"{name} {sim}: stopped after {core.ticks} ticks, {core.rejected} rejected "
                  f"messages, {process.dropped} dropped states", flush=True)
    return 0


def _add_viewer_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("rerun")
    g.add_argument("--rerun", action="store_true",
                   help="stream to a native rerun viewer (started here)")
    g.add_argument("--viewer-url", metavar="URL", default=None,
                   help="stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    g.add_argument("--save", metavar="FILE.rrd", default=None, help="record to an .rrd file")
    g.add_argument("--web", action="store_true",
                   help="serve the web viewer (gRPC + web server, no browser opened)")
    g.add_argument("--grpc-port", type=int, default=9876, metavar="PORT")
    g.add_argument("--web-port", type=int, default=9090, metavar="PORT")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal analyze`` (alias ``analyzer``) and ``shoal view``."""
    p = subparsers.add_parser(
        "analyze", aliases=["analyzer"], help="compute live metrics, log the run, show rerun",
        description="Subscribe to a running simulation, compute the scenario's [metrics] every "
                    "tick, publish them on shoal/<sim>/metrics and append state and metrics to "
                    "a run log (runs/<sim>-<time>/). See docs/analyzer.md.")
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario file or packaged name (default: explorer_supporters)")
    p.add_argument("--run-dir", metavar="DIR", default=None,
                   help="write the run log into DIR (default: runs/<sim>-<UTC time>/)")
    p.add_argument("--runs", metavar="ROOT", default="runs",
                   help="folder for new run folders (default: runs)")
    p.add_argument("--no-log", action="store_true", help="keep no run log")
    p.add_argument("--seed", type=int, default=None,
                   help="accepted for symmetry with the world (the analyzer draws no numbers)")
    p.add_argument("--quiet", action="store_true", help="no start/stop lines on stdout")
    _add_viewer_flags(p)
    net.add_arguments(p)
    p.set_defaults(func=_run_analyze)

    v = subparsers.add_parser(
        "view", help="show a running simulation in rerun",
        description="Subscribe to a running simulation and stream it to rerun (the native "
                    "viewer by default; --save, --web or --viewer-url instead). Publishes "
                    "nothing and keeps no run log.")
    v.add_argument("scenario", nargs="?", default=None,
                   help="scenario file or packaged name (default: explorer_supporters)")
    v.add_argument("--quiet", action="store_true", help="no start/stop lines on stdout")
    _add_viewer_flags(v)
    net.add_arguments(v)
    v.set_defaults(func=_run_view)
    return p


def _viewer_options(args: argparse.Namespace, *, default_spawn: bool) -> ViewerOptions:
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
    return main(args.scenario, config=config, sim=args.sim, run_dir=args.run_dir,
                runs_root=args.runs, log_run=not args.no_log,
                viewer=_viewer_options(args, default_spawn=False), quiet=args.quiet)


def _run_view(args: argparse.Namespace) -> int:
    config = _config(args, "view")
    if config is None:
        return 2
    return main(args.scenario, config=config, sim=args.sim, log_run=False, publish=False,
                viewer=_viewer_options(args, default_spawn=True), quiet=args.quiet, name="view")
