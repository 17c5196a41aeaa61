"""The world's two lanes (shoal.world.lanes): every row once, the same readings on one or two."""

from __future__ import annotations

from dataclasses import replace

import numba
import numpy as np
from test_sensors_world import make_world

from shoal.world import lanes
from shoal.world.runtime.sense_writer import packed_senses
from shoal.world.sensors import compute_sensors


@numba.njit(nogil=True)
def _mark(progress, lane, seen, work):
    q = lanes.first(progress, lane)
    while lanes.claim(progress, lane, q):
        s = 0.0
        for j in range(work):  # some work per row, so the lanes overlap
            s += np.sin(j * 1e-3 * q)
        seen[q, lane] += 1
        seen[q, 2] = s
        q = lanes.finished(progress, lane, q)


def test_both_lanes_do_every_row_and_meet_once_at_most_two_rows_by_both() -> None:
    rows = 2000
    lanes_seen = set()
    for _ in range(30):
        seen = np.zeros((rows, 3))
        progress = lanes.progress(rows)
        lanes.both(lambda lane, seen=seen, progress=progress: _mark(progress, lane, seen, 300),
                   rows)
        done = seen[:, 0] + seen[:, 1]
        assert (done >= 1).all()  # the caller returns only once every row is done
        # where the lanes met, at most two rows by both: when both finish a row at once,
        # each may read the other's progress before the other's store and take its row too
        assert (done == 2).sum() <= 2
        doubled = np.flatnonzero(done == 2)
        assert doubled.size < 2 or doubled[1] == doubled[0] + 1  # side by side
        lanes_seen.update(np.flatnonzero(seen[:, :2].sum(axis=0)).tolist())
    assert 0 in lanes_seen  # the caller always works (the helper may not wake in time)


def test_one_lane_when_switched_off_or_small(monkeypatch) -> None:
    for rows, mode in ((lanes.MIN_ROWS - 1, ""), (1000, "1")):
        monkeypatch.setenv("SHOAL_WORLD_LANES", mode)
        assert not lanes.enabled(rows)
        seen = np.zeros((rows, 3))
        progress = lanes.progress(rows)
        lanes.both(lambda lane, seen=seen, progress=progress: _mark(progress, lane, seen, 1), rows)
        assert seen[:, 0].tolist() == [1.0] * rows and not seen[:, 1].any()


def test_readings_and_messages_are_the_same_on_one_lane_or_two(monkeypatch) -> None:
    rng = np.random.default_rng(3)
    n = 600
    pos = np.c_[rng.uniform(60.0, 140.0, (n, 2)), rng.uniform(-30.0, -5.0, n)]
    model, state = make_world(pos.tolist(), noise=True,
                              agent_emitting=(np.arange(n) % 50 == 0).tolist())
    ids = list(range(n))
    got = {}
    for mode in ("", "1", ""):
        monkeypatch.setenv("SHOAL_WORLD_LANES", mode)
        readings = compute_sensors(model, state, np.random.default_rng(7))
        buffer, bounds = packed_senses(readings, ids, 3, 0.03)
        got[mode] = (readings.fields["sonar"], buffer.tobytes(), bounds.tolist())
    assert np.array_equal(got[""][0], got["1"][0], equal_nan=True)
    assert (got["1"][0] < model.sensors.sonar.max_range).any()  # echoes, not only silence
    assert got[""][1:] == got["1"][1:]


def test_a_launched_sensor_reads_and_draws_as_its_compute() -> None:
    """The sonar starts in the helper lane before the sensors ahead of it (``launch``); its
    readings, every other sensor's and the generator's state after are those of the sensors
    computed one after another."""
    rng = np.random.default_rng(5)
    n = 400
    pos = np.c_[rng.uniform(60.0, 140.0, (n, 2)), rng.uniform(-30.0, -5.0, n)]
    model, state = make_world(pos.tolist(), noise=True,
                              agent_emitting=(np.arange(n) % 40 == 0).tolist())
    plain = replace(model, sensors=replace(model.sensors, catalog=tuple(
        replace(s, launch=None) for s in model.sensors.catalog)))
    assert any(s.launch is not None for s in model.sensors.catalog)
    got = []
    for m in (model, plain):
        draws = np.random.default_rng(11)
        readings = compute_sensors(m, state, draws)
        got.append((readings, draws.bit_generator.state))
    (launched, after), (computed, after_plain) = got
    assert after == after_plain
    assert launched.fields.keys() == computed.fields.keys()
    for key, values in launched.fields.items():
        assert np.array_equal(values, computed.fields[key], equal_nan=True), key
    for key, values in launched.signal.items():
        assert np.array_equal(values, computed.signal[key]), key
