"""Outbound streams: ``sense/<id>``, ``world/state``, ``world/clock``, ``world/events``, errors.

Every key the world puts each cycle has one declared Publisher, made at start-up (one per agent
slot for ``sense/<id>``), never per tick: the declared-publisher path is about twice as fast as
``session.put`` and the routes are cached. In lockstep every per-tick stream is reliable with
``CongestionControl.BLOCK`` in both clock modes, as protocol/SPEC.md §3 asks (dropping lost
messages in bursts of ~1000 in a probe; a lost sense stalls a lockstep tick and costs an agent a
cycle in realtime). ``error/<id>`` is a diagnostic and may be dropped.

The latest encoded sense of every agent is kept, so the ``sense/*`` queryable can answer "on
request" without recomputing anything.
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


class Outbox:
    """The world's declared publishers and the latest sense per agent."""

    def __init__(self, session: zenoh.Session, sim: str, n_agents: int,
                 encode: Encode) -> None:
        self._session = session
        self._sim = sim
        self._encode = encode
        self.n = n_agents
        block = zenoh.CongestionControl.BLOCK
        reliable = zenoh.Reliability.RELIABLE

        def declare(key: str, cc: zenoh.CongestionControl) -> zenoh.Publisher:
            return session.declare_publisher(
                key, encoding=ENCODING, congestion_control=cc, reliability=reliable
            )

        self._sense = [declare(keys.sense(sim, i), block) for i in range(n_agents)]
        # The act keys too, though the world only receives on them (under the act/* wildcard):
        # without them every act had its route recomputed by a walk over the N sense/<id> and
        # alive/<id> resources (O(N) per act; shoal.bus.routes.declare_keys)
        self._act_keys = declare_keys(session, (keys.act(sim, i) for i in range(n_agents)))
        self._state = declare(keys.state(sim), block)
        self._clock = declare(keys.clock(sim), block)
        self._events = declare(keys.events(sim), block)
        self._errors: dict[int, zenoh.Publisher] = {}
        self._errors_lock = threading.Lock()
        self.latest_sense: list[bytes | None] = [None] * n_agents
        self.senses_sent = 0

    def sense(self, ids: Iterable[int], messages: Iterable[bytes]) -> None:
        """Put one packed ``sense/<id>`` message per agent in ``ids`` (``messages`` in order)."""
        pubs = self._sense
        latest = self.latest_sense
        count = 0
        for i, data in zip(ids, messages, strict=True):
            latest[i] = data
            pubs[i].put(data)
            count += 1
        self.senses_sent += count

    def state(self, message: dict[str, Any]) -> bytes:
        """Put ``world/state`` and return its bytes.

        ``message`` comes from :func:`state_message`: the world's own, in spec order, so it is
        packed without the schema walk.
        """
        data = encode_state(message)
        self._state.put(data)
        return data

    def clock(self, tick: int, time: float, dt: float, mode: str, running: bool) -> None:
        self._clock.put(encode_clock(tick, time, dt, mode, running))

    def events(self, tick: int, time: float, events: list[dict[str, Any]]) -> None:
        if events:
            self._events.put(self._encode("events", {"v": 1, "tick": tick, "time": time,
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
        pubs = [*self._sense, self._state, self._clock, self._events]
        with self._errors_lock:
            pubs.extend(self._errors.values())
            self._errors.clear()
        undeclare_all([*pubs, self._act_keys])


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
