"""Inbound actions: ``act/<id>`` samples -> validated per-agent actions for the next step.

Acts arrive in batches: the world's own thread drains the act channel and hands over
everything queued at once (:mod:`.lockstep`; in realtime once the cycle's sleep is over).
For each message the inbox reads the id from the key, decodes (refusing oversized payloads
before unpacking and checking that the message's id is the key's id), checks the tick against
the one the world is collecting, validates the fields and stores the latest valid action per
agent in an action table, which the cycle swaps at its end. The common act takes a path
straight from its bytes (:mod:`.act_wire`); the general path is the protocol codec and the
physics' one gate (:func:`shoal.world.actions.validate_action`), and it alone speaks for a
message it does not accept.

The rules are protocol/SPEC.md §6: a malformed, non-finite, oversized,
mismatched or future act is answered on ``error/<id>`` (at most ``per_agent_per_cycle`` replies
per agent per cycle, the rest counted) and listed as a ``rejected`` event; a key with no valid id
and an act from an agent that is not alive only become ``rejected`` events; a late act becomes
a ``late`` event; a clipped value is applied and reported on ``error/<id>`` and as ``clip``.

Why not defer the decoding to the step: the lockstep gate must know, per message, which agent
answered which tick, to end the wait as soon as the last live agent has answered.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from time import perf_counter
from typing import Any

import numpy as np

from shoal.protocol import keys
from shoal.protocol.codec import decode_act
from shoal.protocol.schema import SPECS
from shoal.world.actions import Actions, action_table, put_fields, validate_action
from shoal.world.runtime import act_wire

_ACT_MAX = SPECS["act"].max_size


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

    Acts answering the tick being collected (the sense just published) are taken; a newer tick
    is an error. An older tick is late: in lockstep it is dropped (a ``late`` event, SPEC §6);
    with ``apply_late`` (realtime, SPEC §5.3) it is the agent's action for this cycle, since an
    agent slower than one cycle still acts. Among several, the latest arrival wins.
    ``on_arrival(agent_ids, tick)`` is told about every accepted act (the lockstep gate);
    ``live`` is a mask over the agent ids (non-zero: the id belongs to a live agent now), read
    at every act (the roster's :attr:`~.roster.Roster.live`).

    Acts come in batches (:meth:`receive_many`): :func:`.act_wire.accept_run` takes the common
    well-formed act straight from its bytes into the action table; any other message goes
    through the general path (:meth:`_receive_one`: the protocol's decoder and the physics' one
    gate, :func:`~shoal.world.actions.validate_action`), in arrival order.
    """

    def __init__(
        self,
        n_agents: int,
        rejections: Rejections,
        live: np.ndarray,
        on_arrival: Callable[[list[int], int], None],
        apply_late: bool = False,
        act_prefix: str = "",
    ) -> None:
        self.n_agents = n_agents
        self._act_prefix = act_prefix  # ``shoal/<sim>/act/``: the keys of receive_packed
        self._rejections = rejections
        self._live = live
        self._on_arrival = on_arrival
        self._apply_late = apply_late
        self._lock = threading.Lock()
        self._table = action_table(n_agents)
        self._blank = action_table(n_agents)
        self._tick = 0
        self.received = 0
        self.accepted = 0
        self.late = 0
        self.busy = 0.0  # seconds spent in receive_many
        self._ids: dict[str, int] = {}  # key -> valid agent id (at most n_agents entries)
        act_wire.warm_up()

    def open_tick(self, tick: int) -> None:
        """Collect acts answering the sense of ``tick`` from now on."""
        with self._lock:
            self._tick = tick
        self._rejections.tick = tick

    def receive_samples(self, samples: list[Any], skip: str | None = None) -> None:
        """Handle a batch of ``act/*`` samples in order, those on the key ``skip`` left out.

        A sample whose key or payload cannot be read is rejected as unreadable: a broken
        sample must not stop the world's drain of the act channel.
        """
        keys_: list[str] = []
        payloads: list[bytes] = []
        for sample in samples:
            try:
                key = str(sample.key_expr)
                payload = sample.payload.to_bytes()
            except Exception as exc:  # noqa: BLE001 - see the docstring
                self.unreadable(exc)
                continue
            if key != skip:
                keys_.append(key)
                payloads.append(payload)
        if keys_:
            self.receive_many(keys_, payloads)

    def unreadable(self, exc: Exception) -> None:
        """A sample whose key or payload could not be read at all."""
        self._rejections.reject("act/?", f"unreadable sample: {exc}", None)

    def receive(self, key: str, payload: bytes) -> None:
        """Handle one act message."""
        self.receive_many([key], [payload])

    def receive_many(self, keys_: list[str], payloads: list[bytes]) -> None:
        """Handle a batch of act messages, in order (``keys_[k]`` is the key of ``payloads[k]``)."""
        t0 = perf_counter()
        count = len(keys_)
        known = self._ids.get
        agent_ids = np.array([known(key, -1) for key in keys_], dtype=np.int64)
        if len(self._ids) < self.n_agents:  # keys not seen yet: learn the valid ones
            for k in np.flatnonzero(agent_ids < 0).tolist():
                agent_ids[k] = self._learn(keys_[k])
        buffer = np.frombuffer(b"".join(payloads), dtype=np.uint8)
        bounds = np.zeros(count + 1, dtype=np.int64)
        np.cumsum(np.fromiter(map(len, payloads), dtype=np.int64, count=count), out=bounds[1:])
        self._accept(buffer, bounds, agent_ids, keys_.__getitem__)
        self.busy += perf_counter() - t0

    def receive_packed(self, payloads: bytes, ends: bytes, ids: bytes,
                       odd: list[tuple[int, str]]) -> None:
        """Handle a batch as the native act intake hands it over (``_native.WorldLink``).

        ``payloads`` back to back, message ``k`` ending at ``ends[k]`` (int64); ``ids[k]`` the
        agent id of its key, -1 for a key that names no agent of this world, whose ``(k, key)``
        is in ``odd``. The keys of the others are ``act/<id>`` by construction.
        """
        t0 = perf_counter()
        # a writable copy: a read-only array is another type to numba, whose reader would then
        # be compiled again at the first batch (warm_up and receive_many pass writable ids)
        agent_ids = np.frombuffer(ids, dtype=np.int64).copy()
        bounds = np.zeros(agent_ids.size + 1, dtype=np.int64)
        bounds[1:] = np.frombuffer(ends, dtype=np.int64)
        strays = dict(odd)
        prefix = self._act_prefix

        def key_of(k: int) -> str:
            agent_id = int(agent_ids[k])
            return prefix + str(agent_id) if agent_id >= 0 else strays[k]

        self._accept(np.frombuffer(payloads, dtype=np.uint8), bounds, agent_ids, key_of)
        self.busy += perf_counter() - t0

    def _accept(self, buffer: np.ndarray, bounds: np.ndarray, agent_ids: np.ndarray,
                key_of: Callable[[int], str]) -> None:
        """The batch reader over message ``k`` = ``buffer[bounds[k]:bounds[k+1]]``, in order.

        Runs of common acts go through :func:`.act_wire.accept_run`; each message it stops at
        goes to the general path with its key (``key_of(k)``), which says what is wrong.
        """
        count = agent_ids.size
        self.received += count
        arrived = np.empty(count, dtype=np.int64)
        k = 0
        while k < count:
            with self._lock:
                tick = self._tick
                k, taken = act_wire.accept_run(buffer, bounds, agent_ids, k, self._live, tick,
                                               self.n_agents, _ACT_MAX, self._blank[0],
                                               self._table, arrived)
                self.accepted += taken
            if taken:
                self._on_arrival(arrived[:taken].tolist(), tick)
            if k < count:  # one the fast path cannot take as it is: the general path says why
                self._receive_one(key_of(k), buffer[bounds[k]:bounds[k + 1]].tobytes())
                k += 1

    def _learn(self, key: str) -> int:
        """The agent id of an act key, remembered if it names an agent (-1: it does not)."""
        agent_id = parse_id(key)
        if agent_id is None or agent_id >= self.n_agents:
            return -1
        self._ids[key] = agent_id
        return agent_id

    def _receive_one(self, key: str, payload: bytes) -> None:
        """The general path for one act message: decode, check, validate, store or reject."""
        reject = self._rejections.reject
        agent_id = self._ids.get(key)
        if agent_id is None:
            agent_id = self._learn(key)
            if agent_id < 0:
                reject(key, f"act: no agent with id {key.rpartition('/')[2][:20]!r} "
                       f"(ids are 0..{self.n_agents - 1})", None)
                return
        try:
            msg = decode_act(payload, agent_id)
        except Exception as exc:  # noqa: BLE001 - ProtocolError, or anything a bad payload causes
            reject(key, str(exc) or type(exc).__name__, agent_id)
            return
        tick = msg["tick"]
        if not self._live[agent_id]:
            reject(key, f"act: agent {agent_id} is not alive", agent_id, tick, reply=False)
            return
        fields, problems = validate_action(msg, self.n_agents)
        if fields is None:
            reject(key, "; ".join(problems), agent_id, tick)
            return
        with self._lock:
            current = self._tick
            if tick == current or (tick < current and self._apply_late):
                put_fields(self._table, agent_id, fields)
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
        self._on_arrival([agent_id], tick)
        if problems:
            reject(key, "; ".join(problems), agent_id, tick, event="clip")

    def take(self, next_tick: int) -> Actions:
        """The cycle's actions as arrays; later acts are collected for ``next_tick``."""
        with self._lock:
            table, self._table = self._table, self._blank.copy()
            self._tick = next_tick
        self._rejections.tick = next_tick
        return Actions.from_table(table)
