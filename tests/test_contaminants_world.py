"""Contaminants and slick inside the full world step (real Model, terrain and step)."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.rng import stream
from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state
from shoal.world.contaminants import ContaminantModel, droplet_concentration_at
from shoal.world.model import Features
from shoal.world.slick import SlickModel, slick_thickness_at, slick_volume
from shoal.world.step import step
from shoal.world.terrain import flat
from shoal.world.water import WaterModel


def build(features: Features | None = None):
    water = WaterModel.from_config(
        {"wind": [6.0, 0.0], "current": {"kind": "constant", "velocity": [0.05, 0.0, 0.0]}},
        where="t: water", deepest=20.0,
    )
    contaminants = ContaminantModel.from_config(
        {"capacity": 6000, "diffusivity": 0.01,
         "sources": [{"position": [20.0, 20.0, -1.5], "rate": 200.0, "diameter": 2e-3}]},
        where="t: contaminants",
    )
    slick = SlickModel.from_config({"merge_distance": 0.3}, where="t: slick")
    return make_model(flat(20.0, 60.0, 60.0), n=1, water=water, dt=0.05,
                      contaminants=contaminants, slick=slick,
                      features=features or Features(collision=False))


def run(model, steps, seed=4):
    state = make_state(model, [[5.0, 5.0, -10.0]])
    rng = stream(seed, "world")
    for _ in range(steps):
        state = step(model, state, Actions.none(1), rng)
    return state


def test_the_world_step_releases_droplets_that_surface_into_the_slick():
    model = build()
    state = run(model, 500)  # 2 mm droplets rise 1.5 m in ~19 s
    particles, slick = state.particles, state.slick
    assert particles.released > 3000 and particles.surfaced > 500 and particles.dropped == 0
    assert particles.time == pytest.approx(state.time) and slick.time == pytest.approx(state.time)
    in_water = particles.particle_volume[particles.particle_active].sum()
    assert slick_volume(slick) + in_water == pytest.approx(particles.released_volume, rel=1e-12)
    # the sensors' queries work on the stepped state
    plume = np.array([[20.0, 20.0, -2.0], [50.0, 50.0, -15.0]])
    conc = droplet_concentration_at(model, particles, plume, 1.0)
    assert conc[0] > 0 and conc[1] == 0
    biggest = slick.node_pos[np.argmax(slick.node_volume)]
    assert slick_thickness_at(model, slick, biggest[None])[0] > 0
    assert slick_thickness_at(model, slick, np.array([[55.0, 5.0]]))[0] == 0


def test_features_switch_contaminants_and_slick_off():
    model = build(Features(collision=False, contaminants=False, slick=False))
    state = run(model, 20)
    assert state.particles.released == 0 and state.slick.count == 0


def test_the_world_with_contaminants_is_deterministic():
    model = build()
    a, b = run(model, 100, seed=9), run(model, 100, seed=9)
    assert np.array_equal(a.particles.particle_pos, b.particles.particle_pos)
    assert np.array_equal(a.slick.node_pos, b.slick.node_pos)
