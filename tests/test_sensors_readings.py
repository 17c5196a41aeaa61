"""Per-kind suites, only carried sensors computed, and the per-agent dict layout."""

from __future__ import annotations

import math
from dataclasses import replace

import msgpack
import numpy as np
import pytest
from test_sensors_world import ALL, make_world

from shoal.world.sensors import READING_KEYS, compute_sensors

KINDS = {
    "explorer": {"sensors": ["pressure", "compass", "sonar"]},
    "supporter": {"sensors": ["pressure", "signal", "battery", "collision"]},
    "node": {"mobile": False, "anchored": True, "sensors": []},
}


def plain(value: object) -> bool:
    if value is None or type(value) in (float, int, bool):
        return True
    if type(value) is list:
        return all(plain(v) for v in value)
    return False


def test_each_agent_gets_only_its_kinds_keys_as_plain_python_values() -> None:
    pos = [[10.0, 10.0, -10.0], [20.0, 10.0, -10.0], [30.0, 10.0, -49.0]]
    model, state = make_world(pos, kinds=KINDS, agent_kinds=["explorer", "supporter", "node"],
                              agent_emitting=[True, False, False], noise=True)
    readings = compute_sensors(model, state, np.random.default_rng(0))
    explorer, supporter, node = (readings.for_agent(i) for i in range(3))
    assert list(explorer) == ["pressure", "compass", "compass_pitch", "sonar"]
    assert list(supporter) == ["pressure", "battery", "battery_j", "collision",
                               "collision_normal", "signal_id", "signal_dir",
                               "signal_strength"]
    assert node == {}
    for reading in (explorer, supporter):
        assert all(plain(v) for v in reading.values()), reading
        msgpack.unpackb(msgpack.packb(reading))  # msgpack-ready
    assert supporter["signal_id"] == [0]
    assert readings.encode_all([2, 0, 1]) == [node, explorer, supporter]


def test_only_sensors_some_alive_agent_carries_are_computed() -> None:
    calls: dict[str, int] = {}

    def counted(sensor):
        def compute(model, state, rng):
            calls[sensor.name] = calls.get(sensor.name, 0) + 1
            return sensor.compute(model, state, rng)
        return replace(sensor, compute=compute)

    pos = [[10.0, 10.0, -10.0], [20.0, 10.0, -10.0], [30.0, 10.0, -49.0]]
    # the only explorer (the one kind with sonar and compass) is dead
    model, state = make_world(pos, kinds=KINDS, agent_kinds=["explorer", "supporter", "node"],
                              alive=[False, True, True])
    sensors = replace(model.sensors, catalog=tuple(map(counted, model.sensors.catalog)))
    readings = compute_sensors(replace(model, sensors=sensors), state, np.random.default_rng(0))
    assert readings.computed == {"pressure", "signal", "battery", "collision"}
    assert set(calls) == {"pressure", "signal", "battery", "collision"}
    assert all(count == 1 for count in calls.values())
    assert "sonar" not in readings.fields and "compass" not in readings.fields
    assert list(readings.for_agent(0)) == ["pressure"]  # a dead explorer: what was computed


def test_a_kind_without_a_sensor_does_not_get_it() -> None:
    model, state = make_world([[10.0, 10.0, -10.0]] * 2, kinds=KINDS,
                              agent_kinds=["explorer", "supporter"])
    readings = compute_sensors(model, state, np.random.default_rng(0))
    assert "sonar" in readings.for_agent(0) and "sonar" not in readings.for_agent(1)
    assert "signal_id" in readings.for_agent(1) and "signal_id" not in readings.for_agent(0)


def test_every_sensor_key_appears_for_a_kind_carrying_everything() -> None:
    model, state = make_world([[10.0, 10.0, -10.0]])
    reading = compute_sensors(model, state, np.random.default_rng(0)).for_agent(0)
    assert list(reading) == [k for name in ALL for k in READING_KEYS[name]]
    assert len(reading["sonar"]) == model.sensors.sonar.beams.shape[0]
    assert len(reading["flow"]) == 3 and len(reading["collision_normal"]) == 3


def test_dropped_readings_are_none() -> None:
    model, state = make_world([[10.0, 10.0, -10.0]] * 200,
                              sensors={"pressure": {"dropout": 0.5}, "flow": {"dropout": 0.5}},
                              noise=True)
    out = compute_sensors(model, state, np.random.default_rng(3)).encode_all(range(200))
    pressures = [o["pressure"] for o in out]
    flows = [o["flow"] for o in out]
    assert any(p is None for p in pressures) and any(p is not None for p in pressures)
    assert any(f is None for f in flows) and all(f is None or len(f) == 3 for f in flows)


def test_signal_padded_matches_the_per_agent_lists() -> None:
    pos = np.array([[100.0, 100.0, -20.0], [110.0, 100.0, -20.0], [100.0, 115.0, -20.0],
                    [90.0, 90.0, -25.0]])
    model, state = make_world(pos, agent_emitting=[True, False, True, False],
                              heading=[0.0, math.pi, 0.5, -1.0],
                              sensors={"signal": {"range_scale": 1e9}})
    readings = compute_sensors(model, state, np.random.default_rng(0))
    emitters, mask, direction, strength = readings.signal_padded()
    assert emitters.tolist() == [0, 2]
    for i, reading in enumerate(readings.encode_all(range(4))):
        cols = [int(np.searchsorted(emitters, e)) for e in reading["signal_id"]]
        assert mask[i].sum() == len(cols)
        listed = np.array(reading["signal_dir"]).reshape(-1, 3)
        np.testing.assert_allclose(direction[i, cols], listed)
        np.testing.assert_allclose(strength[i, cols], reading["signal_strength"])
    assert readings.for_agent(1)["signal_dir"][0] == pytest.approx([1.0, 0.0, 0.0])  # heading west


def test_agents_that_do_not_carry_the_signal_are_not_receivers() -> None:
    pos = [[10.0, 10.0, -10.0], [20.0, 10.0, -10.0], [30.0, 10.0, -10.0]]
    model, state = make_world(pos, kinds=KINDS, agent_kinds=["explorer", "supporter", "explorer"],
                              agent_emitting=[False, True, True],
                              sensors={"signal": {"range_scale": 1e9}})
    readings = compute_sensors(model, state, np.random.default_rng(0))
    assert readings.signal["signal_receiver"].tolist() == [1]
    assert readings.signal["signal_emitter"].tolist() == [2]
