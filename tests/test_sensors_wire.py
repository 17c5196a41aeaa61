"""Sense messages packed from the arrays are the reference encoder's bytes, exactly.

The reference is the protocol's generic codec, ``protocol.encode("sense", ...)`` of
``readings.for_agent(id)`` (the per-agent dict, validated and packed); worlds of every sensor,
noise and dropouts on, several emitters and kinds (one with no sensors at all), dead agents, odd
id orders and a sensor from outside the package.
"""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from test_sensors_world import ALL, make_world

from shoal.protocol import encode
from shoal.world.runtime.sense_writer import sense_messages
from shoal.world.sensors import compute_sensors

KINDS = {
    "explorer": {"sensors": list(ALL)},
    "supporter": {"sensors": ["pressure", "compass", "battery", "accelerometer", "collision",
                              "sonar", "signal"]},
    "node": {"mobile": False, "anchored": True, "sensors": []},
}
DROPOUTS = {name: {"dropout": 0.3} for name in ("pressure", "temperature", "compass", "flow",
                                                 "accelerometer", "battery", "sonar")}


def reference(readings, ids, tick, time):
    return [encode("sense", {"id": i, "tick": tick, "time": time, "sensors": r})
            for i, r in zip(ids, readings.encode_all(ids), strict=True)]


@pytest.mark.parametrize("seed", range(6))
def test_packed_messages_equal_the_reference_bytes(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 40))
    pos = np.column_stack([rng.uniform(100, 140, n), rng.uniform(100, 140, n),
                           rng.uniform(-48, -0.5, n)])
    kinds = rng.choice(["explorer", "supporter", "node"], n, p=[0.2, 0.7, 0.1]).tolist()
    model, state = make_world(pos, kinds=KINDS, agent_kinds=kinds, noise=True,
                              sensors=DROPOUTS, agent_emitting=rng.random(n) < 0.3,
                              heading=rng.uniform(-3, 3, n), alive=rng.random(n) < 0.9)
    readings = compute_sensors(model, state, rng)
    alive = np.flatnonzero(state.bodies.agent_alive).tolist()
    ids = rng.permutation(alive).tolist()
    tick = int(rng.choice([0, 5, 127, 128, 300, 70_000, 2**33]))
    time = tick * 0.01
    packed = sense_messages(readings, ids, tick, time)
    assert packed == reference(readings, ids, tick, time)
    assert any(msgpack.unpackb(b)["sensors"].get("pressure", 0) is None for b in packed) \
        or n < 10  # dropouts really were written as nil


def test_many_emitters_and_large_ids_use_the_wider_headers():
    n = 300  # ids above 255 and signal lists longer than 15
    rng = np.random.default_rng(3)
    pos = np.column_stack([rng.uniform(100, 110, n), rng.uniform(100, 110, n),
                           np.full(n, -20.0)])
    model, state = make_world(pos, kinds=KINDS, agent_kinds=["supporter"] * n,
                              agent_emitting=np.arange(n) % 15 == 0)
    readings = compute_sensors(model, state, rng)
    ids = list(range(n))
    packed = sense_messages(readings, ids, 65_536, 655.36)
    assert packed == reference(readings, ids, 65_536, 655.36)
    assert max(len(msgpack.unpackb(b)["sensors"]["signal_id"]) for b in packed) >= 16


def test_no_agents_and_unsupported_values_fall_back():
    model, state = make_world([[10.0, 10.0, -10.0]] * 2)
    readings = compute_sensors(model, state, np.random.default_rng(0))
    assert sense_messages(readings, [], 1, 0.01) == []
    fields = dict(readings.fields)
    fields["pressure"] = fields["pressure"].astype(np.float32)  # not a type the pass writes
    odd = type(readings)(readings.tick, readings.time, readings.agent_kind,
                         readings.kind_suites, readings.computed, fields, readings.signal)
    assert sense_messages(odd, [1, 0], 1, 0.01) == reference(odd, [1, 0], 1, 0.01)


def test_a_sensor_from_outside_the_package_is_packed_like_the_reference():
    rng = np.random.default_rng(7)
    n = 12
    pos = np.column_stack([rng.uniform(100, 140, n), rng.uniform(100, 140, n),
                           rng.uniform(-48, -0.5, n)])
    kinds = {"auv": {"sensors": ["pressure", "turbidity", "signal"]},
             "node": {"sensors": ["turbidity"]}}
    sensors = {"turbidity": {"use": "turbidity_sensor:SENSOR", "dropout": 0.2}}
    model, state = make_world(pos, kinds=kinds, agent_kinds=["auv"] * 8 + ["node"] * 4,
                              noise=True, sensors=sensors, agent_emitting=rng.random(n) < 0.3)
    readings = compute_sensors(model, state, rng)
    ids = rng.permutation(n).tolist()
    packed = sense_messages(readings, ids, 9, 0.09)
    assert packed == reference(readings, ids, 9, 0.09)
    first = msgpack.unpackb(packed[ids.index(0)])["sensors"]
    assert list(first) == ["pressure", "turbidity", "signal_id", "signal_dir",
                           "signal_strength"]


def test_an_id_beyond_the_readings_is_named():
    model, state = make_world([[100.0, 100.0, -20.0], [110.0, 100.0, -20.0]])
    readings = compute_sensors(model, state, np.random.default_rng(0))
    with pytest.raises(ValueError, match="agent id 2 is not one of the 2 agents"):
        sense_messages(readings, [0, 2], 1, 0.01)
    ids = np.array([1, 0])  # an id array needs no list
    assert sense_messages(readings, ids, 1, 0.01) == reference(readings, [1, 0], 1, 0.01)
