"""The dissolved field in the world: a [dissolved] table, the step, and the sensors that read it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.rng import stream
from shoal.scenarios import parse_document
from shoal.world.actions import Actions
from shoal.world.build import build_initial_state, build_model
from shoal.world.dissolved import concentration_at, total_mass
from shoal.world.sensors import compute_sensors
from shoal.world.step import step


def scenario(dissolved: dict | None, **extra) -> dict:
    doc = {
        "simulation": {"name": "dw", "seed": 3},
        "clock": {"mode": "lockstep", "cycle": 0.1},
        "terrain": {"kind": "flat", "size": [60.0, 40.0], "depth": 20.0},
        "water": {"current": {"kind": "constant", "velocity": [0.2, 0.0, 0.0]}},
        "kinds": {"probe": {"anchored": True,
                            "sensors": ["dissolved", "conductance"]}},
        "agents": [{"kind": "probe", "behaviour": "shoal.agents.beacon:Beacon",
                    "placement": {"kind": "point", "pos": [20.5, 20.5, -10.5]}}],
        **extra,
    }
    if dissolved is not None:
        doc["dissolved"] = dissolved
    return doc


def world(doc: dict):
    sc = parse_document(doc, "dw.toml")
    model = build_model(sc, warm=False)
    return model, build_initial_state(model, sc)


def run(model, state, seconds: float):
    rng = stream(3, "world")
    for _ in range(int(round(seconds / model.dt))):
        state = step(model, state, Actions.none(model.num_agents), rng)
    return state


SOURCE = {"cell_size": [1.0, 1.0, 1.0], "motion_dt": 1.0, "diffusivity": 0.05,
          "sources": [{"position": [10.5, 20.5, -10.5], "rate": 1e-3}]}


def test_the_world_steps_the_field_and_the_sensor_reads_it_downstream():
    model, state = world(scenario(SOURCE, sensors={"dissolved": {"sigma": 0.0,
                                                                 "resolution": 0.0}}))
    state = run(model, state, 80.0)
    field = state.dissolved
    assert field.released == pytest.approx(80 * 1e-3, rel=1e-9)
    assert total_mass(model.dissolved, field) + field.outflow == pytest.approx(
        field.released, rel=1e-12)
    readings = compute_sensors(model, state, np.random.default_rng(0))
    pos = state.bodies.agent_pos
    want = 1000.0 * concentration_at(model.dissolved, field, pos)[0]  # kg/m³ -> mg/L
    assert want > 0.1  # the plume reached the probe 10 m downstream
    assert readings.fields["dissolved"][0] == pytest.approx(want, rel=1e-12)


def test_dissolved_salt_raises_the_conductance_as_teos10_says():
    import gsw

    salty = {**SOURCE, "species": "salt", "sources": [{"position": [20.5, 20.5, -10.5],
                                                        "rate": 0.5}]}
    doc = scenario(salty, sensors={"conductance": {"sigma": 0.0, "resolution": 0.0}})
    model, state = world(doc)
    state = run(model, state, 5.0)
    readings = compute_sensors(model, state, np.random.default_rng(0))
    z = state.bodies.agent_pos[:, 2]
    c = concentration_at(model.dissolved, state.dissolved, state.bodies.agent_pos)
    sp = model.water.salinity_at(z) + 1000 * c / model.water.density_at(z) * 35 / 35.16504
    want = gsw.C_from_SP(sp, model.water.temperature_at(z), gsw.p_from_z(z, 0.0))
    assert c[0] > 0.0
    assert readings.fields["conductance"][0] == pytest.approx(want[0], rel=1e-12)
    assert readings.fields["conductance"][0] > model.water.conductivity_at(z)[0] + 0.01


def test_a_leak_dissolves_into_the_field():
    leak = {"capacity": 2000, "sources": [{"position": [10.0, 20.0, -19.0], "rate": 20.0,
                                           "diameter": 1e-3}]}
    model, state = world(scenario({"leak_fraction": 0.1, "cell_size": [2.0, 2.0, 1.0]},
                                  contaminants=leak))
    state = run(model, state, 10.0)
    rate = 0.1 / 0.9 * 20.0 * 850.0 * math.pi / 6 * 1e-9
    assert state.dissolved.released == pytest.approx(10.0 * rate, rel=1e-9)


def test_without_the_table_there_is_no_field():
    model, state = world(scenario(None))
    assert model.dissolved is None and state.dissolved is None
    state = run(model, state, 1.0)
    assert state.dissolved is None
    readings = compute_sensors(model, state, np.random.default_rng(0))
    assert readings.fields["dissolved"][0] == 0.0


def test_switched_off_the_table_is_still_checked():
    doc = scenario({"cell_size": [1.0, 1.0, 1.0]}, features={"dissolved": False})
    model, _ = world(doc)
    assert model.dissolved is None
    with pytest.raises(ScenarioError, match=r"dissolved\.cell_size"):
        world(scenario({"cell_size": [0.0, 1.0, 1.0]}, features={"dissolved": False}))
