"""The world's fast paths give exactly what the general paths give (no timing asserted).

The act reader's are in tests/test_act_wire.py."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.protocol import decode, encode, encode_clock, encode_metrics, encode_state
from shoal.world.runtime.publish import state_message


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


def test_encode_metrics_bytes_with_non_finite_values_as_nil():
    values = {"alive": np.float64(49.0), "count": 3, "flag": True, "nan": float("nan"),
              "inf": np.float64("inf"), "none": None, "small": np.float32(0.25)}
    clean = {k: None if k in ("nan", "inf", "none") else float(v) for k, v in values.items()}
    data = encode_metrics(np.int64(7), np.float64(0.07), values)
    assert data == encode("metrics", {"v": 1, "tick": 7, "time": 0.07, "values": clean})
    assert decode("metrics", data)["values"] == clean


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
