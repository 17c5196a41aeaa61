"""Scenario -> Model and initial State: every shipped scenario builds and steps."""

import numpy as np
import pytest

from shoal.rng import stream
from shoal.scenarios import load, packaged
from shoal.world.actions import Actions
from shoal.world.build import build_initial_state, build_model
from shoal.world.sensors import compute_sensors
from shoal.world.step import step


@pytest.fixture(scope="module")
def default():
    scenario = load()
    model = build_model(scenario)
    return scenario, model, build_initial_state(model, scenario)


def test_default_scenario_builds_the_declared_world(default):
    scenario, model, state = default
    assert model.num_agents == 11 and model.dt == 0.01
    assert model.bodies.kind_names[model.bodies.agent_kind[0]] == "explorer"
    assert model.terrain.shape == (129, 129)
    assert model.terrain.size_x == pytest.approx(128.0)
    assert not model.features.contaminants and not model.contaminants.active
    assert state.tick == 0 and state.time == 0.0
    assert state.bodies.agent_pos[0].tolist() == [64.0, 64.0, -10.0]


def test_supporters_start_inside_their_box_above_the_seabed(default):
    scenario, model, state = default
    pos = state.bodies.agent_pos[1:]
    box = scenario.agents[1].placement.table
    assert (pos[:, :2] >= np.array(box["min"][:2])).all()
    assert (pos[:, :2] <= np.array(box["max"][:2])).all()
    assert (pos[:, 2] >= model.terrain.height_at(pos[:, :2]) + 1.0 - 1e-9).all()


def test_same_seed_same_world(default):
    scenario, model, state = default
    model2 = build_model(scenario)
    state2 = build_initial_state(model2, scenario)
    assert np.array_equal(model.terrain.heights, model2.terrain.heights)
    assert np.array_equal(state.bodies.agent_pos, state2.bodies.agent_pos)
    assert np.array_equal(state.bodies.agent_heading, state2.bodies.agent_heading)


def test_default_scenario_steps_and_senses(default):
    scenario, model, state = default
    rng = stream(scenario.simulation.seed, "world")
    state1 = step(model, state, Actions.none(model.num_agents), rng)
    assert state1.tick == 1 and state1.time == pytest.approx(0.01)
    assert np.isfinite(state1.bodies.agent_pos).all()
    readings = compute_sensors(model, state1, rng)
    supporter = readings.for_agent(1)
    assert "signal_id" in supporter and "pressure" in supporter
    assert "signal_id" not in readings.for_agent(0)


@pytest.mark.parametrize("name", packaged())
def test_every_packaged_scenario_builds_and_steps(name):
    scenario = load(name)
    model = build_model(scenario)
    state = build_initial_state(model, scenario)
    assert model.num_agents == scenario.num_agents
    rng = stream(scenario.simulation.seed, "world")
    for _ in range(3):
        state = step(model, state, Actions.none(model.num_agents), rng)
    assert state.tick == 3 and np.isfinite(state.bodies.agent_pos).all()
    compute_sensors(model, state, rng)


def test_symbiosis_nodes_are_anchored_on_the_seabed_plus_offset():
    scenario = load("symbiosis")
    model = build_model(scenario)
    state = build_initial_state(model, scenario)
    nodes = list(scenario.agents[0].ids)
    pos = state.bodies.agent_pos[nodes]
    assert pos[:, :2].tolist() == [[24.0, 24.0], [72.0, 24.0], [24.0, 72.0], [72.0, 72.0]]
    assert np.allclose(pos[:, 2], model.terrain.height_at(pos[:, :2]) + 2.0)
    assert model.bodies.agent_anchored[nodes].all()
    assert not model.bodies.agent_anchored[scenario.agents[1].ids.start:].any()
    assert model.features.docking


def test_oil_spill_enables_droplets_and_slick_and_a_fault():
    scenario = load("oil_spill")
    model = build_model(scenario)
    assert model.contaminants.active and model.slick.active
    assert scenario.faults[0].at == 40.0 and scenario.faults[0].kill == (3, 4)


def test_switching_a_feature_off_disables_its_model(tmp_path):
    from shoal.scenarios import resolve

    path, _ = resolve("oil_spill")
    text = path.read_text().replace("contaminants = true", "contaminants = false")
    (tmp_path / "off.toml").write_text(text)
    model = build_model(load(tmp_path / "off.toml"))
    assert not model.contaminants.active


def test_the_worked_example_in_docs_builds_as_described(tmp_path):
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    example = doc.split("## A worked example")[1].split("```toml")[1].split("```")[0]
    (tmp_path / "two_beacons.toml").write_text(example)
    scenario = load(tmp_path / "two_beacons.toml")
    model = build_model(scenario)
    state = build_initial_state(model, scenario)
    pos = state.bodies.agent_pos
    assert scenario.agent_kinds == ("beacon", "beacon", "auv", "auv", "auv", "auv")
    assert pos[:2].tolist() == [[16.0, 32.0, -19.0], [48.0, 32.0, -19.0]]
    assert pos[2:].tolist() == [[28.0, 28.0, -10.0], [32.0, 28.0, -10.0], [28.0, 32.0, -10.0],
                                [32.0, 32.0, -10.0]]
    assert scenario.simulation.total_ticks(model.dt) == 2000
    assert scenario.faults[0].kill == (5,)
