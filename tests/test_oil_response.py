"""Skimmer and dispersant (world.slick.response): oil conserved, energy in closed form, the law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.rng import stream
from shoal.scenarios import parse_document
from shoal.world.actions import ActionFields, Actions, validate_action
from shoal.world.build import build_initial_state, build_model
from shoal.world.dissolved import total_mass
from shoal.world.slick import slick_volume
from shoal.world.slick.mesh import SlickState
from shoal.world.slick.response import LENS_POINTS, under_disc
from shoal.world.step import step

SKIMMER = {"skim_rate": 2e-9, "skim_radius": 3.0, "skim_depth": 1.0, "skim_power": 40.0,
           "hotel_power": 5.0, "radius": 0.3, "speed_max": 1.0}
SPRAYER = {"disperse_rate": 1e-9, "disperse_radius": 3.0, "disperse_depth": 1.0,
           "disperse_power": 15.0, "hotel_power": 5.0, "radius": 0.3}
LEAK = [20.0, 20.0, -0.6]


def scenario(*, dissolved: bool, sprayer_at=(20.5, 20.5), **kinds) -> dict:
    doc = {
        "simulation": {"name": "oil", "seed": 5},
        "clock": {"mode": "lockstep", "cycle": 0.1},
        "features": {"currents": False},
        "terrain": {"kind": "flat", "size": [40.0, 40.0], "depth": 10.0},
        "water": {"wind": [0.0, 0.0]},
        "contaminants": {"capacity": 2000, "diffusivity": 0.0, "sources": [
            {"position": LEAK, "rate": 40.0, "diameter": 0.002, "diameter_spread": 0.0}]},
        "slick": {"capacity": 500},
        "kinds": {"skimmer": SKIMMER | kinds.get("skimmer", {}),
                  "sprayer": SPRAYER | kinds.get("sprayer", {}),
                  "plain": {"hotel_power": 5.0, "radius": 0.3}},
        "agents": [
            {"kind": "skimmer", "behaviour": "shoal.agents.beacon:Beacon",
             "placement": {"kind": "point", "pos": [19.5, 19.5, -0.3]}},
            {"kind": "sprayer", "behaviour": "shoal.agents.beacon:Beacon",
             "placement": {"kind": "point", "pos": [*sprayer_at, -0.3]}},
            {"kind": "plain", "behaviour": "shoal.agents.beacon:Beacon",
             "placement": {"kind": "point", "pos": [30.0, 30.0, -0.3]}},
        ],
    }
    if dissolved:
        doc["dissolved"] = {"species": "oil", "cell_size": [1.0, 1.0, 1.0], "depth": 10.0,
                            "diffusivity": 0.01, "motion_dt": 1.0}
    return doc


def world(doc: dict):
    sc = parse_document(doc, "oil.toml")
    model = build_model(sc, warm=False)
    return model, build_initial_state(model, sc)


def acts(skim: bool = True, disperse: bool = True, n: int = 3) -> Actions:
    fields = {0: ActionFields(skim=skim), 1: ActionFields(disperse=disperse),
              2: ActionFields(skim=True, disperse=True)}  # 2 carries no tool: nothing happens
    return Actions.from_fields(n, fields)


def run(model, state, steps: int, actions: Actions):
    rng = stream(5, "world")
    for _ in range(steps):
        state = step(model, state, actions, rng)
    return state


def oil_in_water(state) -> float:
    p = state.particles
    return float(np.sum(p.particle_volume[p.particle_active]))


@pytest.mark.parametrize("dissolved", [False, True])
def test_oil_volume_is_conserved_over_slick_recovered_dispersed_and_droplets(dissolved):
    model, state = world(scenario(dissolved=dissolved))
    state = run(model, state, 300, acts())
    p, s = state.particles, state.slick
    assert p.lost == 0 and p.released > 1000 and s.count > 0
    assert s.recovered_volume > 0.0 and s.dispersed_volume > 0.0
    accounted = (oil_in_water(state) + slick_volume(s) + s.recovered_volume
                 + s.dispersed_volume + s.evaporated_volume)
    assert accounted == pytest.approx(p.released_volume, rel=1e-12, abs=0.0)
    if dissolved:  # the dispersed oil is in the field as mass, and the field's invariant holds
        field = state.dissolved
        assert field.released == pytest.approx(s.dispersed_volume * model.slick.oil_density,
                                                rel=1e-12)
        assert total_mass(model.dissolved, field) + field.outflow == pytest.approx(
            field.released, rel=1e-12)


def test_a_skimmer_takes_at_most_its_rate_and_empties_what_it_reaches():
    model, state = world(scenario(dissolved=False))
    warmed = run(model, state, 300, Actions.none(3))  # a slick of 30 s of oil, untouched
    before = slick_volume(warmed.slick)
    one = run(model, warmed, 1, acts(disperse=False))
    taken = one.slick.recovered_volume
    assert 0.0 < taken <= SKIMMER["skim_rate"] * model.dt * (1 + 1e-12)
    # with a rate far above the oil under it, a skimmer removes all of it within reach
    model, state = world(scenario(dissolved=False, skimmer={"skim_rate": 1.0}))
    warmed = run(model, state, 300, Actions.none(3))
    before = slick_volume(warmed.slick) + 2 * 4 / 3 * math.pi * 0.001**3 * 40 * model.dt
    one = run(model, warmed, 1, acts(disperse=False))
    idx, there = under_disc(one.slick, one.slick.node_volume, one.slick.node_radius,
                            one.bodies.agent_pos[0, :2], SKIMMER["skim_radius"])
    assert there.sum() == pytest.approx(0.0, abs=1e-18)
    assert 0.0 < one.slick.recovered_volume <= before + 1e-15


def test_tool_energy_matches_power_times_time():
    model, state = world(scenario(dissolved=False))
    steps = 200
    end = run(model, state, steps, acts())
    t = steps * model.dt
    battery0 = state.bodies.agent_battery
    used = battery0 - end.bodies.agent_battery
    assert used[0] == pytest.approx((SKIMMER["hotel_power"] + SKIMMER["skim_power"]) * t,
                                    rel=1e-12)
    assert used[1] == pytest.approx((SPRAYER["hotel_power"] + SPRAYER["disperse_power"]) * t,
                                    rel=1e-12)
    assert used[2] == pytest.approx(5.0 * t, rel=1e-12)  # the plain kind carries no tool


def test_tools_work_only_near_the_surface():
    doc = scenario(dissolved=False)
    doc["agents"][0]["placement"]["pos"] = [19.5, 19.5, -2.0]  # below skim_depth = 1 m
    doc["kinds"]["skimmer"]["buoyancy"] = 0.0
    model, state = world(doc)
    end = run(model, state, 400, acts(disperse=False))
    assert end.slick.recovered_volume == 0.0
    assert slick_volume(end.slick) > 0.0


def test_a_patch_under_the_disc_is_shared_by_its_lens_volume():
    """The quadrature's share against the lens's closed form ``1 − (1 − r²/R²)²``."""
    assert LENS_POINTS.shape == (128, 2)
    big = 10.0
    slick = SlickState(
        node_pos=np.array([[0.0, 0.0], [50.0, 0.0], [3.0, 0.0]]),
        node_vel=np.zeros((3, 2)), node_volume=np.array([1.0, 1.0, 1e-6]),
        node_radius=np.array([big, 1.0, 0.01]), node_active=np.ones(3, bool),
        spring_nodes=np.zeros((0, 2), np.int32), spring_length0=np.zeros(0),
        spring_active=np.zeros(0, bool))
    for reach in (2.0, 5.0, 8.0):
        idx, there = under_disc(slick, slick.node_volume, slick.node_radius,
                                np.zeros(2), reach)
        share = dict(zip(idx.tolist(), there.tolist(), strict=True))
        assert 1 not in share  # 50 m away
        assert share.get(2, 0.0) == pytest.approx(1e-6 if reach > 3.0 else 0.0)  # all or none
        exact = 1.0 - (1.0 - reach**2 / big**2) ** 2
        assert share[0] == pytest.approx(exact, abs=1.0 / 16)


def test_absent_tool_fields_are_off_and_bad_ones_are_rejected_by_field_path():
    fields, problems = validate_action({"thrust": [0.1, 0.0, 0.0]}, 3)
    assert fields.skim is False and fields.disperse is False and problems == []
    fields, problems = validate_action({"skim": True, "disperse": False}, 3)
    assert fields.skim and not fields.disperse and problems == []
    for key, value in (("skim", 1), ("disperse", "yes"), ("skim", [True])):
        fields, problems = validate_action({key: value}, 3)
        assert fields is None and problems[0].startswith(f"act.{key}: expected true or false")


def test_tool_keys_are_checked_in_the_kind_table():
    doc = scenario(dissolved=False, skimmer={"skim_rate": -1.0})
    with pytest.raises(ScenarioError, match=r"kinds\.skimmer\.skim_rate"):
        world(doc)


def test_no_tool_kind_means_no_tools_model():
    doc = scenario(dissolved=False)
    doc["kinds"]["skimmer"] = {"radius": 0.3}
    doc["kinds"]["sprayer"] = {"radius": 0.3}
    model, _ = world(doc)
    assert model.oil_tools is None
    assert math.isfinite(model.dt)
