"""The analyzer without networking: bus messages in, one metrics message per state tick out.

:class:`AnalyzerCore` is fed raw payloads in arrival order (``world/state``, ``world/events``,
``eval/<id>``, ``router/links``, liveliness changes). Each state message yields a
:class:`TickResult` (the frame, the metric values and the encoded ``metrics`` message); the
sinks (run log, rerun) take it from there. Malformed input is counted and skipped, never fatal.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from shoal.analyzer.context import Context, LinkReport, Setup
from shoal.analyzer.frame import Frame, decode_state
from shoal.analyzer.metrics import Metric, Values, compute, load_metrics

from shoal import protocol
from shoal.errors import ProtocolError

log = logging.getLogger("shoal.analyzer")


@dataclass
class TickResult:
    """What one ``world/state`` tick produced."""

    frame: Frame
    values: Values
    payload: bytes
    events: list[dict[str, Any]]


def metrics_message(tick: int, time: float, values: Values) -> dict[str, Any]:
    """The ``metrics`` payload (SPEC §4.14); non-finite values become ``None`` (nil)."""
    clean = {k: (float(v) if v is not None and np.isfinite(v) else None)
             for k, v in values.items()}
    return {"v": 1, "tick": int(tick), "time": float(time), "values": clean}


class AnalyzerCore:
    """Context, metrics and the bookkeeping of one analyzer (one thread calls it)."""

    def __init__(self, setup: Setup, metrics: list[Metric] | None = None) -> None:
        self.setup = setup
        self.ctx = Context(setup.n_agents)
        where = f"{setup.label}: metrics" if setup.label else "metrics"
        self.metrics = load_metrics(setup, where=where) if metrics is None else metrics
        self.rejected = 0
        self.ticks = 0
        self.last_tick: int | None = None

    def _reject(self, kind: str, exc: Exception) -> None:
        self.rejected += 1
        if self.rejected <= 10 or self.rejected % 1000 == 0:
            log.warning("analyzer: skipped a %s message (%d so far): %s", kind, self.rejected, exc)

    def state(self, data: bytes, wall: float = 0.0) -> TickResult | None:
        """One ``world/state`` message -> the tick's result (None if malformed or a repeat)."""
        try:
            frame = decode_state(data, wall)
        except ProtocolError as exc:
            self._reject("state", exc)
            return None
        if self.last_tick is not None and frame.tick <= self.last_tick:
            return None  # a duplicate or an older tick (e.g. a restarted world is a new run)
        self.last_tick = frame.tick
        values = compute(self.metrics, frame, self.ctx)
        payload = protocol.encode("metrics", metrics_message(frame.tick, frame.time, values))
        self.ticks += 1
        return TickResult(frame, values, payload, [])

    def events(self, data: bytes) -> tuple[int, float, list[dict[str, Any]]] | None:
        try:
            msg = protocol.decode("events", data)
        except ProtocolError as exc:
            self._reject("events", exc)
            return None
        events = [e for e in msg["events"] if isinstance(e, dict)]
        self.ctx.add_events(int(msg["tick"]), events)
        return int(msg["tick"]), float(msg["time"]), events

    def eval(self, data: bytes, key_id: int | None = None) -> str | None:
        """Take one ``eval/<id>`` report; the reason it was refused, or None.

        ``key_id`` is the id of the key it came on, which the message's ``id`` must equal.
        """
        try:
            msg = protocol.decode("eval", data)
            if key_id is not None and msg["id"] != key_id:
                raise ProtocolError(f"eval.id: {msg['id']} does not match the key's id {key_id}")
        except ProtocolError as exc:
            self._reject("eval", exc)
            return str(exc)
        tick = int(msg["tick"])
        self.ctx.add_eval(int(msg["id"]), tick, tick * self.setup.cycle, msg["params"])
        return None

    def links(self, data: bytes) -> LinkReport | None:
        try:
            msg = protocol.decode("links", data)
        except ProtocolError as exc:
            self._reject("links", exc)
            return None
        report = LinkReport(
            tick=int(msg["tick"]), time=float(msg["time"]),
            src=np.frombuffer(msg["src"], "<i4"), dst=np.frombuffer(msg["dst"], "<i4"),
            delivered=np.frombuffer(msg["delivered"], "u1").view(np.bool_))
        self.ctx.add_links(report)
        return report

    def token(self, agent_id: int, present: bool) -> None:
        self.ctx.set_token(agent_id, present)
