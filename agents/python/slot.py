"""What an agent host holds per agent: the spec it was asked to host and the joined slot.

:class:`AgentSpec` is one agent to host (kind, slot, behaviour); :class:`Slot` is that agent
once joined: its identity, its behaviour and the Zenoh entities declared for it, kept in
``__slots__`` because the host reads them on every sense.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import zenoh

from shoal.agents.behaviour import AgentInfo, Behaviour, Rx, overrides
from shoal.bus.net import undeclare_all
from shoal.errors import ShoalError
from shoal.protocol import keys
from shoal.protocol.qos import ENCODING, per_tick_publisher_options


class AgentError(ShoalError):
    """An agent could not join or run; the message says which agent and why."""


@dataclass
class AgentSpec:
    """One agent to host: its kind, the slot asked for (None: first free) and its behaviour."""

    kind: str
    behaviour: Callable[[], Behaviour]
    id: int | None = None
    params: Mapping[str, Any] = field(default_factory=dict)


class Slot:
    """One hosted agent's identity, behaviour and declared entities (hot-path state)."""

    __slots__ = ("id", "info", "behaviour", "act_pub", "tx_pub", "eval_pub", "entities",
                 "last_tick", "inbox", "frame", "next_eval", "eval_every", "errors", "lock")

    def __init__(self, info: AgentInfo, behaviour: Behaviour) -> None:
        self.id = info.id
        self.info = info
        self.behaviour = behaviour
        self.act_pub: zenoh.Publisher | None = None
        self.tx_pub: zenoh.Publisher | None = None
        self.eval_pub: zenoh.Publisher | None = None
        self.entities: list[Any] = []
        self.last_tick = -1
        self.inbox: deque[Rx] | None = None
        self.frame = 0
        self.next_eval = 0.0
        self.eval_every = 0.0
        self.errors = 0
        self.lock = threading.Lock()  # one call of this agent's behaviour at a time

    def inbound_keys(self, sim: str) -> list[str]:
        """The keys this agent receives on: ``sense/<id>``, ``error/<id>``, ``rx/<id>`` if used."""
        names = [keys.sense(sim, self.id), keys.error(sim, self.id)]
        return names + [keys.rx(sim, self.id)] if self.inbox is not None else names

    def declare_publishers(self, session: zenoh.Session, sim: str, eval_interval: float) -> None:
        """Declare ``act/<id>`` and, when the behaviour uses them, ``tx/<id>`` and ``eval/<id>``.

        ``act`` is a per-tick stream (reliable; BLOCK, or DROP in realtime); an ``on_message``
        behaviour also gets an inbox for the frames received between two senses.
        """
        realtime = self.info.mode == "realtime"
        self.act_pub = session.declare_publisher(keys.act(sim, self.id),
                                                 **per_tick_publisher_options(realtime=realtime))
        self.entities.append(self.act_pub)
        b = self.behaviour
        if overrides(b, "messages"):
            self.tx_pub = session.declare_publisher(
                keys.tx(sim, self.id), encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.BLOCK)
            self.entities.append(self.tx_pub)
        if overrides(b, "evaluate") and eval_interval > 0:
            self.eval_pub = session.declare_publisher(
                keys.eval_(sim, self.id), encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.BLOCK)
            self.eval_every = eval_interval
            self.entities.append(self.eval_pub)
        if overrides(b, "on_message"):
            self.inbox = deque()

    def close(self) -> None:
        """Undeclare this agent's entities."""
        undeclare_all(self.entities)
        self.entities = []
