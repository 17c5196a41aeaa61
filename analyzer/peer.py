"""The analyzer's Zenoh peer: subscriptions, the one FIFO queue, the worker loop, the sinks.

Zenoh's callback threads only copy each payload into one FIFO queue (so the world, which
publishes with BLOCK, never waits on the analyzer); a single worker thread takes messages in
arrival order, computes the metrics of every state tick (:class:`AnalyzerCore`), publishes them
on ``metrics``, appends state, metrics and events to the run log and hands the tick to the rerun
:class:`~shoal.analyzer.viewer.Recorder`. The loop ends when the world's liveliness token
``world/alive`` is gone (:class:`shoal.bus.worldwatch.WorldWatch`) and the queue is quiet: after the
world's ``stop`` event that is within a fraction of a second; a killed or hung world takes a
lease at most. A ``stop`` event alone ends nothing (anyone can put one).

A refused ``eval/<id>`` is answered on ``error/<id>`` (SPEC §4.10, one per agent per tick), as
the world answers a refused act and the router a refused tx.
"""

from __future__ import annotations

import logging
import queue
import threading
import time as wallclock
from typing import Any

import zenoh

from shoal import protocol
from shoal.analyzer.context import LinkReport
from shoal.analyzer.core import AnalyzerCore, TickResult
from shoal.analyzer.runlog import RunLog
from shoal.analyzer.viewer import Recorder
from shoal.bus.net import undeclare_all
from shoal.bus.worldwatch import WorldWatch
from shoal.errors import ShoalError
from shoal.protocol import keys

log = logging.getLogger("shoal.analyzer")
ENCODING = "application/msgpack"
MAX_BACKLOG = 20000  # queued messages beyond which new ones are dropped (counted)
MAX_LINKS_PER_TICK = 1024  # link reports kept for the viewer until the next state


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
        self._answered: dict[int, int] = {}  # agent id -> tick of its last error/<id> answer
        self.declared: list[Any] = []
        self.metrics_pub: zenoh.Publisher | None = None
        self.new_links: list[LinkReport] = []
        self.first_tick: int | None = None
        self.watch: WorldWatch | None = None
        self.world_gone = False

    def declare(self) -> None:
        s, sim = self.session, self.sim
        if self.publish:
            self.metrics_pub = s.declare_publisher(
                keys.metrics(sim), encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.DROP)
            self.declared.append(self.metrics_pub)
        self.watch = WorldWatch(s, sim)  # before the state subscriber, which reports to it
        for kind, key in (("state", keys.state(sim)), ("events", keys.events(sim)),
                          ("eval", keys.eval_wildcard(sim)), ("links", keys.links(sim))):
            self.declared.append(s.declare_subscriber(key, self._on(kind)))
        self.declared.append(s.liveliness().declare_subscriber(
            keys.alive_wildcard(sim), self._on_token, history=True))

    def _on(self, kind: str):
        put = self.inbox.put
        monotonic = wallclock.monotonic
        watch = self.watch if kind == "state" else None

        def callback(sample: zenoh.Sample) -> None:
            if watch is not None:
                watch.heard()  # on arrival: how long the world was silent before an outage
            backlog = self.inbox.qsize()
            if backlog > MAX_BACKLOG and (kind == "state" or backlog > 2 * MAX_BACKLOG):
                self.dropped += 1  # states first; anything once the queue is twice as long
                return
            data = sample.payload.to_bytes()
            put((kind, (str(sample.key_expr), data) if kind == "eval" else data, monotonic()))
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
            self._eval(*data)
        elif kind == "links":
            report = core.links(data)
            if report is not None and len(self.new_links) < MAX_LINKS_PER_TICK:
                self.new_links.append(report)
        elif kind == "token":
            core.token(*data)

    def _eval(self, key: str, data: bytes) -> None:
        """Take an ``eval/<id>`` report; a refused one is answered on ``error/<id>``.

        As the world and the router answer the messages they refuse (SPEC §6): at most one
        answer per agent per tick, none when the key names no agent.
        """
        try:
            agent_id = keys.parse_id(key, "eval")
        except protocol.ProtocolError as exc:  # a key with no valid id: counted, nobody to answer
            self.core.refuse("eval", f"eval: {exc}")
            return
        reason = self.core.eval(data, agent_id)
        if reason is None or agent_id >= self.core.setup.n_agents:
            return  # accepted, or nobody to answer (SPEC §6: no error for an unknown id)
        tick = self.core.last_tick or 0
        if self._answered.get(agent_id) == tick:
            return
        self._answered[agent_id] = tick
        message = {"v": 1, "id": agent_id, "tick": tick, "key": key[:512],
                   "reason": reason[:1024]}
        try:
            self.session.put(keys.error(self.sim, agent_id), protocol.encode("error", message),
                             encoding=ENCODING, congestion_control=zenoh.CongestionControl.DROP)
        except Exception as exc:  # noqa: BLE001 - a diagnostic must not stop the analyzer
            log.warning("analyzer: could not answer a refused eval: %s", exc)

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
        next_look = 0.0
        left: int | None = None  # messages still to handle once the world is gone
        while not self.stop.is_set():
            now = wallclock.monotonic()
            if left is None and now >= next_look:  # also under a flood (never an empty queue)
                next_look = now + 0.1
                if self._world_left():
                    left = self.inbox.qsize()  # what the world sent before it left
            if left is not None:
                if left <= 0:
                    break
                left -= 1
            try:
                kind, data, wall = self.inbox.get(timeout=linger if self.world_stopped else 0.2)
            except queue.Empty:
                if self.runlog is not None:
                    self.runlog.maybe_flush()
                continue
            self.handle(kind, data, wall)

    def _world_left(self) -> bool:
        """The world's token is gone (a stop event first only skips the grace period).

        A world whose token was never seen (a stand-in speaking only the streams) ends the loop
        with its stop event, as before the token existed.
        """
        watch = self.watch
        if watch is None or not watch.seen:
            return self.world_stopped and self.inbox.empty()
        if self.world_stopped:
            watch.announce_stop()
        if watch.gone():
            self.world_gone = not self.world_stopped
            return True
        return False

    def close(self) -> None:
        self.stop.set()
        if self.watch is not None:
            self.watch.close()
        undeclare_all(self.declared)
        self.declared = []
        if self.runlog is not None:
            self.runlog.close()
        if self.recorder is not None:
            self.recorder.close()
