"""Inbound actions: ``act/<id>`` samples -> validated per-agent actions for the next step.

The subscriber callback (a Zenoh thread) does all the per-message work, so the world's cycle
only swaps a dict at its end: it reads the id from the key, refuses oversized payloads before
decoding, decodes with the protocol codec, checks that the id in the message is the key's id
and that the tick is the one the world is collecting, validates the fields with the physics'
one gate (:func:`shoal.world.actions.validate_action`) and stores the latest valid action per
agent. Every rejection goes to :class:`Rejections`, which replies on ``error/<id>`` (at most
``per_agent_per_cycle`` replies per agent per cycle; the rest are only counted) or, when the key
carries no valid id, counts it for ``world/events``.

Why decode in the callback: the lockstep gate must know, per message, which agent answered
which tick; decoding later would only move the same work onto the world's own thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from shoal.world.actions import ActionFields, Actions, validate_action

MAX_ACT_BYTES = 4096  # an act is < 100 bytes; anything this big is refused before decoding


@dataclass
class Rejection:
    """One rejected inbound message: where it came from and why."""

    key: str
    reason: str
    id: int | None = None
    tick: int | None = None


@dataclass
class _PerCycle:
    replies: dict[int, int] = field(default_factory=dict)
    events: list[Rejection] = field(default_factory=list)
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
        per_agent_per_cycle: int = 4,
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

    def reject(self, key: str, reason: str, agent_id: int | None, tick: int | None = None) -> None:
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
                send = count < self.per_agent_per_cycle
                cycle.replies[agent_id] = count + 1
            if len(cycle.events) < self.events_per_cycle:
                cycle.events.append(
                    Rejection(key=key[:200], reason=reason[:300], id=agent_id if valid_id else None,
                              tick=tick)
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
            event: dict[str, Any] = {"type": "rejected", "key": r.key, "reason": r.reason}
            if r.id is not None:
                event["id"] = r.id
            if r.tick is not None:
                event["msg_tick"] = r.tick
            events.append(event)
        for key, count in cycle.suppressed.items():
            events.append({"type": "rejected", "key": key, "reason": "more rejections",
                           "count": count})
        return events


def parse_id(key: str) -> int | None:
    """The agent id at the end of a key like ``shoal/sim/act/3`` (None if not a plain int)."""
    tail = key.rpartition("/")[2]
    if not tail.isdigit() or len(tail) > 9:
        return None
    return int(tail)


class ActInbox:
    """Thread-safe collection of the latest valid action per agent for the current cycle.

    ``lockstep``: only acts whose tick equals the tick being collected are taken (others are
    rejected as late or early). Realtime: any tick up to the current one is taken, the latest
    arrival wins. ``on_arrival(agent_id, tick)`` is told about every accepted act (the lockstep
    gate); ``accepts(agent_id)`` says whether an id currently belongs to a joined, alive agent.
    """

    def __init__(
        self,
        n_agents: int,
        decode: Callable[[bytes], dict[str, Any]],
        rejections: Rejections,
        accepts: Callable[[int], bool],
        on_arrival: Callable[[int, int], None],
        lockstep: bool,
    ) -> None:
        self.n_agents = n_agents
        self._decode = decode
        self._rejections = rejections
        self._accepts = accepts
        self._on_arrival = on_arrival
        self.lockstep = lockstep
        self._lock = threading.Lock()
        self._fields: dict[int, ActionFields] = {}
        self._tick = 0
        self.received = 0
        self.accepted = 0

    def open_tick(self, tick: int) -> None:
        """Collect acts answering the sense of ``tick`` from now on."""
        with self._lock:
            self._tick = tick
        self._rejections.tick = tick

    def on_sample(self, sample: Any) -> None:
        """Zenoh subscriber callback for ``act/*``: never raises."""
        try:
            key = str(sample.key_expr)
            payload = sample.payload.to_bytes()
        except Exception as exc:  # noqa: BLE001 - a broken sample must not kill the thread
            self._rejections.reject("act/?", f"unreadable sample: {exc}", None)
            return
        self.receive(key, payload)

    def receive(self, key: str, payload: bytes) -> None:
        """Handle one act message (also used directly by tests)."""
        self.received += 1
        agent_id = parse_id(key)
        reject = self._rejections.reject
        if agent_id is None or agent_id >= self.n_agents:
            reject(key, f"act: no agent with id {key.rpartition('/')[2][:20]!r} "
                   f"(ids are 0..{self.n_agents - 1})", None)
            return
        if len(payload) > MAX_ACT_BYTES:
            reject(key, f"act: {len(payload)} bytes exceed the limit of {MAX_ACT_BYTES}",
                   agent_id)
            return
        try:
            msg = self._decode(payload)
        except Exception as exc:  # noqa: BLE001 - ProtocolError, or anything a bad payload causes
            reject(key, str(exc) or type(exc).__name__, agent_id)
            return
        msg_id = msg.get("id")
        tick = msg.get("tick")
        if msg_id != agent_id or type(msg_id) is not int:
            reject(key, f"act: message id {msg_id!r:.20} does not match the key's id {agent_id}",
                   agent_id, tick if type(tick) is int else None)
            return
        if type(tick) is not int:
            reject(key, f"act: tick must be an integer, got {tick!r:.20}", agent_id)
            return
        if not self._accepts(agent_id):
            reject(key, f"act: agent {agent_id} has not joined or is dead", agent_id, tick)
            return
        fields, problems = validate_action(msg, self.n_agents)
        if fields is None:
            reject(key, "; ".join(problems), agent_id, tick)
            return
        with self._lock:
            current = self._tick
            if tick == current or (not self.lockstep and tick < current):
                self._fields[agent_id] = fields
                self.accepted += 1
                ok = True
            else:
                ok = False
        if not ok:
            when = "late" if tick < current else "early"
            reject(key, f"act: {when}: answers tick {tick}, the world is collecting tick "
                   f"{current}", agent_id, tick)
            return
        self._on_arrival(agent_id, tick)
        if problems:
            reject(key, "act accepted with changes: " + "; ".join(problems), agent_id, tick)

    def take(self, next_tick: int) -> Actions:
        """The cycle's actions as arrays; later acts are collected for ``next_tick``."""
        with self._lock:
            fields, self._fields = self._fields, {}
            self._tick = next_tick
        self._rejections.tick = next_tick
        return Actions.from_fields(self.n_agents, fields)
