"""The world's two lanes (shoal.world.lanes): every item once, errors raised, the same readings."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.world import lanes
from shoal.world.runtime.sense_writer import packed_senses
from shoal.world.sensors import compute_sensors


def test_share_covers_every_item_once_in_pieces() -> None:
    seen = np.zeros(1000, np.int64)
    threads = set()

    def fn(a: int, b: int) -> None:
        seen[a:b] += 1
        threads.add(threading.current_thread().name)

    for _ in range(20):
        lanes.share(fn, 1000)
    assert seen.tolist() == [20] * 1000
    assert "MainThread" in threads  # the caller always works (the helper may not wake in time)


def test_share_runs_small_or_single_lane_jobs_in_one_call(monkeypatch) -> None:
    calls = []
    lanes.share(lambda a, b: calls.append((a, b)), lanes.MIN_ITEMS - 1)
    monkeypatch.setenv("SHOAL_WORLD_LANES", "1")
    assert not lanes.enabled()
    lanes.share(lambda a, b: calls.append((a, b)), 1000)
    lanes.share(lambda a, b: calls.append((a, b)), 0)
    assert calls == [(0, lanes.MIN_ITEMS - 1), (0, 1000)]


def test_an_error_in_either_lane_reaches_the_caller() -> None:
    def fn(a: int, b: int) -> None:
        if b == 1000 or a == 0:  # the last piece (the helper's first) and the caller's first
            raise ValueError(f"piece {a}..{b}")

    for _ in range(5):
        with pytest.raises(ValueError, match="piece"):
            lanes.share(fn, 1000)
    lanes.share(lambda a, b: None, 1000)  # the helper still serves later jobs


def test_readings_and_messages_are_the_same_on_one_lane_or_two(monkeypatch) -> None:
    rng = np.random.default_rng(3)
    n = 600
    pos = np.c_[rng.uniform(60.0, 140.0, (n, 2)), rng.uniform(-30.0, -5.0, n)]
    model, state = make_world(pos.tolist(), noise=True,
                              agent_emitting=(np.arange(n) % 50 == 0).tolist())
    ids = list(range(n))
    got = {}
    for mode in ("", "1"):
        monkeypatch.setenv("SHOAL_WORLD_LANES", mode)
        readings = compute_sensors(model, state, np.random.default_rng(7))
        buffer, bounds = packed_senses(readings, ids, 3, 0.03)
        got[mode] = (readings.fields["sonar"], buffer.tobytes(), bounds.tolist())
    assert np.array_equal(got[""][0], got["1"][0], equal_nan=True)
    assert (got["1"][0] < model.sensors.sonar.max_range).any()  # echoes, not only silence
    assert got[""][1:] == got["1"][1:]
