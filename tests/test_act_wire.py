"""The act reader straight from the bytes (world/runtime/act_wire.py) against the general path.

Every message, alone and in batches, must leave the inbox exactly as the general path alone
(decode_act + validate_action) leaves it: the same actions, the same error replies, events and
counters, the same arrivals at the gate; and the common acts must take the fast path.
"""

from __future__ import annotations

import itertools
import random

import msgpack
import numpy as np
import pytest

from shoal.protocol import keys
from shoal.world.runtime.ingress import ActInbox, Rejections

N = 5
TICK = 7
KEY = "shoal/t/act/"
VALUES = [0.0, -0.0, 1.0, -1.0, 0.5, 1.5, -2.0, 1e300, float("nan"), float("inf")]
BODIES = [
    {},
    {"thrust": [0.1, -0.2, 0.3]},
    {"thrust": [1, 0, 0]},
    {"thrust": [0.1, 0.2, 0.3], "fins": [0.5, -1.0], "emit": True, "dock": 2},
    {"fins": [2.0, 0.0]},
    {"emit": False, "dock": -1},
    {"dock": 4}, {"dock": 5}, {"dock": -2}, {"dock": 200}, {"dock": True},
    {"thrust": None, "fins": None, "emit": None, "dock": None},
    {"thrust": [1.0000001, 0.0, 0.0]},
    {"thrust": [0.1, 0.2]}, {"thrust": [0.1, 0.2, 0.3, 0.4]}, {"thrust": [True, 0.0, 0.0]},
    {"fins": "left"}, {"emit": 1}, {"emit": "yes"},
    {"thrust": [0.1, 0.2, 0.3], "sonar": True},
    {"sonar_ping": True}, {"sonar_ping": False, "sonar_steer": [0.5, -0.25]},
    {"thrust": [0.1, 0.2, 0.3], "sonar_steer": [2.0, 0.0]}, {"sonar_ping": 1},
    {"thrust": [0.1, 0.2, 0.3], "skim": True}, {"skim": False, "disperse": True},
    {"disperse": 1},
]


def act(agent_id=1, tick=TICK, **body) -> dict:
    return {"v": 1, "id": agent_id, "tick": tick, **body}


def encodings(msg: dict):
    """The message as several senders could write it."""
    yield msgpack.packb(msg)
    yield msgpack.packb(msg, use_single_float=True)
    items = list(msg.items())
    random.Random(len(items)).shuffle(items)
    yield msgpack.packb(dict(items))


def raw_cases():
    """Hand-written bytes the codec reads in ways a reader may get wrong."""
    base = msgpack.packb(act(thrust=[0.1, 0.2, 0.3]))
    yield base + b"\x00"  # trailing byte
    yield base[:-3]  # truncated
    yield b""
    yield b"\xc1garbage"
    yield b"\xde\x00\x04" + base[1:]  # the same map with a map16 header
    yield b"\x84\xa1v\x01\xa2id\x01\xa4tick\x07\xa4tick\x07"  # a duplicate key
    yield b"\x83\xa1v\x01\xa2id\xd0\x01\xa4tick\x07"  # id as a signed int8
    yield b"\x83\xa1v\xcc\x01\xa2id\x01\xa4tick\x07"  # v as a uint8
    yield b"\x83\xa1v\x01\xa2id\x01\xa4tick\xcf\x80" + bytes(7)  # tick >= 2**63
    yield b"\x82\xa1v\x01\xa2id\x01"  # no tick
    yield b"\x83\xa1v\x01\xa2id\x01\xa4tick"  # a key without a value
    yield b"\x84\xa1v\x01\xa2id\x01\xa4tick\x07\xa4dock\xcc\x03"  # dock as a uint8
    yield b"\x84\xa1v\x01\xa2id\x01\xa4tick\x07\xa4dock\xff"  # dock -1 as a fixint


def cases():
    for body in BODIES:
        yield from encodings(act(**body))
    for agent_id, tick in [(1, 6), (1, 8), (2, 7), (3, 7), (1, 300), (1, 70000), (1, 2**40)]:
        yield msgpack.packb(act(agent_id, tick, thrust=[0.1, 0.0, 0.0]))
    yield msgpack.packb({**act(), "v": 2})
    yield msgpack.packb({"id": 1, "tick": TICK})
    yield from raw_cases()


class Box:
    """An inbox with what it told the outside world."""

    def __init__(self, tick: int = TICK) -> None:
        self.replies: list[tuple[int, dict]] = []
        self.arrivals: list[tuple[int, int]] = []
        self.rej = Rejections(N, lambda i, m: self.replies.append((i, m)))
        live = np.ones(N, dtype=np.uint8)
        live[3] = 0
        self.inbox = ActInbox(N, self.rej, live,
                              lambda ids, t: self.arrivals.extend((i, t) for i in ids),
                              act_prefix=KEY)
        self.inbox.open_tick(tick)

    def outcome(self):
        a = self.inbox.take(TICK + 1)
        arrays = tuple(np.asarray(getattr(a, name)).tolist() for name in
                       ("thrust", "fins", "emit", "emit_set", "dock", "present",
                                    "sonar_ping", "sonar_set", "sonar_steer", "skim",
                                    "disperse"))
        return (arrays, self.replies, self.rej.take_events(), self.arrivals, self.rej.total,
                self.inbox.accepted, self.inbox.late)


