"""Inbound actions: ``act/<id>`` samples -> validated per-agent actions for the next step.

The subscriber callback (a Zenoh thread) does all the per-message work, so the world's cycle
only swaps a dict at its end: it reads the id from the key, decodes with the protocol codec
(which refuses oversized payloads before unpacking and checks that the message's id is the
key's id), checks the tick against the one the world is collecting, validates the fields with
the physics' one gate (:func:`shoal.world.actions.validate_action`) and stores the latest valid
action per agent. The rules are protocol/SPEC.md §6: a malformed, non-finite, oversized,
mismatched or future act is answered on ``error/<id>`` (at most ``per_agent_per_cycle`` replies
per agent per cycle, the rest counted) and listed as a ``rejected`` event; a key with no valid id
and an act from an agent that is not alive only become ``rejected`` events; a late act becomes
a ``late`` event; a clipped value is applied and reported on ``error/<id>`` and as ``clip``.

Why decode in the callback: the lockstep gate must know, per message, which agent answered
which tick; decoding later would only move the same work onto the world's own thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from time import perf_counter
from typing import Any

from shoal.protocol import actuation, keys
from shoal.world.actions import ActionFields, Actions, validate_action


@dataclass
class Rejection:
    """One rejected inbound message: where it came from and why."""

    key: str
    reason: str
    id: int | None = None
    tick: int | None = None
    type: str = "rejected"


@dataclass
class _PerCycle:
    replies: dict[int, int] = field(default_factory=dict)
    events: list[Rejection] = field(default_factory=list)
    extra: list[dict[str, Any]] = field(default_factory=list)
    suppressed: dict[str, int] = field(default_factory=dict)


class Rejections:
    """Collects rejected messages; replies on ``error/<id>`` with a per-agent, per-cycle limit.

    ``reply(agent_id, message_dict)`` is called on the receiving thread; it must be cheap and
    thread-safe (the world's publisher cache is). Rejections also become ``rejected`` events in
    the next ``world/events`` message (at most ``events_per_cycle`` listed with their reason, the
    rest counted per key).
    """

    def __init__(
        self,
        n_agents: int,
        reply: Callable[[int, dict[str, Any]], None],
        per_agent_per_cycle: int = 1,
        events_per_cycle: int = 32,
    ) -> None:
        self.n_agents = n_agents
        self._reply = reply
        self.per_agent_per_cycle = per_agent_per_cycle
        self.events_per_cycle = events_per_cycle
        self._lock = threading.Lock()
        self._cycle = _PerCycle()
        self.total = 0
        self.total_without_id = 0
        self.tick = 0

    def reject(self, key: str, reason: str, agent_id: int | None, tick: int | None = None,
               reply: bool = True, event: str = "rejected") -> None:
        """Record one rejection; reply on ``error/<agent_id>`` unless over the limit."""
        valid_id = agent_id is not None and 0 <= agent_id < self.n_agents
        send = False
        with self._lock:
            self.total += 1
            cycle = self._cycle
            if not valid_id:
                self.total_without_id += 1
            else:
                count = cycle.replies.get(agent_id, 0)
                send = reply and count < self.per_agent_per_cycle
                cycle.replies[agent_id] = count + 1
            if len(cycle.events) < self.events_per_cycle:
                cycle.events.append(
                    Rejection(key=key[:200], reason=reason[:300], id=agent_id if valid_id else None,
                              tick=tick, type=event)
                )
            else:
                short = key[:200] if len(cycle.suppressed) < 64 else "*"
                cycle.suppressed[short] = cycle.suppressed.get(short, 0) + 1
            world_tick = self.tick
        if send:
            self._reply(
                agent_id,
                {"v": 1, "id": agent_id, "tick": world_tick, "key": key[:200],
                 "reason": reason[:300]},
            )

    def take_events(self) -> list[dict[str, Any]]:
        """The cycle's ``rejected`` events (plus a summary of suppressed ones); reset."""
        with self._lock:
            cycle, self._cycle = self._cycle, _PerCycle()
        events: list[dict[str, Any]] = []
        for r in cycle.events:
            event: dict[str, Any] = {"type": r.type, "key": r.key, "reason": r.reason}
            if r.id is not None:
                event["id"] = r.id
            if r.tick is not None:
                event["msg_tick"] = r.tick
            events.append(event)
        events.extend(cycle.extra)
        for key, count in cycle.suppressed.items():
            events.append({"type": "rejected", "key": key, "reason": "more rejections",
                           "count": count})
        return events


    def note(self, event: dict[str, Any]) -> None:
        """Add a non-rejection event (``late``) to this cycle's events (bounded)."""
        with self._lock:
            if len(self._cycle.extra) < self.events_per_cycle:
                self._cycle.extra.append(event)
            else:
                self._cycle.suppressed[event["type"]] = (
                    self._cycle.suppressed.get(event["type"], 0) + 1)


def parse_id(key: str) -> int | None:
    """The agent id at the end of a key like ``shoal/sim/act/3`` (None if not a valid id)."""
    return keys.id_or_none(key)


class ActInbox:
    """Thread-safe collection of the latest valid action per agent for the current cycle.

    Only acts answering the tick being collected (the sense just published) are taken, in
    both clock modes (protocol/SPEC.md §5.2-5.3): an older tick is late (a ``late`` event), a
    newer one an error; among several for the tick, the latest arrival wins.
    ``on_arrival(agent_id, tick)`` is told about every accepted act (the lockstep gate);
    ``accepts(agent_id)`` says whether an id currently belongs to a live agent.
    """

    def __init__(
        self,
        n_agents: int,
        decode: Callable[[bytes, int], dict[str, Any]],
        rejections: Rejections,
        accepts: Callable[[int], bool],
        on_arrival: Callable[[int, int], None],
    ) -> None:
        self.n_agents = n_agents
        self._decode = decode
        self._rejections = rejections
        self._accepts = accepts
        self._on_arrival = on_arrival
        self._lock = threading.Lock()
        self._fields: dict[int, ActionFields] = {}
        self._tick = 0
        self.received = 0
        self.accepted = 0
        self.late = 0
        self.busy = 0.0  # seconds spent in on_sample
        self._ids: dict[str, int] = {}  # key -> valid agent id (at most n_agents entries)

    def open_tick(self, tick: int) -> None:
        """Collect acts answering the sense of ``tick`` from now on."""
        with self._lock:
            self._tick = tick
        self._rejections.tick = tick

    def on_sample(self, sample: Any, key: str | None = None) -> None:
        """Handle one ``act/*`` sample (callback or drained queue); never raises; timed.

        ``key`` is ``str(sample.key_expr)`` when the caller has it already.
        """
        t0 = perf_counter()
        try:
            if key is None:
                key = str(sample.key_expr)
            payload = sample.payload.to_bytes()
        except Exception as exc:  # noqa: BLE001 - a broken sample must not kill the thread
            self._rejections.reject("act/?", f"unreadable sample: {exc}", None)
            return
        self.receive(key, payload)
        self.busy += perf_counter() - t0

    def receive(self, key: str, payload: bytes) -> None:
        """Handle one act message (also used directly by tests)."""
        self.received += 1
        reject = self._rejections.reject
        agent_id = self._ids.get(key)
        if agent_id is None:
            agent_id = parse_id(key)
            if agent_id is None or agent_id >= self.n_agents:
                reject(key, f"act: no agent with id {key.rpartition('/')[2][:20]!r} "
                       f"(ids are 0..{self.n_agents - 1})", None)
                return
            self._ids[key] = agent_id
        try:
            msg = self._decode(payload, agent_id)
        except Exception as exc:  # noqa: BLE001 - ProtocolError, or anything a bad payload causes
            reject(key, str(exc) or type(exc).__name__, agent_id)
            return
        tick = msg["tick"]
        if not self._accepts(agent_id):
            reject(key, f"act: agent {agent_id} is not alive", agent_id, tick, reply=False)
            return
        fields = _in_range(msg, self.n_agents)
        if fields is not None:
            problems: list[str] = []
        else:  # something to clip or refuse: the physics' one gate says what
            fields, problems = validate_action(msg, self.n_agents)
        if fields is None:
            reject(key, "; ".join(problems), agent_id, tick)
            return
        with self._lock:
            current = self._tick
            if tick == current:
                self._fields[agent_id] = fields
                self.accepted += 1
                ok = True
            else:
                ok = False
        if not ok:
            if tick < current:
                self.late += 1
                self._rejections.note({"type": "late", "id": agent_id, "tick": tick})
            else:
                reject(key, f"act.tick: {tick} is ahead of the world's tick {current}",
                       agent_id, tick)
            return
        self._on_arrival(agent_id, tick)
        if problems:
            reject(key, "; ".join(problems), agent_id, tick, event="clip")

    def take(self, next_tick: int) -> Actions:
        """The cycle's actions as arrays; later acts are collected for ``next_tick``."""
        with self._lock:
            fields, self._fields = self._fields, {}
            self._tick = next_tick
        self._rejections.tick = next_tick
        return Actions.from_fields(self.n_agents, fields)


_NO_THRUST = (0.0, 0.0, 0.0)
_NO_FINS = (0.0, 0.0)


def _in_range(msg: dict[str, Any], n_agents: int) -> ActionFields | None:
    """The common case of :func:`validate_action` for a decoded act, without its general checks.

    ``msg`` comes from ``decode_act``: known keys only, ``thrust``/``fins`` lists of the right
    length with finite numbers, ``emit`` a bool, ``dock`` an int. When every value is a float in
    [-1, 1] and ``dock`` names an agent (or -1) the result equals ``validate_action``'s with no
    problems; anything else (the sonar's fields too: rare, so not worth a fast path) returns
    None and the caller asks ``validate_action``.
    """
    if "sonar_ping" in msg or "sonar_steer" in msg:
        return None
    thrust = msg.get("thrust")
    if thrust is None:
        t = _NO_THRUST
    else:
        a, b, c = thrust
        if not (type(a) is float and type(b) is float and type(c) is float
                and actuation.within(a, b, c)):
            return None
        t = (a, b, c)
    fins = msg.get("fins")
    if fins is None:
        f = _NO_FINS
    else:
        a, b = fins
        if not (type(a) is float and type(b) is float and actuation.within(a, b)):
            return None
        f = (a, b)
    dock = msg.get("dock", -1)
    if type(dock) is not int or not -1 <= dock < n_agents:
        return None
    emit = msg.get("emit")
    if emit is not None and type(emit) is not bool:
        return None
    return ActionFields(thrust=t, fins=f, emit=emit, dock=dock)
