"""The analyzer without networking: bus messages in, one metrics message per state tick out.

:class:`AnalyzerCore` is fed raw payloads in arrival order (``world/state``, ``world/events``,
``eval/<id>``, ``router/links``, liveliness changes). Each state message yields a
:class:`TickResult` (the frame, the metric values and the encoded ``metrics`` message); the
sinks (run log, rerun) take it from there.

Every message is checked before the analyzer believes it (protocol/SPEC.md §6): the schema,
then what only a reader with the scenario knows: a state carries the scenario's agent count and
finite floats (:func:`shoal.protocol.check_state`; a state with ``n`` = 200000 once crashed a
metric, NaN positions reached the run log), and its tick follows the last one by at most
:data:`TICK_STEP` (:class:`~shoal.protocol.ticks.TickFollower`; a forged tick 2^62 once froze the
analyzer). Events, evals and links must name agents of the scenario and carry a tick near the
states'. A bad message is counted (:attr:`AnalyzerCore.rejected`, per kind in
:attr:`AnalyzerCore.bad`), logged for the first few, and changes nothing; :meth:`eval` returns
the reason so that the process can answer on ``error/<id>`` as the world does.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from shoal import protocol
from shoal.analyzer.context import Context, LinkReport, Setup
from shoal.analyzer.frame import Frame, frame_from_message
from shoal.analyzer.metrics import Metric, Values, compute, load_metrics
from shoal.errors import ProtocolError
from shoal.protocol.ticks import TickFollower

log = logging.getLogger("shoal.analyzer")
TICK_STEP = 100_000
"""The largest tick step one state may take: more than any backlog the analyzer drops, far less
than a forged 2^62 (a longer real jump needs a run of states, see TickFollower)."""


@dataclass
class TickResult:
    """What one ``world/state`` tick produced."""

    frame: Frame
    values: Values
    payload: bytes
    events: list[dict[str, Any]]


class AnalyzerCore:
    """Context, metrics and the bookkeeping of one analyzer (one thread calls it)."""

    def __init__(self, setup: Setup, metrics: list[Metric] | None = None) -> None:
        self.setup = setup
        self.ctx = Context(setup.n_agents)
        where = f"{setup.label}: metrics" if setup.label else "metrics"
        self.metrics = load_metrics(setup, where=where) if metrics is None else metrics
        self.rejected = 0
        self.bad: dict[str, int] = {}
        self.ticks = 0
        self.follower = TickFollower(TICK_STEP)

    @property
    def last_tick(self) -> int | None:
        return self.follower.tick

    def _reject(self, kind: str, exc: Exception | str) -> str:
        self.rejected += 1
        self.bad[kind] = self.bad.get(kind, 0) + 1
        if self.rejected <= 10 or self.rejected % 1000 == 0:
            log.warning("analyzer: skipped a %s message (%d so far): %s", kind, self.rejected, exc)
        return str(exc)

    def refuse(self, kind: str, reason: str) -> str:
        """Count a message refused before its payload is read (its key names no agent)."""
        return self._reject(kind, reason)

    def _check_tick(self, kind: str, tick: int) -> None:
        """A message's tick must be near the states' (the world's clock as the analyzer sees it).

        Near, both ways: an agent's eval and the world's events of tick t often come before
        the analyzer has taken the state of t (they arrive on other Zenoh threads, and a busy
        analyzer's queue lags the world by tens of ticks), so only a tick beyond any backlog
        (a forged 2^62) is refused.
        """
        known = self.follower.tick
        if known is not None and not known - TICK_STEP <= tick <= known + TICK_STEP:
            raise ProtocolError(f"{kind}.tick: {tick} is not near the world's tick {known}")

    def _check_id(self, path: str, agent_id: Any) -> None:
        n = self.setup.n_agents
        if type(agent_id) is not int or not 0 <= agent_id < n:
            raise ProtocolError(f"{path}: {agent_id!r:.40} is not an agent id (0..{n - 1})")

    def state(self, data: bytes, wall: float = 0.0) -> TickResult | None:
        """One ``world/state`` message -> the tick's result (None if malformed or a repeat)."""
        try:
            msg = protocol.decode("state", data)
            protocol.check_state(msg, self.setup.n_agents)
            if msg["tick"] == self.follower.tick:
                return None  # a repeat of the latest state (not a bad message)
            frame = self._frame(msg, wall)
        except ProtocolError as exc:
            self._reject("state", exc)
            return None
        values = compute(self.metrics, frame, self.ctx)
        payload = protocol.encode_metrics(frame.tick, frame.time, values)  # SPEC §4.14
        self.ticks += 1
        return TickResult(frame, values, payload, [])

    def own_state(self, msg: dict[str, Any], wall: float = 0.0) -> TickResult:
        """The tick's result for a state this process's own world just made (not from the bus).

        The in-process study engine's path: ``msg`` is the world's ``state_message`` dict, so
        the encode, decode and checks a bus message needs are skipped, and so is the encoded
        ``metrics`` message nobody subscribes to (``payload`` is ``b""``). The frame is built
        from the same bytes, so the metric values are those :meth:`state` gives.
        """
        frame = self._frame(msg, wall)
        values = compute(self.metrics, frame, self.ctx)
        self.ticks += 1
        return TickResult(frame, values, b"", [])

    def _frame(self, msg: dict[str, Any], wall: float) -> Frame:
        """The frame of a state whose tick the follower takes (ProtocolError if it does not)."""
        problem = self.follower.check(msg["tick"])
        if problem is not None:
            raise ProtocolError(f"state.tick: {problem}")
        return frame_from_message(msg, wall)

    def events(self, data: bytes) -> tuple[int, float, list[dict[str, Any]]] | None:
        try:
            msg = protocol.decode("events", data)
            self._check_tick("events", msg["tick"])
            for i, event in enumerate(msg["events"]):
                if "id" in event:
                    self._check_id(f"events.events[{i}].id", event["id"])
        except ProtocolError as exc:
            self._reject("events", exc)
            return None
        events = [e for e in msg["events"] if isinstance(e, dict)]
        self.ctx.add_events(int(msg["tick"]), events)
        return int(msg["tick"]), float(msg["time"]), events

    def eval(self, data: bytes, key_id: int | None = None) -> str | None:
        """Take one ``eval/<id>`` report; the reason it was refused, or None.

        ``key_id`` is the id of the key it came on, which the message's ``id`` must equal. Only
        the scenario's agents get per-id state: an unknown id is refused before anything is
        stored (each new one once cost ~13.5 kB), and so is a tick far from the states'.
        """
        try:
            n = self.setup.n_agents
            if key_id is not None and key_id >= n:
                raise ProtocolError(f"eval: the key's id {key_id} is no agent of the scenario "
                                    f"(0..{n - 1})")
            msg = protocol.decode("eval", data)
            if key_id is not None and msg["id"] != key_id:
                raise ProtocolError(f"eval.id: {msg['id']} does not match the key's id {key_id}")
            self._check_id("eval.id", msg["id"])
            self._check_tick("eval", msg["tick"])
        except ProtocolError as exc:
            return self._reject("eval", exc)
        tick = int(msg["tick"])
        self.ctx.add_eval(int(msg["id"]), tick, tick * self.setup.cycle, msg["params"])
        return None

    def links(self, data: bytes) -> LinkReport | None:
        try:
            msg = protocol.decode("links", data)
            self._check_tick("links", msg["tick"])
            src, dst = np.frombuffer(msg["src"], "<i4"), np.frombuffer(msg["dst"], "<i4")
            n = self.setup.n_agents
            for name, ids in (("src", src), ("dst", dst)):
                if ids.size and (ids.min() < 0 or ids.max() >= n):
                    raise ProtocolError(f"links.{name}: ids must be agents 0..{n - 1}")
        except ProtocolError as exc:
            self._reject("links", exc)
            return None
        report = LinkReport(
            tick=int(msg["tick"]), time=float(msg["time"]), src=src, dst=dst,
            delivered=np.frombuffer(msg["delivered"], "u1").view(np.bool_))
        self.ctx.add_links(report)
        return report

    def token(self, agent_id: int, present: bool) -> None:
        if 0 <= agent_id < self.setup.n_agents:
            self.ctx.set_token(agent_id, present)
