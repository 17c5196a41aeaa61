"""The world's real sensor readings are valid `sense` messages with the documented keys."""

from dataclasses import replace

import numpy as np
import pytest

from shoal.protocol import decode, encode
from shoal.protocol.schema import SENSOR_FIELDS
from shoal.rng import stream
from shoal.scenarios import load, packaged
from shoal.world.actions import Actions
from shoal.world.build import build_initial_state, build_model
from shoal.world.sensors import compute_sensors
from shoal.world.step import step

# sensor name (a kind's suite entry) -> the keys it contributes (docs/sensors.md)
KEYS = {
    "battery": {"battery", "battery_j"},
    "compass": {"compass", "compass_pitch"},
    "collision": {"collision", "collision_normal"},
    "signal": {"signal_id", "signal_dir", "signal_strength"},
}


@pytest.mark.parametrize("name", packaged())
def test_every_agents_reading_decodes_as_a_sense_message(name):
    scenario = load(name)
    model = build_model(scenario)
    state = build_initial_state(model, scenario)
    rng = stream(scenario.simulation.seed, "world")
    n = model.num_agents
    none = Actions.none(n)
    emitters = np.array([k.emits_signal for k in model.bodies.kinds])[model.bodies.agent_kind]
    actions = replace(none, thrust=np.tile([0.5, 0.0, 0.2], (n, 1)), emit=emitters.copy(),
                      emit_set=np.ones(n, bool), present=np.ones(n, bool))
    detected = 0
    for _ in range(5):
        state = step(model, state, actions, rng)
    readings = compute_sensors(model, state, rng)
    for i, sensors in enumerate(readings.encode_all(range(n))):
        msg = decode("sense", encode("sense", {"id": i, "tick": state.tick,
                                         "time": state.time, "sensors": sensors}))
        assert msg["id"] == i and msg["tick"] == 5
        suite = model.bodies.kinds[int(model.bodies.agent_kind[i])].sensors
        expected = set().union(*(KEYS.get(s, {s}) for s in suite))
        assert set(msg["sensors"]) == expected
        assert set(msg["sensors"]) <= set(SENSOR_FIELDS)
        order = list(SENSOR_FIELDS)  # SPEC §4.3's table order, which the world writes
        assert list(msg["sensors"]) == sorted(msg["sensors"], key=order.index)
        detected += len(msg["sensors"].get("signal_id", ()))
    kinds = model.bodies.kinds
    if any(k.emits_signal for k in kinds) and any("signal" in k.sensors for k in kinds):
        assert detected > 0  # the emitters' signal reaches some receiver where there are both
