"""rerun output: the world in 3-D beside time series of every metric, on ``tick`` and ``sim_time``.

What is logged (entity paths):

- ``world/terrain``: static :class:`rerun.Mesh3D` of the seabed, vertex colours by depth;
- ``world/agents/<id>``: one point per agent (kind colour, grey when dead, radius from its kind)
  with an arrow along its heading, or with more than ``max_agent_entities`` agents one batch
  entity ``world/agents/all``;
- ``world/signal``: line strips from the emitting Explorer to every listener within range and
  line of sight; ``world/links``: the router's links delivered at that tick;
- ``world/droplets`` (points) and ``world/slick`` (points at the surface, darker = thicker), at
  most ten times per simulated second;
- ``metrics/<name with dots as slashes>``: :class:`rerun.Scalars`, every tick.

A :class:`Recorder` never blocks the analyzer: :meth:`Recorder.submit` appends to a queue and a
thread sends everything queued as columns (``send_columns``) every ``flush_every`` seconds.
When more than ``scene_budget`` ticks are waiting and a live viewer is attached, the 3-D scene
logs every k-th of them (the metrics are always complete; a file alone gets every frame).
Sinks: ``save`` (an ``.rrd`` file), ``spawn`` (a native viewer), ``connect`` (a running viewer's
gRPC URL) and ``web`` (a gRPC server plus the web viewer, ``open_browser=False``), any
combination.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from shoal.analyzer import scene
from shoal.analyzer.context import LinkReport, Setup
from shoal.analyzer.frame import Frame

log = logging.getLogger("shoal.analyzer.viewer")


@dataclass(frozen=True)
class ViewerOptions:
    """Where the recording goes and how much of the scene is drawn."""

    save: str | None = None
    spawn: bool = False
    connect: str | None = None
    web: bool = False
    grpc_port: int = 9876
    web_port: int = 9090
    max_agent_entities: int = 256
    flush_every: float = 0.2
    scene_budget: int = 100

    @property
    def live(self) -> bool:
        """Whether someone may be watching now (a viewer sink, not just a file)."""
        return bool(self.spawn or self.connect or self.web)

    @property
    def enabled(self) -> bool:
        return bool(self.save or self.spawn or self.connect or self.web)


def blueprint(families: Sequence[str]) -> rrb.Blueprint:
    """The 3-D view (``world``) beside one time-series view per metric family."""
    plots = [rrb.TimeSeriesView(origin=f"/metrics/{f}", name=f) for f in families]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="swarm"),
            rrb.Vertical(*plots) if plots else rrb.TimeSeriesView(origin="/metrics"),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def metric_path(name: str) -> str:
    """``range_ratio.mean`` -> ``metrics/range_ratio/mean``."""
    return "metrics/" + "/".join(p for p in name.split(".") if p)


@dataclass
class _Tick:
    frame: Frame
    values: dict[str, float | None]
    links: list[LinkReport]


class Recorder:
    """One rerun recording of a run, fed tick by tick from the analyzer."""

    def __init__(self, setup: Setup, options: ViewerOptions, *, families: Sequence[str] = (),
                 recording_id: str | None = None) -> None:
        self.setup = setup
        self.options = options
        self.rec = rr.RecordingStream("shoal", recording_id=recording_id or setup.sim)
        self.blueprint = blueprint(families)
        self.queue: deque[_Tick] = deque()
        self.terrain_msg: dict[str, Any] | None = None
        self.terrain: Any = None
        self.logged_ticks = 0
        self.scene_ticks = 0
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.stop = threading.Event()
        self.thread: threading.Thread | None = None
        self.web_url: str | None = None
        self.viewer_process: Any = None
        self.grpc_url: str | None = None
        kinds = setup.kinds
        self.radius = {k: float(kinds.get(k, {}).get("radius", 0.4)) for k in kinds}
        listeners = [("signal" in tuple(kinds.get(k, {}).get("sensors", ())))
                     for k in setup.agent_kinds]
        self.listeners = np.array(listeners, dtype=bool)
        signal = setup.sensors.get("signal", {}) if setup.sensors else {}
        self.signal_range = float(signal.get("max_range", 1000.0))
        self.heavy_every = max(1, round(0.1 / setup.cycle)) if setup.cycle > 0 else 1
        self.last_heavy: int | None = None
        self.last_scene_tick: int | None = None

    # set-up --------------------------------------------------------------------------------
    def start(self) -> None:
        """Open the sinks and start the sending thread."""
        self.open_sinks()
        self.start_thread()

    def start_thread(self) -> None:
        self.thread = threading.Thread(target=self._run, name="rerun", daemon=True)
        self.thread.start()

    def open_sinks(self) -> None:
        o = self.options
        sinks: list[Any] = []
        if o.save:
            sinks.append(rr.FileSink(o.save))
        if o.web:
            server = rr.GrpcServerSink(port=o.grpc_port)
            sinks.append(server)
            self.grpc_url = server.uri
        if o.spawn:
            from shoal.analyzer.native_viewer import spawn_viewer

            port = o.grpc_port + (1 if o.web else 0)  # --web already serves on grpc_port
            self.viewer_process = spawn_viewer(port)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        if o.connect:
            sinks.append(rr.GrpcSink(o.connect))
        self.rec.set_sinks(*sinks, default_blueprint=self.blueprint)
        if o.web and self.grpc_url:
            rr.serve_web_viewer(web_port=o.web_port, open_browser=False, connect_to=self.grpc_url)
            local = self.grpc_url.replace("0.0.0.0", "localhost")
            self.web_url = f"http://localhost:{o.web_port}/?url={quote(local, safe=':/')}"

    def set_terrain(self, msg: dict[str, Any]) -> None:
        """Log the seabed (a decoded ``world/terrain`` reply) as a static coloured mesh."""
        vertices, triangles, colors = scene.terrain_mesh(msg)
        from shoal.world.terrain import Terrain

        heights = np.frombuffer(msg["heights"], "<f8").reshape(int(msg["ny"]), int(msg["nx"]))
        self.terrain = Terrain(heights, tuple(msg["origin"]), tuple(msg["spacing"]))
        self.rec.log("world/terrain", rr.Mesh3D(vertex_positions=vertices,
                                                triangle_indices=triangles,
                                                vertex_colors=colors), static=True)

    # feeding -------------------------------------------------------------------------------
    def submit(self, frame: Frame, values: dict[str, float | None],
               links: list[LinkReport]) -> None:
        """Queue one tick (never blocks on rerun)."""
        self.queue.append(_Tick(frame, values, links))

    def _run(self) -> None:
        while not self.stop.wait(self.options.flush_every):
            self.drain()
        self.drain()

    def drain(self) -> None:
        """Send everything queued so far (called by the thread; safe to call at close)."""
        with self.lock:
            batch: list[_Tick] = []
            while self.queue:
                batch.append(self.queue.popleft())
            if batch:
                try:
                    self._send(batch)
                except Exception as exc:  # noqa: BLE001 - the viewer must not stop the analyzer
                    log.warning("rerun: could not log %d ticks: %s", len(batch), exc)

    def close(self) -> None:
        """Send what is left, flush the sinks."""
        self.stop.set()
        if self.thread is not None:
            self.thread.join(timeout=30.0)
        self.drain()
        self.rec.flush()
        self.rec.disconnect()

    # sending -------------------------------------------------------------------------------
    def _indexes(self, frames: Sequence[Frame]) -> list[rr.TimeColumn]:
        ticks = np.fromiter((f.tick for f in frames), dtype=np.int64, count=len(frames))
        times = np.fromiter((f.time for f in frames), dtype=np.float64, count=len(frames))
        return [rr.TimeColumn("tick", sequence=ticks), rr.TimeColumn("sim_time", duration=times)]

    def _send(self, batch: list[_Tick]) -> None:
        self._send_metrics(batch)
        stride = 1
        if self.options.live:  # a file alone has no one waiting: keep every frame
            stride = max(1, math.ceil(len(batch) / self.options.scene_budget))
        shown = batch[::stride]
        if stride > 1 and shown[-1] is not batch[-1]:
            shown.append(batch[-1])
        links: list[LinkReport] = [r for t in batch for r in t.links]
        self._send_scene(shown, links)
        self.logged_ticks += len(batch)
        self.scene_ticks += len(shown)

    def _send_metrics(self, batch: list[_Tick]) -> None:
        names: dict[str, None] = {}
        for t in batch:
            names.update(dict.fromkeys(t.values))
        for name in names:
            rows = [(t.frame, t.values.get(name)) for t in batch]
            rows = [(f, v) for f, v in rows if v is not None and math.isfinite(v)]
            if not rows:
                continue
            values = np.array([v for _, v in rows], dtype=np.float64)
            self.rec.send_columns(metric_path(name), indexes=self._indexes([f for f, _ in rows]),
                                  columns=rr.Scalars.columns(scalars=values))

    def _send_scene(self, shown: list[_Tick], links: list[LinkReport]) -> None:
        frames = [t.frame for t in shown]
        index = self._indexes(frames)
        n = frames[-1].n
        pos = np.stack([f.pos for f in frames])  # (T, N, 3)
        colors = np.stack([scene.agent_colors(f) for f in frames])  # (T, N, 3)
        kinds = frames[-1].kinds
        radii = np.array([self.radius.get(kinds[k] if k < len(kinds) else "", 0.4)
                          for k in frames[-1].kind.tolist()])
        if n <= self.options.max_agent_entities:
            heading = np.stack([f.heading for f in frames])  # (T, N)
            ahead = np.stack([np.cos(heading), np.sin(heading), np.zeros_like(heading)], -1)
            for i in range(n):  # a point and a heading arrow of 4 radii, one entity per agent
                self.rec.send_columns(
                    f"world/agents/{i}", indexes=index,
                    columns=[*rr.Points3D.columns(positions=pos[:, i], colors=colors[:, i],
                                                  radii=np.full(len(frames), radii[i])),
                             *rr.Arrows3D.columns(origins=pos[:, i],
                                                  vectors=ahead[:, i] * (4 * radii[i]),
                                                  colors=colors[:, i],
                                                  radii=np.full(len(frames), 0.05))])
        else:
            self.rec.send_columns(
                "world/agents/all", indexes=index,
                columns=rr.Points3D.columns(positions=pos.reshape(-1, 3),
                                            colors=colors.reshape(-1, 3),
                                            radii=np.tile(radii, len(frames)))
                .partition(np.full(len(frames), n)))
        self._send_strips("world/signal", index, [
            scene.signal_segments(f, self.listeners, self.signal_range, self.terrain)
            for f in frames], color=(255, 220, 60))
        by_tick: list[np.ndarray] = []
        previous = self.last_scene_tick
        for f in frames:  # a shown frame stands for the links since the previous shown one
            reports = [r for r in links if (previous is None or r.tick > previous)
                       and r.tick <= f.tick]
            previous = f.tick
            if reports:
                src = np.concatenate([r.src[r.delivered] for r in reports])
                dst = np.concatenate([r.dst[r.delivered] for r in reports])
                by_tick.append(scene.link_segments(f, src, dst))
            else:
                by_tick.append(np.zeros((0, 2, 3)))
        self.last_scene_tick = previous
        self._send_strips("world/links", index, by_tick, color=(120, 255, 140))
        self._send_heavy(frames)

    def _send_strips(self, path: str, index: list[rr.TimeColumn], per_tick: list[np.ndarray],
                     color: tuple[int, int, int]) -> None:
        lengths = np.array([s.shape[0] for s in per_tick], dtype=np.int64)
        strips = np.concatenate(per_tick) if lengths.sum() else np.zeros((0, 2, 3))
        cols = np.tile(np.array(color, dtype=np.uint8), (strips.shape[0], 1))
        self.rec.send_columns(path, indexes=index, columns=rr.LineStrips3D.columns(
            strips=list(strips), colors=cols, radii=np.full(strips.shape[0], 0.05))
            .partition(lengths))

    def _send_heavy(self, frames: list[Frame]) -> None:
        chosen = []
        for f in frames:
            if self.last_heavy is None or f.tick - self.last_heavy >= self.heavy_every:
                chosen.append(f)
                self.last_heavy = f.tick
        chosen = [f for f in chosen if f.droplets.shape[0] or f.slick.shape[0]]
        if not chosen:
            return
        index = self._indexes(chosen)
        drops = [f.droplets for f in chosen]
        self.rec.send_columns("world/droplets", indexes=index, columns=rr.Points3D.columns(
            positions=np.concatenate(drops), colors=np.tile(np.array([30, 20, 10], np.uint8),
                                                            (sum(len(d) for d in drops), 1)),
            radii=np.full(sum(len(d) for d in drops), 0.15))
            .partition([len(d) for d in drops]))
        slicks = [f.slick for f in chosen]
        xyz = [np.column_stack([s[:, 0], s[:, 1], np.zeros(len(s))]) for s in slicks]
        self.rec.send_columns("world/slick", indexes=index, columns=rr.Points3D.columns(
            positions=np.concatenate(xyz),
            colors=np.concatenate([scene.slick_colors(s[:, 2]) for s in slicks]),
            radii=np.full(sum(len(s) for s in slicks), 0.3))
            .partition([len(s) for s in slicks]))
