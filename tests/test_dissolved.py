"""The dissolved field: the Gaussian puff in a uniform current, mass, the seabed, the config."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.world.dissolved import (
    DissolvedModel,
    concentration_at,
    initial_dissolved,
    step_dissolved,
    total_mass,
)
from shoal.world.dissolved.transport import diffuse, remap
from shoal.world.terrain import Terrain, flat

WHERE = "scenarios/t.toml: dissolved"


def model(table: dict, terrain=None, **kwargs) -> DissolvedModel:
    return DissolvedModel.from_config(table, terrain=terrain or flat(41.0, 120.0, 61.0),
                                      where=WHERE, **kwargs)


def uniform(velocity):
    v = np.asarray(velocity, dtype=np.float64)
    return lambda pos, t: np.broadcast_to(v, pos.shape).copy()


def run(m: DissolvedModel, steps: int, current=None):
    state = initial_dissolved(m)
    for _ in range(steps):
        state = step_dissolved(m, state, m.motion_dt, current)
    return state


def moments(m: DissolvedModel, state) -> tuple[float, np.ndarray, np.ndarray]:
    c = state.concentration
    x = m.centres
    mass = c.sum()
    mean = np.einsum("ijk,ijkl->l", c, x) / mass
    var = np.einsum("ijk,ijkl->l", c, (x - mean) ** 2) / mass
    return mass * m.cell_volume, mean, var


PUFF = {"cell_size": [1.0, 1.0, 1.0], "diffusivity": 0.1, "vertical_diffusivity": 0.05,
        "motion_dt": 4.0, "sources": [{"position": [20.5, 30.5, -20.5], "rate": 0.25,
                                       "stop": 4.0}]}


def test_a_puff_in_a_uniform_current_is_the_closed_form_gaussian():
    """1 kg released at once, carried at 0.25 m/s (one cell a step) and diffused for 200 s.

    C = M / ((4π t)^{3/2} sqrt(Kx Ky Kz)) exp(−Σ (x − x0 − u t)² / (4 K t)). The mass (with the
    far tail's outflow) and the centroid are exact; the variance along the current is 2 K t
    to rounding (whole-cell shifts add no numerical spread). Across it, the side walls 4.5 σ
    away reflect a little of the backward-Euler kernel's tail (1e-4 of the variance). Pointwise
    the field is within 4 % of the peak: σ is 4.5–6.3 cells and r = K dt / dx² = 0.4, and
    both errors fall as the puff widens (2.5 % at σ ≥ 5.5 cells).
    """
    m = model(PUFF)
    state = run(m, 50, uniform([0.25, 0.0, 0.0]))
    t = 50 * m.motion_dt
    mass, mean, var = moments(m, state)
    assert state.released == pytest.approx(1.0, rel=1e-15)
    assert mass + state.outflow == pytest.approx(1.0, rel=1e-12)
    assert mean == pytest.approx([20.5 + 0.25 * t, 30.5, -20.5], abs=1e-6)
    assert var[0] == pytest.approx(2.0 * m.diffusivity[0] * t, rel=1e-9)
    assert var[1:] == pytest.approx(2.0 * m.diffusivity[1:] * t, rel=1e-4)
    x = m.centres - mean
    k = m.diffusivity
    want = np.exp(-np.sum(x**2 / (4.0 * k * t), axis=-1)) / (
        (4.0 * math.pi * t) ** 1.5 * math.sqrt(np.prod(k)))
    assert np.max(np.abs(state.concentration - want)) < 0.04 * want.max()


def test_a_fractional_shift_keeps_mass_and_centroid_and_adds_the_stated_spread():
    m = model(PUFF)
    state = run(m, 20, uniform([0.075, 0.0, 0.0]))  # 0.3 cells a step: f(1 − f) = 0.21
    mass, mean, var = moments(m, state)
    assert mass + state.outflow == pytest.approx(1.0, rel=1e-12)
    assert mean[0] == pytest.approx(20.5 + 0.075 * 80.0, abs=1e-6)
    # 20 remaps after the release: 20 · 0.21 cell² on top of 2 K t
    assert var[0] == pytest.approx(2 * 0.1 * 80.0 + 20 * 0.21, rel=1e-6)


def test_mass_leaving_the_sides_is_counted_and_the_budget_closes():
    m = model({**PUFF, "sources": [{"position": [110.5, 50.5, -19.5], "rate": 0.01}]})
    state = run(m, 40, uniform([0.5, 0.2, 0.0]))
    assert state.outflow > 0.0
    assert total_mass(m, state) + state.outflow == pytest.approx(state.released, rel=1e-12)
    assert np.all(state.concentration >= 0.0)


def test_the_seabed_blocks_the_field():
    """A current into a wall: nothing enters the rock, the mass piles against it."""
    heights = np.full((21, 41), -40.0)  # (ny, nx)
    heights[:, 25:] = -5.0  # a cliff at x = 24–25 m rising to 5 m deep
    terrain = Terrain(heights=heights, origin=(0.0, 0.0), spacing=(1.0, 1.0))
    m = model({**PUFF, "sources": [{"position": [20.5, 10.5, -20.5], "rate": 0.01}]}, terrain)
    state = run(m, 30, uniform([0.2, 0.0, 0.0]))
    assert not np.any(state.concentration[~m.water])
    assert total_mass(m, state) + state.outflow == pytest.approx(state.released, rel=1e-12)
    assert concentration_at(m, state, np.array([[24.0, 10.5, -20.5]]))[0] > 0.0


def test_implicit_diffusion_conserves_mass_with_walls_and_keeps_the_sign():
    rng = np.random.default_rng(3)
    water = rng.random((12, 9, 7)) > 0.3
    content = np.where(water, rng.random((12, 9, 7)), 0.0)
    out = diffuse(content, water, 50.0, np.array([1.0, 2.0, 0.5]), np.array([1.0, 1.0, 0.5]))
    assert out.sum() == pytest.approx(content.sum(), rel=1e-13)
    assert np.all(out >= 0.0) and not np.any(out[~water])


def test_remap_conserves_mass_for_any_velocity():
    rng = np.random.default_rng(4)
    water = rng.random((10, 8, 6)) > 0.2
    content = np.where(water, rng.random((10, 8, 6)), 0.0)
    shift = rng.normal(0.0, 2.0, (10, 8, 6, 3))
    out, outflow = remap(content, shift, water)
    assert out.sum() + outflow == pytest.approx(content.sum(), rel=1e-13)
    assert np.all(out >= 0.0) and not np.any(out[~water])


def test_a_leak_dissolves_its_fraction():
    from types import SimpleNamespace

    leak = SimpleNamespace(position=(20.5, 30.5, -20.5), rate=100.0, diameter=1e-3,
                           diameter_spread=0.0, oil_density=850.0, start=0.0, stop=math.inf)
    m = model({**PUFF, "sources": [], "leak_fraction": 0.2}, leaks=[leak])
    droplets = 100.0 * 850.0 * math.pi / 6 * 1e-9  # kg/s of oil leaving as droplets
    assert m.sources[0].rate == pytest.approx(0.25 * droplets, rel=1e-12)


def test_sampling_reads_the_cell_at_its_centre():
    m = model(PUFF)
    state = run(m, 1)
    centre = m.centres[20, 30, 20]
    assert concentration_at(m, state, centre[None, :])[0] == pytest.approx(
        state.concentration[20, 30, 20], rel=1e-12)


def test_absent_or_disabled_is_none():
    assert DissolvedModel.from_config(None, terrain=flat(), where=WHERE) is None
    assert DissolvedModel.from_config({"enabled": False}, terrain=flat(), where=WHERE) is None


@pytest.mark.parametrize("table, key", [
    ({"cell_size": [0.0, 1.0, 1.0]}, "cell_size"),
    ({"cell_size": [0.01, 0.01, 0.01]}, "cell_size"),
    ({"species": "mercury"}, "species"),
    ({"leak_fraction": 1.0}, "leak_fraction"),
    ({"colour": 1}, "colour"),
    ({"sources": [{"position": [10.0, 10.0, -60.0]}]}, "sources[0].position"),
    ({"sources": [{"rate": 1.0}]}, "sources[0].position"),
    ({"region": [10.0, 0.0, 5.0, 10.0]}, "region"),
])
def test_config_errors_name_the_key(table, key):
    with pytest.raises(ScenarioError, match=rf"dissolved\.{re_escape(key)}"):
        model(table)


def re_escape(key: str) -> str:
    import re

    return re.escape(key)
