"""Sensors on the default scenario's real model, through a physics step and the protocol codec."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shoal import protocol
from shoal.rng import stream
from shoal.scenarios import load
from shoal.world.actions import Actions
from shoal.world.build import build_initial_state, build_model
from shoal.world.sensors import READING_KEYS, SENSOR_NAMES, compute_sensors
from shoal.world.step import step


def test_default_scenario_readings_follow_each_kind_and_pass_the_protocol_codec() -> None:
    scenario = load()
    model = build_model(scenario)
    state = build_initial_state(model, scenario, stream(1, "placement"))
    emitting = state.bodies.agent_emitting.copy()
    emitting[0] = True  # the Explorer emits
    state = replace(state, bodies=replace(state.bodies, agent_emitting=emitting))
    for _ in range(3):
        state = step(model, state, Actions.none(model.num_agents), stream(1, "world"))
    readings = compute_sensors(model, state, stream(1, "sensors"))
    out = readings.encode_all(range(model.num_agents))
    kinds = model.bodies.kinds
    for i, reading in enumerate(out):
        kind = kinds[int(model.bodies.agent_kind[i])]
        expected = [key for name in SENSOR_NAMES if name in kind.sensors
                    for key in READING_KEYS[name]]
        assert list(reading) == expected
        data = protocol.encode("sense", {"v": 1, "id": i, "tick": readings.tick,
                                         "time": readings.time, "sensors": reading})
        assert protocol.decode("sense", data)["sensors"] == reading
    supporters = [o for i, o in enumerate(out) if kinds[int(model.bodies.agent_kind[i])].name
                  == "supporter"]
    # the Explorer (id 0) is within 80 m of every supporter in a 128 m box: most hear it
    heard = sum(o["signal_id"] == [0] for o in supporters)
    assert heard >= len(supporters) // 2
    assert all(0.0 < o["pressure"] < 60.0 for o in out)
    assert np.all(readings["accelerometer"][:, 2] > 5.0)  # gravity's reaction dominates
