"""The current field: constant, vortex (divergence-free, right speed), grid interpolation, tide."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.rng import stream
from shoal.world.water import WaterModel
from shoal.world.water.currents import CurrentField

WHERE = "scenarios/t.toml: water"


def field(current: dict, rng=None) -> CurrentField:
    return WaterModel.from_config({"current": current}, where=WHERE, rng=rng).current


def test_constant_current_returns_the_constant():
    c = field({"kind": "constant", "velocity": [0.3, -0.1, 0.02]})
    pos = np.random.default_rng(0).uniform(-100, 100, (50, 3))
    v = c.velocity_at(pos, 12.0)
    assert v.shape == (50, 3)
    assert np.all(v == np.array([0.3, -0.1, 0.02]))


def divergence(c: CurrentField, pos: np.ndarray, h: float = 1e-4) -> np.ndarray:
    div = np.zeros(pos.shape[0])
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        div += (c.velocity_at(pos + step, 0.0)[:, axis] - c.velocity_at(pos - step, 0.0)[:, axis])
    return div / (2 * h)


@pytest.mark.parametrize("profile", ["rankine", "lamb-oseen"])
def test_vortex_is_divergence_free_with_the_right_tangential_speed(profile):
    gamma, rc, centre = 40.0, 15.0, (50.0, -20.0)
    c = field({"kind": "none", "vortex": {"centre": list(centre), "circulation": gamma,
                                           "core_radius": rc, "profile": profile}})
    rng = np.random.default_rng(1)
    r = rng.uniform(0.5, 80.0, 400)
    theta = rng.uniform(0, 2 * math.pi, 400)
    pos = np.column_stack([centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta),
                           rng.uniform(-40, 0, 400)])
    v = c.velocity_at(pos, 0.0)
    if profile == "rankine":
        want = np.where(r < rc, gamma * r / (2 * math.pi * rc**2), gamma / (2 * math.pi * r))
    else:
        want = gamma / (2 * math.pi * r) * (1 - np.exp(-(r**2) / rc**2))
    radial = (v[:, 0] * np.cos(theta) + v[:, 1] * np.sin(theta))
    tangential = (-v[:, 0] * np.sin(theta) + v[:, 1] * np.cos(theta))
    assert np.allclose(tangential, want, rtol=1e-10)
    assert np.allclose(radial, 0.0, atol=1e-12)
    assert np.all(v[:, 2] == 0.0)
    away = np.abs(r - rc) > 0.01  # the Rankine kink is not differentiable
    assert np.allclose(divergence(c, pos[away]), 0.0, atol=1e-8)
    # circulation: integral of v . dl on a circle outside the core is gamma
    phi = np.linspace(0, 2 * math.pi, 2001)[:-1]
    R = 3 * rc
    ring = np.column_stack([centre[0] + R * np.cos(phi), centre[1] + R * np.sin(phi),
                            np.zeros_like(phi)])
    vr = c.velocity_at(ring, 0.0)
    circ = np.sum(-vr[:, 0] * np.sin(phi) + vr[:, 1] * np.cos(phi)) * R * (2 * math.pi / 2000)
    expected = gamma if profile == "rankine" else gamma * (1 - math.exp(-9))
    assert circ == pytest.approx(expected, rel=1e-9)


def grid_table() -> dict:
    rng = np.random.default_rng(5)
    return {
        "kind": "grid",
        "origin": [10.0, -5.0],
        "spacing": [20.0, 10.0],
        "levels": [-30.0, -10.0, 0.0],
        "velocities": rng.uniform(-0.5, 0.5, (3, 4, 5, 3)).tolist(),
    }


def test_grid_exact_at_nodes_and_linear_between():
    table = grid_table()
    c = field(table)
    v = np.asarray(table["velocities"])
    kk, jj, ii = np.meshgrid(range(3), range(4), range(5), indexing="ij")
    levels = np.array(table["levels"])
    nodes = np.column_stack([10.0 + 20.0 * ii.ravel(), -5.0 + 10.0 * jj.ravel(),
                             levels[kk.ravel()]])
    assert np.allclose(c.velocity_at(nodes, 0.0), v[kk.ravel(), jj.ravel(), ii.ravel()],
                       atol=1e-14)
    # along an x edge, half-way and a quarter of the way
    a = np.array([[30.0, 5.0, -10.0]])
    assert np.allclose(c.velocity_at(a + [5.0, 0, 0], 0.0), 0.75 * v[1, 1, 1] + 0.25 * v[1, 1, 2])
    # linear in each axis: the value along a line is a straight line between nodes
    s = np.linspace(0, 1, 11)
    line = np.column_stack([np.full(11, 50.0), np.full(11, 15.0), -30.0 + 20.0 * s])
    got = c.velocity_at(line, 0.0)
    assert np.allclose(got, (1 - s)[:, None] * v[0, 2, 2] + s[:, None] * v[1, 2, 2])
    # cell centre: mean of the 8 corners
    centre = np.array([[20.0, 0.0, -20.0]])
    assert np.allclose(c.velocity_at(centre, 0.0)[0], v[0:2, 0:2, 0:2].mean(axis=(0, 1, 2)))
    # outside: clamped to the edge
    far = np.array([[-1e4, -1e4, -1e4]])
    assert np.allclose(c.velocity_at(far, 0.0)[0], v[0, 0, 0])


def test_single_layer_grid_is_bilinear_and_depth_independent():
    vel = [[[1.0, 0, 0], [0.0, 1.0, 0]], [[0.0, 0, 1.0], [1.0, 1.0, 1.0]]]
    c = field({"kind": "grid", "spacing": [2.0, 2.0], "velocities": vel})
    pos = np.array([[1.0, 1.0, -5.0], [1.0, 1.0, -500.0]])
    assert np.allclose(c.velocity_at(pos, 0.0), [[0.5, 0.5, 0.5]] * 2)


def test_generated_grid_is_deterministic_divergence_free_and_has_the_speed():
    table = {"kind": "grid", "generate": "random", "shape": [33, 33], "spacing": [5.0, 5.0],
             "levels": [-20.0, 0.0], "speed": 0.2, "smoothness": 3.0}
    a = field(table, rng=stream(7, "current"))
    b = field(table, rng=stream(7, "current"))
    assert np.array_equal(a.grid.velocities, b.grid.velocities)
    v = a.grid.velocities
    assert math.sqrt(np.mean(np.sum(v[..., :2] ** 2, axis=-1))) == pytest.approx(0.2)
    # continuous divergence of the interpolated field, sampled inside the grid, is small
    # against the typical velocity gradient (speed / smoothing length)
    rng = np.random.default_rng(2)
    pos = np.column_stack([rng.uniform(20, 140, 300), rng.uniform(20, 140, 300),
                           rng.uniform(-20, 0, 300)])
    du = np.abs(divergence(a, pos, h=1e-3))
    assert np.median(du) < 0.1 * 0.2 / 15.0


def test_tide_oscillates():
    c = field({"kind": "constant", "velocity": [0.1, 0, 0],
               "tide": {"amplitude": [0.0, 0.2, 0.0], "period": 100.0}})
    p = np.zeros((1, 3))
    assert np.allclose(c.velocity_at(p, 0.0), [[0.1, 0.2, 0.0]])
    assert np.allclose(c.velocity_at(p, 25.0), [[0.1, 0.0, 0.0]], atol=1e-12)
    assert np.allclose(c.velocity_at(p, 50.0), [[0.1, -0.2, 0.0]])


def test_grid_layer_count_must_match_levels():
    table = grid_table()
    table["levels"] = [-10.0, 0.0]
    with pytest.raises(ScenarioError) as err:
        field(table)
    assert err.value.where.endswith("current.velocities")
