"""The slick mesh: Fay spreading, drift with wind and current, joining oil, thickness, springs."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.rng import stream
from shoal.world.contaminants import (
    ContaminantModel,
    SurfacedOil,
    initial_particles,
    step_particles,
)
from shoal.world.slick import (
    SlickModel,
    fay_rate,
    initial_slick,
    slick_centroid,
    slick_spread,
    slick_thickness_at,
    slick_volume,
    step_slick,
)
from shoal.world.water import WaterModel

WHERE = "scenarios/t.toml: slick"
G = 9.81


def world(slick: dict | None = None, *, dt=0.1, water: dict | None = None, contaminants=None):
    return SimpleNamespace(
        dt=dt,
        gravity=G,
        water=WaterModel.from_config(water or {}, where="t: water", deepest=50.0),
        terrain=None,
        slick=SlickModel.from_config(slick or {}, where=WHERE),
        contaminants=ContaminantModel.from_config(contaminants, where="t: contaminants"),
    )


def seeded(model, xy, volume):
    """A slick made by surfacing oil at ``xy`` with ``volume`` in one step."""
    oil = SurfacedOil(np.asarray(xy, float).reshape(-1, 2),
                      np.broadcast_to(np.asarray(volume, float), (len(xy),)).copy())
    return step_slick(model, initial_slick(model.slick), oil, None)


def run(model, state, steps):
    for _ in range(steps):
        state = step_slick(model, state, None, None)
    return state


def hexagon(spacing: float) -> np.ndarray:
    angles = np.arange(6) * math.pi / 3
    return np.vstack([[0.0, 0.0], spacing * np.column_stack([np.cos(angles), np.sin(angles)])])


def test_a_single_patch_spreads_by_fays_gravity_viscous_law():
    model = world({"terminal_thickness": 1e-9})
    v = 0.01
    state = seeded(model, [[0.0, 0.0]], v)
    r0 = (3 * v / (4 * math.pi)) ** (1 / 3)  # the droplet-sized lens it starts as
    rho = float(model.water.density_at([0.0])[0])
    nu = model.water.viscosity / rho
    delta = (rho - 850.0) / rho
    rate = 1.45**4 * (delta * G * v**2 / math.sqrt(nu)) ** (2 / 3)
    # the seeding step already spread for one dt
    first = state.node_radius[state.node_active][0]
    assert first == pytest.approx((r0**4 + rate * model.dt) ** 0.25, rel=1e-12)
    t = 600.0
    state = run(model, state, round(t / model.dt) - 1)
    r = state.node_radius[state.node_active][0]
    assert r == pytest.approx((r0**4 + rate * t) ** 0.25, rel=1e-9)
    fay = 1.45 * (delta * G * v**2 * t**1.5 / math.sqrt(nu)) ** (1 / 6)  # Fay (1971)
    assert r == pytest.approx(fay, rel=2e-3)
    assert fay_rate(model.slick, np.array([v]), water_density=rho,
                    viscosity=model.water.viscosity, gravity=G)[0] > 0


def test_spreading_stops_at_the_terminal_thickness():
    model = world({"terminal_thickness": 1e-3})
    state = run(model, seeded(model, [[0.0, 0.0]], 0.01), 3000)
    r = state.node_radius[state.node_active][0]
    assert 0.01 / (math.pi * r * r) == pytest.approx(1e-3, rel=1e-9)


def test_the_mesh_spreads_and_its_second_moment_grows():
    model = world({"merge_distance": 0.0, "link_radius": 2.0, "terminal_thickness": 1e-7})
    state = seeded(model, hexagon(0.5), 0.002)
    assert state.count == 7 and state.spring_count > 0
    spreads, separations = [], []
    for _ in range(6):
        state = run(model, state, 200)
        spreads.append(slick_spread(state))
        p = state.node_pos[state.node_active]
        separations.append(np.mean(np.linalg.norm(p[1:] - p[0], axis=1)))
    assert np.all(np.diff(spreads) > 0)
    assert np.all(np.diff(separations) > 0)  # the nodes move apart, not only the radii grow
    assert separations[-1] > 1.5 * 0.5
    assert np.allclose(slick_centroid(state), 0.0, atol=1e-9)  # symmetric: stays put
    assert slick_volume(state) == pytest.approx(7 * 0.002, rel=1e-12)


@pytest.mark.parametrize("current", [None, [0.05, 0.1, 0.0]])
def test_the_slick_drifts_with_the_wind_at_the_configured_factor(current):
    water = {"wind": [10.0, -4.0]}
    if current:
        water["current"] = {"kind": "constant", "velocity": current}
    model = world({"wind_factor": 0.03, "merge_distance": 0.0}, water=water)
    state = seeded(model, hexagon(1.0), 1e-4)
    state = run(model, state, 100)  # 10 s: transient over (drag 1/s)
    c0, t0 = slick_centroid(state), state.time
    state = run(model, state, 300)
    drift = (slick_centroid(state) - c0) / (state.time - t0)
    want = 0.03 * np.array([10.0, -4.0]) + (np.array(current[:2]) if current else 0.0)
    assert drift == pytest.approx(want, rel=0.01)
    a = state.node_active
    mean_vel = (state.node_volume[a, None] * state.node_vel[a]).sum(0) / state.node_volume[a].sum()
    assert mean_vel == pytest.approx(want, rel=1e-3)


def test_the_mesh_moves_every_mesh_dt_and_keeps_time():
    water = {"wind": [10.0, 0.0]}
    coarse = world({"merge_distance": 0.0}, dt=0.1, water=water)
    fine = world({"merge_distance": 0.0, "mesh_dt": 0.1}, dt=0.01, water=water)
    every = world({"merge_distance": 0.0, "mesh_dt": 0.0}, dt=0.01, water=water)
    a = run(coarse, seeded(coarse, hexagon(1.0), 1e-4), 99)
    b = seeded(fine, hexagon(1.0), 1e-4)
    moved = []
    for _ in range(999):
        before = b.node_pos
        b = step_slick(fine, b, None, None)
        moved.append(b.node_pos is not before)
    c = run(every, seeded(every, hexagon(1.0), 1e-4), 999)
    assert b.time == pytest.approx(10.0) and a.time == pytest.approx(10.0)
    assert 95 <= sum(moved) <= 101  # once per 0.1 s, sharing arrays in between
    assert np.allclose(slick_centroid(b), slick_centroid(a), rtol=1e-6)
    assert np.allclose(slick_centroid(c), slick_centroid(a), rtol=0.02)
    assert slick_spread(c) == pytest.approx(slick_spread(a), rel=0.02)


def test_thickness_integrates_to_the_total_volume():
    model = world({"merge_distance": 0.0, "terminal_thickness": 1e-7})
    state = run(model, seeded(model, hexagon(1.5) + [3.0, -2.0], [1e-3, 2e-3, 3e-4, 1e-3,
                                                                   5e-4, 2e-3, 1e-3]), 300)
    h = 0.02
    xs = np.arange(-10.0, 16.0, h) + h / 2
    ys = np.arange(-15.0, 11.0, h) + h / 2
    gx, gy = np.meshgrid(xs, ys)
    thickness = slick_thickness_at(model, state, np.column_stack([gx.ravel(), gy.ravel()]))
    assert np.all(thickness >= 0)
    assert thickness.sum() * h * h == pytest.approx(slick_volume(state), rel=2e-3)


def test_thickness_tree_path_matches_brute_force():
    model = world({"merge_distance": 0.0, "link_radius": 0.0})
    rng = np.random.default_rng(3)
    state = seeded(model, rng.uniform(-30, 30, (400, 2)), rng.uniform(1e-5, 1e-3, 400))
    state = run(model, state, 50)
    q = rng.uniform(-30, 30, (1000, 2))  # 400 x 1000 pairs: the k-d tree path
    got = slick_thickness_at(model, state, q)
    a = state.node_active
    d2 = np.sum((q[:, None, :] - state.node_pos[a][None]) ** 2, axis=-1)
    r2 = state.node_radius[a] ** 2
    want = np.where(d2 < r2, 2 * state.node_volume[a] / (math.pi * r2) * (1 - d2 / r2), 0).sum(1)
    assert np.allclose(got, want, rtol=1e-12, atol=1e-18)
    assert np.count_nonzero(got) > 10


def test_oil_joins_near_nodes_and_makes_linked_nodes_elsewhere():
    model = world({"merge_distance": 1.0, "link_radius": 5.0, "max_links": 2})
    state = seeded(model, [[0.0, 0.0]], 1e-3)
    near = SurfacedOil(np.array([[0.5, 0.0], [0.0, -0.9]]), np.array([1e-4, 2e-4]))
    state = step_slick(model, state, near, None)
    assert state.count == 1
    assert state.node_volume[state.node_active][0] == pytest.approx(1.3e-3, rel=1e-12)
    far = SurfacedOil(np.array([[3.0, 0.0], [3.0, 3.0], [30.0, 0.0]]), np.full(3, 1e-4))
    state = step_slick(model, state, far, None)
    assert state.count == 4
    assert state.spring_count == 1 + 2  # (3,0)-(0,0); (3,3)-(3,0),(0,0); (30,0) none
    assert slick_volume(state) == pytest.approx(1.3e-3 + 3e-4, rel=1e-12)


def first_moment(state) -> np.ndarray:
    a = state.node_active
    return (state.node_pos[a] * state.node_volume[a, None]).sum(axis=0)


def test_a_streak_merges_at_its_volume_weighted_centre():
    """100 droplets surfacing along a 0.5 m streak, one at a time, into the patch they make.

    Adding each to the first patch without moving it put the slick's centroid at the first
    landing point (108.005 m against the oil's 107.75 m): the first moment must be what the
    oil brought, and the volume exact.
    """
    model = world({"merge_distance": 0.5})
    xs = np.linspace(107.5, 108.0, 100)
    v = np.full(100, 2e-9)
    state = initial_slick(model.slick)
    for x, dv in zip(xs, v, strict=True):
        state = step_slick(model, state, SurfacedOil(np.array([[x, 3.0]]), np.array([dv])), None)
    assert state.count == 1
    assert slick_volume(state) == pytest.approx(v.sum(), rel=1e-12)
    assert first_moment(state) == pytest.approx([np.dot(v, xs), 3.0 * v.sum()], rel=1e-12)
    assert slick_centroid(state)[0] == pytest.approx(107.75, abs=1e-9)


def test_a_full_mesh_merges_into_the_nearest_node():
    model = world({"capacity": 3, "merge_distance": 0.0})
    state = seeded(model, [[0, 0], [10, 0], [20, 0]], 1e-4)
    state = step_slick(model, state, SurfacedOil(np.array([[11.0, 40.0]]), np.array([5e-4])),
                       None)
    assert state.count == 3
    assert state.node_volume[1] == pytest.approx(6e-4)
    assert state.node_pos[1] == pytest.approx([(10 * 1e-4 + 11 * 5e-4) / 6e-4, 40 * 5 / 6])


def test_droplets_surface_into_the_slick_and_volume_is_conserved():
    model = world(
        {"merge_distance": 0.3},
        dt=0.05,
        water={"wind": [5.0, 0.0], "current": {"kind": "constant", "velocity": [0.1, 0, 0]}},
        contaminants={"capacity": 4000, "diffusivity": 0.02, "sources": [
            {"position": [0.0, 0.0, -1.0], "rate": 300.0, "diameter": 1e-3}]},
    )
    particles = initial_particles(model.contaminants)
    slick = initial_slick(model.slick)
    rng = stream(2, "world")
    for _ in range(300):
        particles, surfaced = step_particles(model, particles, rng)
        slick = step_slick(model, slick, surfaced, rng)
    assert particles.surfaced > 500 and slick.count > 1
    assert slick_volume(slick) == pytest.approx(particles.surfaced_volume, rel=1e-12)
    in_water = particles.particle_volume[particles.particle_active].sum()
    assert slick_volume(slick) + in_water == pytest.approx(particles.released_volume, rel=1e-12)
    assert slick_centroid(slick)[0] > 0.5  # carried east by current and wind


def test_springs_conserve_momentum_and_pull_stretched_nodes_together():
    model = world({"merge_distance": 0.0, "drag": 0.0, "spreading_coefficient": 0.0,
                   "break_stretch": 0.0})
    state = seeded(model, [[0.0, 0.0], [1.0, 0.0]], [1e-3, 3e-3])
    vel = state.node_vel.copy()
    vel[0] = [-0.5, 0.2]
    state = type(state)(**{**state.arrays_copy(), "node_vel": vel})
    momentum0 = (state.node_volume[:, None] * state.node_vel).sum(axis=0)
    later = run(model, state, 50)
    assert (later.node_volume[:, None] * later.node_vel).sum(axis=0) == pytest.approx(momentum0)
    gap0 = 1.0
    gaps = []
    for _ in range(20):
        later = run(model, later, 5)
        gaps.append(np.linalg.norm(later.node_pos[1] - later.node_pos[0]))
    assert max(gaps) > gap0 and min(gaps) < max(gaps)  # stretched, then pulled back


def test_evaporation_removes_volume_at_the_rate():
    model = world({"evaporation_rate": 1e-3})
    state = run(model, seeded(model, [[0, 0]], 1e-3), 999)
    want = 1e-3 * math.exp(-1e-3 * 100.0)
    assert slick_volume(state) == pytest.approx(want, rel=1e-9)
    assert slick_volume(state) + state.evaporated_volume == pytest.approx(1e-3, rel=1e-12)


def test_determinism_and_disabled():
    model = world({"merge_distance": 0.2}, water={"wind": [3.0, 1.0]})
    rng = np.random.default_rng(0)
    xy, vol = rng.uniform(-5, 5, (50, 2)), rng.uniform(1e-5, 1e-4, 50)
    a = run(model, seeded(model, xy, vol), 50)
    b = run(model, seeded(model, xy, vol), 50)
    assert np.array_equal(a.node_pos, b.node_pos) and np.array_equal(a.node_radius, b.node_radius)
    off = world({"enabled": False})
    empty = initial_slick(off.slick)
    assert empty.node_pos.shape == (0, 2)
    oil = SurfacedOil(xy, vol)
    assert step_slick(off, empty, oil, None) is empty
    assert np.all(slick_thickness_at(off, empty, xy) == 0)
    assert SlickModel().active is False


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"capacity": 1.5}, "capacity"),
        ({"wind_factor": 2.0}, "wind_factor"),
        ({"terminal_thickness": 0}, "terminal_thickness"),
        ({"spring_stiffness": -1}, "spring_stiffness"),
        ({"enabled": 1}, "enabled"),
        ({"springiness": 1}, "springiness"),
    ],
)
def test_config_errors_name_the_key(table, key):
    with pytest.raises(ScenarioError) as err:
        SlickModel.from_config(table, where=WHERE)
    assert err.value.where == f"{WHERE}.{key}"
