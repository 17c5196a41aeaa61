"""A hostile peer for the integration tests: the messages one forged or buggy peer can put.

Every payload here is one of the findings of issue 17 (an outside attacker's test against a
running simulation): each once killed, froze or stopped some role. The tests put them on a
running world, router, analyzer and SDK agents and check that nothing changes.
"""

from __future__ import annotations

import time

import msgpack
import numpy as np
import zenoh

from shoal import protocol
from shoal.world.runtime.publish import state_message

FORGED_TICK = 2**62
KINDS = ["explorer", "supporter", "tender"]


def state_payload(tick: int, n: int, pos: np.ndarray | None = None) -> bytes:
    """A ``world/state`` that decodes per SPEC (byte counts match ``n``)."""
    arrays = {
        "kind": np.ones(n, dtype=np.int16), "pos": np.zeros((n, 3)) if pos is None else pos,
        "vel": np.zeros((n, 3)), "heading": np.zeros(n), "battery": np.full(n, 1e5),
        "alive": np.ones(n, dtype=np.uint8), "emitting": np.zeros(n, dtype=np.uint8),
    }
    return protocol.encode("state", state_message(tick, 1.0, KINDS, arrays))


def sense_payload(agent_id: int, tick: int) -> bytes:
    return protocol.encode("sense", {"id": agent_id, "tick": tick, "time": 0.5,
                                     "sensors": {"pressure": 5.0}})


class HostilePeer:
    """A Zenoh session in the test process that puts what a buggy peer would."""

    def __init__(self, session: zenoh.Session, sim: str, n_agents: int) -> None:
        self.session = session
        self.p = f"shoal/{sim}"
        self.n = n_agents
        self.sent = 0

    def put(self, key: str, payload: bytes) -> None:
        # BLOCK: a forged message dropped on the way would prove nothing
        self.session.put(f"{self.p}/{key}", payload,
                         congestion_control=zenoh.CongestionControl.BLOCK)
        self.sent += 1

    def fake_tokens(self) -> None:
        """``alive/07`` killed agent 7, ``alive/٠`` agent 0: declared and removed."""
        liveliness = self.session.liveliness()
        tokens = [liveliness.declare_token(f"{self.p}/alive/{tail}")
                  for tail in ("07", "\u0660", "00", "\uff17", "0x7")]
        time.sleep(0.3)
        for token in tokens:
            token.undeclare()
        self.sent += len(tokens)

    def forged_senses(self) -> None:
        self.put("sense/3", sense_payload(3, FORGED_TICK))  # once stalled the whole world
        self.put("sense/1", msgpack.packb(7))  # once an AttributeError in agent 1

    def forged_states(self, tick: int) -> None:
        self.put("world/state", state_payload(FORGED_TICK, self.n))  # froze analyzer, router
        self.put("world/state", state_payload(tick + 1, 200_000))  # crashed the analyzer
        nan = np.full((self.n, 3), np.nan)
        self.put("world/state", state_payload(tick + 1, self.n, nan))  # NaN in the run log
        self.put("world/clock", msgpack.packb({"v": 1, "tick": FORGED_TICK, "time": 1.0,
                                               "dt": 0.01, "mode": "lockstep",
                                               "running": True}))

    def stop_event(self, tick: int) -> None:
        """Once stopped every SDK agent while the world ran on."""
        self.put("world/events", protocol.encode("events", {
            "v": 1, "tick": tick, "time": 1.0,
            "events": [{"type": "stop", "cycles": 1, "deadline_misses": 0,
                        "lockstep_timeouts": 0}]}))

    def evals(self) -> None:
        """A malformed eval of agent 3 (answered on error/3), unknown ids (once stored)."""
        self.put("eval/3", msgpack.packb({"v": 1, "id": 3, "tick": "soon", "params": {}}))
        for i in range(200):
            self.put(f"eval/{1000 + i}", msgpack.packb({"v": 1, "id": 1000 + i, "tick": 1,
                                                        "params": {f"p{i}": 1.0}}))

    def join_without_token(self, slot: int) -> dict:
        """Join ``slot`` and never declare its token (once revived a dead body)."""
        return self.join({"v": 1, "kind": "supporter", "id": slot})

    def join(self, request: dict) -> dict:
        payload = msgpack.packb(request)
        for reply in self.session.get(f"{self.p}/world/join", payload=payload, timeout=3.0):
            if reply.ok is not None:
                return msgpack.unpackb(reply.ok.payload.to_bytes())
        return {}


def sdk_agents(endpoint: str, sim: str, kind: str, first: int, count: int) -> list[str]:
    """``shoal agent`` arguments hosting ``first..first+count-1`` with the KnownThrust probe."""
    return ["-m", "shoal.cli", "agent", kind, "--id", str(first), "--count", str(count),
            "--behaviour", "known_thrust:KnownThrust", "--eval-interval", "0",
            "--connect", endpoint, "--sim", sim]


def wait_world(watcher, world, timeout: float = 60.0) -> None:
    """Until the world answers ``world/ctl`` (its subscriptions are then in place)."""
    deadline = time.monotonic() + timeout
    while not watcher.ctl({"cmd": "status"}, timeout=1.0).get("ok"):
        assert time.monotonic() < deadline, "the world never answered world/ctl"
        assert world.poll() is None, "the world exited"
        time.sleep(0.1)


def wait_logs(folder, needles: dict[str, str], timeout: float = 120.0) -> None:
    """Until each ``<folder>/<name>.log`` holds its needle (a role saying it is ready)."""
    for name, needle in needles.items():
        deadline = time.monotonic() + timeout
        while needle not in (folder / f"{name}.log").read_text():
            assert time.monotonic() < deadline, f"the {name} never got ready"
            time.sleep(0.1)
