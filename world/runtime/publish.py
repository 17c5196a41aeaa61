"""Outbound streams: ``sense/<id>``, ``world/state``, ``world/clock``, ``world/events``, errors.

Every key the world puts each cycle has one declared Publisher, made at start-up (one per agent
slot for ``sense/<id>``), never per tick: the declared-publisher path is about twice as fast as
``session.put`` and the routes are cached. In lockstep every per-tick stream is reliable with
``CongestionControl.BLOCK`` in both clock modes, as protocol/SPEC.md §3 asks (dropping lost
messages in bursts of ~1000 in a probe; a lost sense stalls a lockstep tick and costs an agent a
cycle in realtime). ``error/<id>`` is a diagnostic and may be dropped.

The latest encoded sense of every agent is kept, so the ``sense/*`` queryable can answer "on
request" without recomputing anything.

With the native message loop (:mod:`.native`, ``link``) the per-tick streams (senses, state,
clock, events) go through the extension's session instead, the senses from one packed buffer;
``error/<id>`` replies stay on the world's session either way.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import zenoh

from shoal.bus.net import undeclare_all
from shoal.bus.routes import declare_keys
from shoal.protocol import keys
from shoal.protocol.codec import encode_clock, encode_state
from shoal.world.runtime import native
from shoal.world.runtime.bundles import SenseBundles, bundle_messages

ENCODING = "application/msgpack"
OIL_TOTALS = ("oil_surfaced", "oil_recovered", "oil_dispersed")  # SPEC §4.6, m³ since the start
Encode = Callable[[str, dict[str, Any]], bytes]


def _le(array: np.ndarray, dtype: str) -> bytes:
    return np.ascontiguousarray(array, dtype=dtype).tobytes()


def state_message(tick: int, time: float, kinds: Sequence[str],
                  arrays: dict[str, np.ndarray | None]) -> dict[str, Any]:
    """The ``world/state`` payload: every body as packed little-endian arrays.

    ``arrays`` holds ``kind (N,)``, ``pos (N,3)``, ``vel (N,3)``, ``heading (N,)``,
    ``battery (N,)``, ``alive (N,)``, ``emitting (N,)``, ``droplets (P,3)``, ``slick (M,3)``,
    ``slick_radius (M,)`` (None when their feature is off) and ``oil (3,)``: the slick's
    running totals surfaced, recovered, dispersed (m³; None with the slick off).
    """
    message = {
        "v": 1,
        "tick": tick,
        "time": time,
        "n": int(arrays["pos"].shape[0]),
        "kinds": list(kinds),
        "kind": _le(arrays["kind"], "<i2"),
        "pos": _le(arrays["pos"], "<f8"),
        "vel": _le(arrays["vel"], "<f8"),
        "heading": _le(arrays["heading"], "<f8"),
        "battery": _le(arrays["battery"], "<f8"),
        "alive": _le(arrays["alive"], "u1"),
        "emitting": _le(arrays["emitting"], "u1"),
    }
    for name in ("droplets", "slick", "slick_radius"):  # absent when that feature is off
        if arrays.get(name) is not None:
            message[name] = _le(arrays[name], "<f8")
    oil = arrays.get("oil")
    if oil is not None:
        for name, value in zip(OIL_TOTALS, oil, strict=True):
            message[name] = float(value)
    return message


class LatestSenses:
    """The latest sense put to each agent, whether put as ``bytes`` or from a packed buffer."""

    def __init__(self, n_agents: int) -> None:
        self._lock = threading.Lock()
        self._bytes: list[bytes | None] = [None] * n_agents
        self._buffer = np.full(n_agents, -1, np.int64)  # which packed buffer holds it (-1: none)
        self._lo = np.zeros(n_agents, np.int64)
        self._hi = np.zeros(n_agents, np.int64)
        self._buffers: dict[int, np.ndarray] = {}
        self._made = 0
        self._pending: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._bytes)

    def record(self, ids: Iterable[int], messages: Iterable[bytes]) -> None:
        with self._lock:
            self._settle()
            for i, data in zip(ids, messages, strict=True):
                self._bytes[i] = data
                self._buffer[i] = -1

    def record_packed(self, ids: np.ndarray, buffer: np.ndarray, bounds: np.ndarray) -> None:
        """Message k of ``buffer`` (``bounds[k]:bounds[k+1]``) is agent ``ids[k]``'s latest.

        Kept as it is until read: a tick whose agents are the last one's replaces it whole,
        and only a change of agents (or a read) writes it into the per-agent arrays. Those
        writes were ~60 µs a tick at 1000 agents; reads are a late joiner's query.
        """
        with self._lock:
            if self._pending is not None and not np.array_equal(ids, self._pending[0]):
                self._settle()
            self._pending = (ids, buffer, bounds)

    def _settle(self) -> None:
        """Write the pending record into the per-agent arrays (lock held)."""
        if self._pending is None:
            return
        ids, buffer, bounds = self._pending
        self._pending = None
        tag = self._made
        self._made += 1
        self._buffers[tag] = buffer
        self._buffer[ids] = tag
        self._lo[ids] = bounds[:-1]
        self._hi[ids] = bounds[1:]
        # keep only the buffers some agent's latest is in
        for old in [t for t in self._buffers if t != tag]:
            if not np.any(self._buffer == old):
                del self._buffers[old]

    def __getitem__(self, agent_id: int) -> bytes | None:
        with self._lock:
            self._settle()
            tag = int(self._buffer[agent_id])
            if tag < 0:
                return self._bytes[agent_id]
            return self._buffers[tag][self._lo[agent_id]:self._hi[agent_id]].tobytes()

    def __iter__(self):  # noqa: ANN204 - a plain iterator over the agents' latest senses
        return (self[i] for i in range(len(self)))


class Outbox:
    """The world's declared publishers (or native link) and the latest sense per agent."""

    def __init__(self, session: zenoh.Session, sim: str, n_agents: int,
                 encode: Encode, link: Any = None, *, bundles: bool = True) -> None:
        self._session = session
        self._sim = sim
        self._encode = encode
        self._link = link
        self.n = n_agents
        self.state_digest: Any = None
        """A ``hashlib`` hash every ``world/state`` message put is folded into (None: none)."""
        block = zenoh.CongestionControl.BLOCK
        reliable = zenoh.Reliability.RELIABLE

        def declare(key: str, cc: zenoh.CongestionControl) -> zenoh.Publisher:
            return session.declare_publisher(
                key, encoding=ENCODING, congestion_control=cc, reliability=reliable
            )

        self._sense = ([] if link is not None else
                       [declare(keys.sense(sim, i), block) for i in range(n_agents)])
        # The act keys too, though the world only receives on them (under the act/* wildcard):
        # without them every act had its route recomputed by a walk over the N sense/<id> and
        # alive/<id> resources (O(N) per act; shoal.bus.routes.declare_keys). The native front
        # declares both kinds of key on its own session; this one then sees neither.
        self._act_keys = ([declare_keys(session, (keys.act(sim, i) for i in range(n_agents)))]
                          if link is None else [])
        if link is None:
            self._state = declare(keys.state(sim), block)
            self._clock = declare(keys.clock(sim), block)
            self._events = declare(keys.events(sim), block)
            self._put_state, self._put_clock = self._state.put, self._clock.put
            self._put_events = self._events.put
        else:
            self._state = self._clock = self._events = None
            self._put_state, self._put_clock, self._put_events = (
                lambda data, index=index: link.put(index, data)
                for index in (native.STATE, native.CLOCK, native.EVENTS))
        self._errors: dict[int, zenoh.Publisher] = {}
        self._errors_lock = threading.Lock()
        self.latest_sense = LatestSenses(n_agents)
        self.bundles = SenseBundles(sim, n_agents, allowed=bundles)
        self.senses_sent = 0
        self.bundles_sent = 0

    @property
    def native(self) -> bool:
        """Whether the per-tick streams go through the native link."""
        return self._link is not None

    def sense_packed(self, tick: int, ids: np.ndarray, buffer: np.ndarray,
                     bounds: np.ndarray) -> None:
        """Put tick ``tick``'s senses, on ``sense/<id>`` or in the host's bundle (:mod:`.bundles`).

        Message k of ``buffer`` (``bounds`` as from the writer) is agent ``ids[k]``'s.
        """
        own, groups = self.bundles.route(ids)
        if own is None:  # every sense goes in a bundle
            pass
        elif self._link is None:
            edges, data, pubs = bounds.tolist(), buffer.tobytes(), self._sense
            for k, i in enumerate(own.tolist()):
                if i >= 0:
                    pubs[i].put(data[edges[k]:edges[k + 1]])
        else:
            self._link.put_senses(buffer, bounds, own)  # the ids < 0 are skipped
        for key, positions in groups:
            for header, data in bundle_messages(tick, ids, buffer, bounds, positions):
                self._put_bundle(key, header, data)
                self.bundles_sent += 1
        self.latest_sense.record_packed(ids, buffer, bounds)
        self.senses_sent += int(ids.size)

    def _put_bundle(self, key: str, header: bytes, data: np.ndarray) -> None:
        """One ``senses/<bundle>`` put, reliable and BLOCK, through ``session.put``.

        Not a declared publisher: in a client one filters by the subscriptions its router has
        announced, and the host's may still be on its way at its first tick (as the native
        link's note says).
        """
        if self._link is not None:
            self._link.put_parts(key, header, data)
        else:
            self._session.put(key, header + data.tobytes(), encoding=ENCODING,
                              congestion_control=zenoh.CongestionControl.BLOCK)

    def state(self, message: dict[str, Any]) -> bytes:
        """Put ``world/state`` and return its bytes.

        ``message`` comes from :func:`state_message`: the world's own, in spec order, so it is
        packed without the schema walk.
        """
        data = encode_state(message)
        self._put_state(data)
        if self.state_digest is not None:
            self.state_digest.update(data)
        return data

    def clock(self, tick: int, time: float, dt: float, mode: str, running: bool) -> None:
        self._put_clock(encode_clock(tick, time, dt, mode, running))

    def events(self, tick: int, time: float, events: list[dict[str, Any]]) -> None:
        if events:
            self._put_events(self._encode("events", {"v": 1, "tick": tick, "time": time,
                                                     "events": events}))

    def error(self, agent_id: int, message: dict[str, Any]) -> None:
        """Put an ``error/<id>`` message (thread-safe; the publisher is declared on first use)."""
        with self._errors_lock:
            pub = self._errors.get(agent_id)
            if pub is None:
                pub = self._session.declare_publisher(
                    keys.error(self._sim, agent_id), encoding=ENCODING,
                    congestion_control=zenoh.CongestionControl.DROP,
                )
                self._errors[agent_id] = pub
        pub.put(self._encode("error", message))

    def close(self) -> None:
        """Undeclare every publisher and key."""
        pubs = [p for p in (*self._sense, self._state, self._clock, self._events) if p is not None]
        with self._errors_lock:
            pubs.extend(self._errors.values())
            self._errors.clear()
        undeclare_all([*pubs, *self._act_keys])


class EventLog:
    """The ``world/events`` of the coming publish, added from any thread, taken by the loop."""

    def __init__(self) -> None:
        self._events: list[dict[str, Any]] = []
        self._lock = threading.Lock()

    def add(self, event: dict[str, Any]) -> None:
        with self._lock:
            self._events.append(event)

    def take(self) -> list[dict[str, Any]]:
        """Every event added since the last take, oldest first."""
        with self._lock:
            events, self._events = self._events, []
        return events
