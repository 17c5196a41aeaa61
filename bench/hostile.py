"""Hostile messages for ``bench/fuzz.py``: a seeded generator over every inbound key.

Each message is drawn from a ``numpy.random.Generator``: a target (a key some role reads, or a
query some role answers) and a family of damage. The families:

- ``bytes``: random bytes (0-4 KiB, a tenth of them up to 64 KiB);
- ``truncated``: a valid message of the key's kind cut short;
- ``wrong_type``: one field replaced by a value of another type (string, list, map, nil, bool,
  a negative or a 64-bit integer, bytes);
- ``non_finite``: a float field (or a float inside a binary array) made NaN, +inf or -inf;
- ``huge_array``: one field replaced by a list of 10^3-10^5 elements;
- ``deep``: one field replaced by lists nested 100-100 000 deep;
- ``oversized``: a valid message padded with an unknown key past the kind's size limit
  (kinds whose limit is over 1 MiB get a ``world/state`` of 200 000 agents instead);
- ``bad_id``: a valid message on a key whose id is negative, unknown, padded, not ASCII or not
  a number;
- ``other_agent``: a valid-looking message of a running agent for a tick the reader refuses
  (far ahead; an act also long past), or whose ``id`` is another agent's than its key's.

Every message is one that its reader must refuse: the first five families are checked to fail
``shoal.protocol.decode`` (a draw that decodes is drawn again), the last ones break a rule of
protocol/SPEC.md §6 and §6.1. So each role's counters must grow by exactly what it was sent;
queries must each be answered. (``other_agent`` acts for a past tick are ``late``, which the
world counts apart from its rejections.)
"""

from __future__ import annotations

from dataclasses import dataclass

import msgpack
import numpy as np

from shoal import protocol
from shoal.errors import ProtocolError

FAR = 2**62
FAMILIES = ("bytes", "truncated", "wrong_type", "non_finite", "huge_array", "deep",
            "oversized", "bad_id", "other_agent")
BAD_IDS = ("-1", "-0", "007", "+3", "3.0", "abc", "\u0663", "\uff13", "2147483648",
           "99999999999999999999", "3 ", "0x3")

Readers = tuple[str, ...]


@dataclass(frozen=True)
class Target:
    """An inbound key: its stream (``act`` -> ``act/<id>``, or a fixed key), the message kind,
    who reads it and how (``put`` or ``query``)."""

    key: str
    kind: str
    readers: Readers
    how: str = "put"

    @property
    def per_agent(self) -> bool:
        return "/" not in self.key


TARGETS = (
    Target("act", "act", ("world",)),
    Target("tx", "tx", ("router",)),
    Target("eval", "eval", ("analyzer",)),
    Target("world/state", "state", ("router", "analyzer")),
    Target("world/clock", "clock", ("router",)),
    Target("world/events", "events", ("analyzer",)),
    Target("router/links", "links", ("analyzer",)),
    Target("world/join", "join_request", ("world",), "query"),
    Target("world/ctl", "ctl_request", ("world",), "query"),
    Target("world/terrain", "join_request", ("world",), "query"),
    Target("sense", "sense", ("world",), "query"),
    Target("router/stats", "join_request", ("router",), "query"),
)
WEIGHTS = np.array([22, 14, 14, 12, 6, 8, 6, 6, 6, 0.5, 3, 2.5])
"""How often each target is drawn (acts, txs and evals are most of what agents send)."""


@dataclass
class Message:
    target: Target
    family: str
    key: str  # under shoal/<sim>/
    payload: bytes


