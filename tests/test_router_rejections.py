"""The router's ``rejected`` events name an agent only when the key's id is one (SPEC §6)."""

import msgpack
import numpy as np

from shoal import protocol
from shoal.router.config import ChannelConfig
from shoal.router.core import RouterCore
from shoal.router.los import LineOfSight
from shoal.world.terrain import Terrain


def core() -> RouterCore:
    terrain = Terrain(heights=np.full((9, 9), -200.0), origin=(0.0, 0.0), spacing=(1000.0, 1000.0))
    return RouterCore(ChannelConfig.from_config({"model": "acoustic"}, where="w"), seed=1,
                      los=LineOfSight.from_terrain(terrain))


def state(t: int) -> dict:
    pos = np.array([[0.0, 0, -50], [1500.0, 0, -50]])
    return {"tick": t, "time": t * 0.5, "n": 2, "pos": protocol.pack_array(pos, "<f8"),
            "alive": protocol.pack_array(np.ones(2), "u1")}


def test_a_tx_on_an_unknown_id_is_a_rejected_event_without_an_id():
    """A ``tx/99999`` once made the router put ``rejected {id: 99999}`` on world/events, and
    the analyzer (which checks every event's id against the scenario) dropped the router's
    whole events message with it, its ``links`` counts too (found by bench/fuzz.py)."""
    router = core()
    router.on_state(state(0))
    tx = msgpack.packb({"v": 1, "id": 99999, "frame": 1, "medium": "acoustic", "dst": -1,
                        "data": b"x"})
    out = router.on_tx("s/tx/99999", 99999, tx)
    assert out.errors == []  # nobody to tell
    known = router.on_tx("s/tx/1", 1, msgpack.packb({"v": 1, "id": 0, "frame": 1,
                                                      "medium": "acoustic", "dst": -1,
                                                      "data": b"x"}))
    assert [agent for agent, _ in known.errors] == [1]
    events = router.on_state(state(1)).events["events"]
    rejected = [e for e in events if e["type"] == "rejected"]
    assert [e.get("id") for e in rejected] == [None, 1]
    assert rejected[0]["reason"].startswith("tx.id: unknown agent 99999")