def general(messages: list[tuple[str, bytes]]):
    box = Box()
    for key, data in messages:
        box.inbox._receive_one(key, data)  # the general path alone
    return box.outcome()


def batched(messages: list[tuple[str, bytes]]):
    box = Box()
    box.inbox.receive_many([k for k, _ in messages], [d for _, d in messages])
    return box.outcome()


def packed(messages: list[tuple[str, bytes]]):
    """The batch as the native intake hands it over (``_native.WorldLink.take_acts``)."""
    box = Box()
    ids = [keys.id_or_none(key, "act") for key, _ in messages]
    ids = [-1 if i is None or i >= N else i for i in ids]
    ends = np.cumsum([len(d) for _, d in messages]).astype(np.int64)
    odd = [(k, key) for k, (key, _) in enumerate(messages) if ids[k] < 0]
    box.inbox.receive_packed(b"".join(d for _, d in messages), ends.tobytes(),
                             np.array(ids, np.int64).tobytes(), odd)
    return box.outcome()


def key_of(data: bytes) -> str:
    try:
        ident = msgpack.unpackb(data).get("id", 1)
    except Exception:  # noqa: BLE001 - a broken payload: any agent's key
        ident = 1
    return KEY + str(ident if type(ident) is int and 0 <= ident < 10 else 1)


@pytest.mark.parametrize("data", list(cases()))
def test_one_message_as_the_general_path(data):
    messages = [(key_of(data), data)]
    assert batched(messages) == general(messages)


def test_a_grid_of_values_as_the_general_path_and_only_the_clean_ones_fast():
    slow = []
    for a, b, c in itertools.product(VALUES, repeat=3):
        messages = [(KEY + "1", msgpack.packb(act(thrust=[a, b, c], fins=[c, a])))]
        box = Box()
        general_path = box.inbox._receive_one
        box.inbox._receive_one = (lambda key, data, inner=general_path:
                                  (slow.append(data), inner(key, data)))
        box.inbox.receive_many([messages[0][0]], [messages[0][1]])
        assert box.outcome() == general(messages), (a, b, c)
    clean = sum(all(-1.0 <= x <= 1.0 for x in values)
                for values in itertools.product(VALUES, repeat=3))
    assert len(slow) == len(VALUES) ** 3 - clean


def test_a_mixed_batch_as_the_general_path_one_by_one():
    rng = random.Random(3)
    pool = list(cases())
    pool += [msgpack.packb(act(i, thrust=[0.1 * i, 0.0, -0.5])) for i in range(N)]
    for _ in range(40):
        sample = rng.sample(pool, 25)
        messages = [(key_of(d), d) for d in sample]
        messages += [(KEY + "9", sample[0]), (KEY + "01", sample[1])]  # no such agent keys
        rng.shuffle(messages)
        assert batched(messages) == general(messages)
        assert packed(messages) == general(messages)


def test_the_latest_act_of_a_tick_wins_across_both_paths():
    fast = msgpack.packb(act(thrust=[0.5, 0.0, 0.0]))
    clipped = msgpack.packb(act(thrust=[2.0, 0.0, 0.0]))
    sonar = msgpack.packb(act(sonar_ping=True, sonar_steer=[0.5, 0.5]))
    for order in ([fast, clipped], [clipped, fast], [fast, clipped, fast], [sonar, fast],
                  [fast, sonar]):
        messages = [(KEY + "1", d) for d in order]
        assert batched(messages) == general(messages)


def test_common_acts_take_the_fast_path(monkeypatch):
    box = Box()
    monkeypatch.setattr(box.inbox, "_receive_one", lambda key, data: pytest.fail(key))
    python_sdk = msgpack.packb(act(1, thrust=[0.1, -0.2, 0.3], fins=[0.5, -1.0], emit=True))
    rust_sdk = msgpack.packb(act(2, thrust=[0.0, 0.0, 1.0], dock=-1))
    bare = msgpack.packb(act(4))
    box.inbox.receive_many([KEY + "1", KEY + "2", KEY + "4"], [python_sdk, rust_sdk, bare])
    actions = box.inbox.take(TICK + 1)
    assert actions.present.tolist() == [False, True, True, False, True]
    assert actions.thrust[1].tolist() == [0.1, -0.2, 0.3] and actions.emit[1]
    assert actions.fins[1].tolist() == [0.5, -1.0] and not actions.emit_set[2]
    assert box.arrivals == [(1, TICK), (2, TICK), (4, TICK)]