class Hostile:
    """Draws hostile messages for a simulation of ``n`` agents whose tick is near ``tick()``."""

    def __init__(self, rng: np.random.Generator, n: int, kinds: list[str]) -> None:
        self.rng, self.n, self.kinds = rng, n, kinds
        self.tick = 1

    # -- valid bases ---------------------------------------------------------------------
    def base(self, kind: str, agent: int) -> dict:
        """A valid message of ``kind`` from ``agent`` (the tick is set by the family)."""
        n, tick = self.n, self.tick
        if kind == "act":
            return {"v": 1, "id": agent, "tick": tick, "thrust": [0.1, 0.0, 0.0],
                    "fins": [0.0, 0.0], "emit": False, "dock": -1}
        if kind == "tx":
            return {"v": 1, "id": agent, "frame": 7, "medium": "acoustic", "dst": -1,
                    "data": b"hello", "tick": tick}
        if kind == "eval":
            return {"v": 1, "id": agent, "tick": tick, "params": {"state": "x", "range": 1.0}}
        if kind == "state":
            return {"v": 1, "tick": tick, "time": 0.5, "n": n, "kinds": self.kinds,
                    "kind": np.zeros(n, "<i2").tobytes(), "pos": np.zeros(3 * n).tobytes(),
                    "vel": np.zeros(3 * n).tobytes(), "heading": np.zeros(n).tobytes(),
                    "battery": np.full(n, 1e5).tobytes(), "alive": b"\1" * n,
                    "emitting": b"\0" * n}
        if kind == "clock":
            return {"v": 1, "tick": tick, "time": 0.5, "dt": 0.01, "mode": "lockstep",
                    "running": True}
        if kind == "events":
            return {"v": 1, "tick": tick, "time": 0.5,
                    "events": [{"type": "collision", "id": agent, "normal": [0.0, 0.0, 1.0],
                                "with": -1}]}
        if kind == "links":
            return {"v": 1, "tick": tick, "time": 0.5, "src": np.array([agent], "<i4").tobytes(),
                    "dst": np.array([(agent + 1) % n], "<i4").tobytes(),
                    "snr_db": np.array([10.0]).tobytes(), "delivered": b"\1"}
        if kind == "join_request":
            return {"v": 1, "kind": "supporter", "id": agent}
        if kind == "ctl_request":
            return {"v": 1, "cmd": "set", "param": "lockstep_timeout", "value": "soon"}
        if kind == "sense":
            return {"v": 1, "id": agent, "tick": tick, "time": 0.5, "sensors": {}}
        raise ValueError(kind)

    # -- the draw ------------------------------------------------------------------------
    def draw(self) -> Message:
        rng = self.rng
        target = TARGETS[rng.choice(len(TARGETS), p=WEIGHTS / WEIGHTS.sum())]
        agent = int(rng.integers(self.n))
        if target.how == "query":
            return self._query(target, agent)
        family = FAMILIES[int(rng.integers(len(FAMILIES)))]
        key = f"{target.key}/{agent}" if target.per_agent else target.key
        if family == "bad_id":
            if not target.per_agent:
                family = "other_agent"
            else:
                tail = rng.choice([*BAD_IDS, str(self.n), str(self.n + int(rng.integers(1e6)))])
                msg = self.base(target.kind, agent)
                return Message(target, family, f"{target.key}/{tail}", msgpack.packb(msg))
        if family == "other_agent":
            return Message(target, family, key, self._other_agent(target, agent))
        if family == "oversized":
            return Message(target, family, key, self._oversized(target.kind, agent))
        while True:
            payload = self._damaged(family, target.kind, agent)
            try:
                protocol.decode(target.kind, payload)
            except ProtocolError:
                return Message(target, family, key, payload)

    def _query(self, target: Target, agent: int) -> Message:
        """A query payload: damaged or valid-looking (a join of a live slot, a refused set)."""
        rng = self.rng
        if target.key == "sense":
            tail = str(agent) if rng.random() < 0.5 else str(rng.choice(BAD_IDS[:-1]))
            return Message(target, "query", f"sense/{tail}", b"")
        if target.key in ("world/terrain", "router/stats"):
            return Message(target, "query", target.key, rng.bytes(int(rng.integers(0, 64))))
        family = ("bytes", "truncated", "wrong_type", "non_finite", "deep", "oversized",
                  "valid")[int(rng.integers(7))]
        if family == "oversized":
            payload = self._oversized(target.kind, agent)
        elif family == "valid":
            msg = self.base(target.kind, agent)
            if target.kind == "ctl_request":
                msg = [{"v": 1, "cmd": "status"}, {"v": 1, "cmd": "step", "n": 1},
                       {"v": 1, "cmd": "set", "param": "no.such.param", "value": 1.0},
                       {"v": 1, "cmd": "set", "param": "lockstep_timeout", "value": -1.0},
                       {"v": 1, "cmd": "launch"}][int(rng.integers(5))]
            payload = msgpack.packb(msg)
        else:
            while True:
                payload = self._damaged(family, target.kind, agent)
                try:
                    protocol.decode(target.kind, payload)
                except ProtocolError:
                    break
        return Message(target, family, target.key, payload)

    def _other_agent(self, target: Target, agent: int) -> bytes:
        rng = self.rng
        msg = self.base(target.kind, agent)
        choice = int(rng.integers(3 if target.kind == "act" else 2))
        if choice == 0 or "id" not in msg:
            msg["tick"] = FAR + int(rng.integers(1000))  # far ahead of every reader
        elif choice == 1:
            msg["id"] = (agent + 1 + int(rng.integers(self.n - 1))) % self.n  # not the key's
        else:
            msg["tick"] = 0  # long past: a late act (a tx or eval of an old tick is taken)
        return msgpack.packb(msg)

    def _oversized(self, kind: str, agent: int) -> bytes:
        limit = protocol.SPECS[kind].max_size
        if limit > 1 << 20:
            msg = self.base("state", agent)
            msg.update(n=200_000)  # arrays that do not match: refused, whatever the reader
            return msgpack.packb(msg)
        msg = self.base(kind, agent)
        msg["padding"] = b"\0" * (limit + 1 - len(msgpack.packb(msg)))
        return msgpack.packb(msg)

    def _damaged(self, family: str, kind: str, agent: int) -> bytes:
        rng = self.rng
        msg = self.base(kind, agent)
        if family == "bytes":
            size = int(rng.integers(0, 65536 if rng.random() < 0.1 else 4096))
            return rng.bytes(size)
        if family == "truncated":
            data = msgpack.packb(msg)
            return data[:int(rng.integers(0, len(data)))]
        name = list(msg)[int(rng.integers(len(msg)))]
        if family == "wrong_type":
            msg[name] = [("x" * int(rng.integers(1, 300))), [1, "a", None], {"k": [1]}, None,
                         True, -(2**63), 2**64 - 1, b"\xff" * 9, -1.5][int(rng.integers(9))]
        elif family == "non_finite":
            bad = [float("nan"), float("inf"), float("-inf")][int(rng.integers(3))]
            floats = [k for k, v in msg.items() if isinstance(v, float)]
            arrays = [k for k in ("pos", "vel", "heading", "battery", "snr_db") if k in msg]
            if arrays and rng.random() < 0.5:
                name = arrays[int(rng.integers(len(arrays)))]
                values = np.frombuffer(msg[name], "<f8").copy()
                values[int(rng.integers(len(values)))] = bad
                msg[name] = values.tobytes()
            elif kind in ("act", "events") and rng.random() < 0.5:
                field = "thrust" if kind == "act" else "events"
                if kind == "act":
                    msg[field][int(rng.integers(3))] = bad
                else:
                    msg[field][0]["normal"][int(rng.integers(3))] = bad
            else:
                msg[floats[int(rng.integers(len(floats)))] if floats else name] = bad
        elif family == "huge_array":
            msg[name] = [0.0] * int(10 ** rng.uniform(3, 5))
        elif family == "deep":
            depth = int(10 ** rng.uniform(2, 5))
            return _with_deep(msg, name, depth)
        return msgpack.packb(msg)


def _with_deep(msg: dict, name: str, depth: int) -> bytes:
    """``msg`` packed with field ``name`` nested ``depth`` lists deep (packed by hand: msgpack's
    packer refuses to nest that deep itself)."""
    rest = {k: v for k, v in msg.items() if k != name}
    head = msgpack.packb(rest)
    count = len(rest) + 1
    prefix = bytes([0x80 | count]) if count < 16 else b"\xde" + count.to_bytes(2, "big")
    body = head[1:] if head[0] & 0xF0 == 0x80 else head[3:]
    return prefix + body + msgpack.packb(name) + b"\x91" * depth + b"\xc0"
