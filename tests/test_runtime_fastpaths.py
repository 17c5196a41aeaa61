"""The world's fast paths give exactly what the general paths give (no timing asserted)."""

from __future__ import annotations

import itertools

import msgpack
import numpy as np
import pytest

from shoal.protocol import decode_act, encode, encode_clock, encode_state
from shoal.world.actions import validate_action
from shoal.world.runtime.ingress import _in_range
from shoal.world.runtime.publish import state_message

VALUES = [0.0, -0.0, 1.0, -1.0, 0.5, 1.5, -2.0, 1e300]
ACTS = [
    {},
    {"thrust": [0.1, -0.2, 0.3]},
    {"thrust": [1, 0, 0]},
    {"thrust": [0.1, 0.2, 0.3], "fins": [0.5, -1.0], "emit": True, "dock": 2},
    {"fins": [2.0, 0.0]},
    {"emit": False, "dock": -1},
    {"dock": 5},
    {"dock": 4},
    {"thrust": [1.0000001, 0.0, 0.0]},
]


def _cases():
    yield from ACTS
    for a, b, c in itertools.product(VALUES, repeat=3):
        yield {"thrust": [a, b, c], "fins": [c, a]}


@pytest.mark.parametrize("n", [1, 5])
def test_in_range_agrees_with_validate_action(n):
    for body in _cases():
        msg = decode_act(msgpack.packb({"v": 1, "id": 0, "tick": 3, **body}))
        fast = _in_range(msg, n)
        fields, problems = validate_action(msg, n)
        if fast is not None:
            assert (fast, []) == (fields, problems), body


def test_in_range_takes_the_common_case():
    msg = decode_act(msgpack.packb({"v": 1, "id": 0, "tick": 3, "thrust": [0.1, 0.2, 0.3],
                                    "fins": [0.0, 0.5], "emit": True}))
    assert _in_range(msg, 2) == validate_action(msg, 2)[0]


@pytest.mark.parametrize(("tick", "time", "dt", "mode", "running"), [
    (0, 0.0, 0.01, "lockstep", True), (12345, 123.45, 0.01, "realtime", False),
    (2**40, 1e9, 0.5, "lockstep", False)])
def test_encode_clock_bytes(tick, time, dt, mode, running):
    msg = {"v": 1, "tick": tick, "time": time, "dt": dt, "mode": mode, "running": running}
    assert encode_clock(tick, time, dt, mode, running) == encode("clock", msg)


@pytest.mark.parametrize("extras", [(), ("droplets",), ("droplets", "slick")])
def test_encode_state_bytes(extras):
    rng = np.random.default_rng(1)
    n = 7
    arrays = {"kind": np.arange(n, dtype=np.int64) % 2, "pos": rng.normal(size=(n, 3)),
              "vel": rng.normal(size=(n, 3)), "heading": rng.normal(size=n),
              "battery": rng.random(n), "alive": rng.random(n) > 0.5,
              "emitting": rng.random(n) > 0.5, "droplets": None, "slick": None}
    for name in extras:
        arrays[name] = rng.normal(size=(4, 3))
    msg = state_message(9, 0.09, ("explorer", "supporter"), arrays)
    assert encode_state(msg) == encode("state", msg)


def test_waker_fires_for_an_earlier_deadline_after_a_later_one():
    import threading
    import time

    from shoal.world.runtime.clock import Waker

    fired = threading.Event()
    waker = Waker(fired.set)
    try:
        waker.arm(time.perf_counter() + 1000.0)
        waker.disarm()
        waker.arm(time.perf_counter() + 1000.0)  # the watchdog sleeps towards this one
        waker.arm(time.perf_counter() + 0.01)  # earlier: it must be told
        assert fired.wait(30.0)
        fired.clear()
        waker.disarm()
        waker.arm(time.perf_counter())  # due at once, after a disarm
        assert fired.wait(30.0)
    finally:
        waker.close()
