"""Sphere-versus-seabed collision against closed forms: reflection, restitution, no tunnelling."""

from __future__ import annotations

import numpy as np
import pytest
from reference.narrowing import candidates_numpy

from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state
from shoal.world.kinds import KindSpec
from shoal.world.physics.collision import CollisionModel
from shoal.world.step import step
from shoal.world.terrain import Terrain, random_terrain

R = 0.3


def plane(a: float = 0.0, b: float = 0.0, c: float = -50.0, n: int = 21) -> Terrain:
    """The plane z = a x + b y + c sampled on an n x n grid of 1 m cells (exact as triangles)."""
    x = np.arange(n, dtype=float)
    gx, gy = np.meshgrid(x, x)
    return Terrain(a * gx + b * gy + c, origin=(0.0, 0.0), spacing=(1.0, 1.0))


def plane_normal(a: float, b: float) -> np.ndarray:
    n = np.array([-a, -b, 1.0])
    return n / np.linalg.norm(n)


def resolve_one(model: CollisionModel, p0, v, dt):
    pos, vel, impact, normal = model.resolve(
        np.array([p0], float), np.array([v], float), dt, np.array([R])
    )
    return pos[0], vel[0], bool(impact[0]), normal[0]


def closed_form_bounce(p0, v, dt, n, q, e=1.0):
    """Position and velocity after a sphere hits the plane through q with unit normal n."""
    p0, v = np.asarray(p0, float), np.asarray(v, float)
    gap = float((p0 - q) @ n) - R
    vn = float(v @ n)
    t_hit = gap / -vn
    assert 0 < t_hit < dt
    v_after = v - (1.0 + e) * vn * n
    return p0 + v * t_hit + v_after * (dt - t_hit), v_after


def test_flat_bounce_reflects_velocity_and_keeps_energy():
    model = CollisionModel.build(plane())
    p0, v, dt = [10.2, 9.7, -49.0], [0.4, -0.3, -1.5], 1.0
    pos, vel, impact, normal = resolve_one(model, p0, v, dt)
    want_pos, want_vel = closed_form_bounce(
        p0, v, dt, np.array([0, 0, 1.0]), np.array([0, 0, -50.0])
    )
    assert impact
    np.testing.assert_allclose(normal, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(vel, want_vel, atol=1e-12)
    np.testing.assert_allclose(pos, want_pos, atol=1e-6)
    assert abs(vel @ vel - np.dot(v, v)) / np.dot(v, v) < 1e-6


@pytest.mark.parametrize("a,b", [(0.3, 0.0), (-0.2, 0.25), (0.7, 0.4)])
def test_tilted_plane_bounce_reflects_about_its_normal(a, b):
    terrain = plane(a, b, c=-50.0)
    model = CollisionModel.build(terrain)
    n = plane_normal(a, b)
    q = np.array([10.0, 10.0, a * 10 + b * 10 - 50.0])
    p0 = q + n * (R + 0.5)
    v = np.array([0.3, -0.4, -1.2])
    pos, vel, impact, normal = resolve_one(model, p0, v, 1.0)
    want_pos, want_vel = closed_form_bounce(p0, v, 1.0, n, q)
    assert impact
    np.testing.assert_allclose(normal, n, atol=1e-12)
    np.testing.assert_allclose(vel, want_vel, atol=1e-12)
    np.testing.assert_allclose(pos, want_pos, atol=1e-6)
    assert abs(vel @ vel - v @ v) / (v @ v) < 1e-6


@pytest.mark.parametrize("e", [0.0, 0.25, 0.8])
def test_restitution_scales_the_normal_component(e):
    a, b = 0.2, -0.1
    model = CollisionModel.build(plane(a, b), restitution=e)
    n = plane_normal(a, b)
    q = np.array([10.0, 10.0, a * 10 + b * 10 - 50.0])
    p0 = q + n * (R + 0.2)
    v = np.array([0.5, 0.2, -1.0])
    _, vel, impact, _ = resolve_one(model, p0, v, 1.0)
    assert impact
    vn, v_t = v @ n, v - (v @ n) * n
    np.testing.assert_allclose(vel @ n, -e * vn, atol=1e-12)
    np.testing.assert_allclose(vel - (vel @ n) * n, v_t, atol=1e-12)


def test_dropped_sphere_bounces_in_the_full_step_with_energy_kept():
    """Through step(): gravity and drag off, a sphere bounces off the flat seabed elastically."""
    kind = KindSpec("ball", drag_coefficient=0.0, speed_max=50.0)
    model = make_model(plane(), (kind,), gravity=0.0)
    v0 = np.array([0.5, 0.25, -3.0])
    state = make_state(model, [[10.0, 10.0, -49.0]], vel=[v0])
    ke0 = v0 @ v0
    none = Actions.none(1)
    rng = np.random.default_rng(0)
    impacts = 0
    for _ in range(150):
        state = step(model, state, none, rng)
        vel = state.bodies.agent_vel[0]
        impacts += int(state.bodies.agent_impact[0])
        assert state.bodies.agent_pos[0, 2] >= -50.0 + R - 1e-9
        assert abs(vel @ vel - ke0) / ke0 < 1e-6
    assert impacts == 1
    np.testing.assert_allclose(state.bodies.agent_vel[0], [0.5, 0.25, 3.0], atol=1e-12)


def ridge_terrain() -> Terrain:
    heights = np.full((11, 41), -50.0)
    heights[:, 20] = -10.0  # a one-cell-wide ridge along x = 20 m
    return Terrain(heights, origin=(0.0, 0.0), spacing=(1.0, 1.0))


@pytest.mark.parametrize("speed,dt", [(2.0, 0.01), (20.0, 0.05), (60.0, 0.1)])
def test_no_tunnelling_through_a_thin_ridge_at_the_speed_cap(speed, dt):
    kind = KindSpec("auv", speed_max=speed, thrust_max=(5000.0, 0.0, 0.0), drag_coefficient=0.0)
    model = make_model(ridge_terrain(), (kind,), n=3, dt=dt, gravity=0.0)
    start = [[12.0, 3.0, -30.0], [15.0, 5.0, -20.0], [17.0, 7.0, -45.0]]
    state = make_state(model, start, vel=[[speed, 0, 0]] * 3)
    actions = Actions.none(3)
    actions.present[:] = True
    actions.thrust[:, 0] = 1.0
    rng = np.random.default_rng(1)
    hits = 0
    radius = model.bodies.agent_radius
    for _ in range(int(round(6.0 / dt))):
        before = state.bodies.agent_pos.copy()
        state = step(model, state, actions, rng)
        pos = state.bodies.agent_pos
        hits += int(state.bodies.agent_impact.sum())
        # a sphere may change sides only over the crest (a bounce off the slope can lift it)
        crossed = (before[:, 0] < 20.0) != (pos[:, 0] < 20.0)
        over = np.minimum(before[:, 2], pos[:, 2]) - radius > -10.0
        assert np.all(~crossed | over), "a sphere went through the ridge"
        assert not model.collision.overlaps(pos, model.bodies.agent_radius).any()
        assert np.all(np.linalg.norm(state.bodies.agent_vel, axis=1) <= speed * (1 + 1e-12))
    assert hits >= 3


def test_narrowing_never_misses_an_overlap():
    rng = np.random.default_rng(5)
    terrain = random_terrain(33, 64.0, 64.0, 0.8, rng, depth=40.0, relief=25.0)
    model = CollisionModel.build(terrain)
    k = 3000
    xy = rng.uniform(1, 63, (k, 2))
    z = terrain.height_at(xy) + rng.uniform(-1.0, 3.0, k)
    p1 = np.column_stack([xy, z])
    p0 = p1 - rng.normal(0, 0.5, (k, 3))
    radius = np.full(k, R)
    overlap = model.overlaps(p1, radius)
    assert overlap.any()
    assert np.all(model.candidates(p0, p1, radius)[overlap])


def test_sphere_never_ends_a_step_inside_even_from_inside():
    model = make_model(plane(0.3, 0.1), gravity=0.0)
    h = 0.3 * 10 + 0.1 * 10 - 50.0
    state = make_state(model, [[10.0, 10.0, h + 0.05]])
    state = step(model, state, Actions.none(1), np.random.default_rng(0))
    assert not model.collision.overlaps(state.bodies.agent_pos, [R]).any()
    pos = state.bodies.agent_pos[0]
    assert pos[2] >= model.terrain.mesh_height_at([pos[:2]])[0] + R


def test_impact_normal_recorded_for_the_collision_sensor():
    a, b = -0.25, 0.15
    model = make_model(plane(a, b), gravity=0.0)
    n = plane_normal(a, b)
    q = np.array([10.0, 10.0, a * 10 + b * 10 - 50.0])
    state = make_state(model, [q + n * (R + 0.001)], vel=[-n])
    state = step(model, state, Actions.none(1), np.random.default_rng(0))
    assert state.bodies.agent_impact[0]
    np.testing.assert_allclose(state.bodies.agent_impact_normal[0], n, atol=1e-12)
    state = step(model, state, Actions.none(1), np.random.default_rng(0))
    assert not state.bodies.agent_impact[0]
    np.testing.assert_array_equal(state.bodies.agent_impact_normal[0], 0.0)


def test_heavy_bodies_resting_on_rough_terrain_never_end_inside():
    rng = np.random.default_rng(3)
    terrain = random_terrain(33, 64.0, 64.0, 0.7, rng, depth=40.0, relief=20.0)
    heavy = KindSpec("rock", mass=60.0, volume=0.03, speed_max=5.0)
    model = make_model(terrain, (heavy,), n=30, restitution=0.3)
    xy = rng.uniform(3, 61, (30, 2))
    state = make_state(model, np.column_stack([xy, terrain.height_at(xy) + 1.0]))
    none = Actions.none(30)
    impacts = 0
    for _ in range(300):
        state = step(model, state, none, rng)
        impacts += int(state.bodies.agent_impact.sum())
        assert not model.collision.overlaps(state.bodies.agent_pos, model.bodies.agent_radius).any()
    assert impacts > 30 * 100  # they rest on the seabed: an impact almost every step


def test_a_body_put_back_at_the_world_edge_is_not_left_inside_a_slope():
    heights = np.full((11, 11), -50.0)
    heights[:, 0] = -10.0  # a steep bank along the west edge
    model = make_model(Terrain(heights), gravity=0.0)
    state = make_state(model, [[-2.0, 5.0, -30.0]], vel=[[-1.0, 0.0, 0.0]])
    state = step(model, state, Actions.none(1), np.random.default_rng(0))
    pos = state.bodies.agent_pos
    assert pos[0, 0] >= 0.3
    assert not model.collision.overlaps(pos, [R]).any()
    assert state.bodies.agent_impact[0]


def test_footprint_maxima_cover_every_cell_under_the_sweep():
    from shoal.world.physics.narrowing import SeabedNarrowing

    rng = np.random.default_rng(11)
    terrain = random_terrain(33, 40.0, 40.0, 0.9, rng, depth=30.0, relief=20.0)
    narrowing = SeabedNarrowing.build(terrain)
    k = 400
    p0 = np.column_stack([rng.uniform(-2, 42, (k, 2)), np.full(k, -20.0)])
    p1 = p0 + rng.normal(0, 1, (k, 3)) * rng.choice([0.01, 0.3, 3.0, 12.0], (k, 1))
    radius = rng.uniform(0.1, 1.0, k)
    heights, (dx, dy) = terrain.heights, terrain.spacing
    ny, nx = terrain.shape
    exact = np.empty(k)
    for n in range(k):
        lo = np.minimum(p0[n, :2], p1[n, :2]) - radius[n]
        hi = np.maximum(p0[n, :2], p1[n, :2]) + radius[n]
        i0, i1 = (int(np.clip(v // dx, 0, nx - 2)) for v in (lo[0], hi[0]))
        j0, j1 = (int(np.clip(v // dy, 0, ny - 2)) for v in (lo[1], hi[1]))
        exact[n] = heights[j0 : j1 + 2, i0 : i1 + 2].max()
    footprint = narrowing.footprint_max(p0, p1, radius)
    assert np.all(footprint >= exact)
    near = narrowing.neighbourhood_max(p0, p1, radius)
    ok = ~np.isnan(near)
    assert ok.sum() > 50 and np.all(near[ok] >= exact[ok])


def test_compiled_narrowing_equals_the_numpy_reference():
    from shoal.world.physics.narrowing import SeabedNarrowing

    rng = np.random.default_rng(12)
    terrain = random_terrain(33, 40.0, 40.0, 0.9, rng, depth=30.0, relief=20.0)
    narrowing = SeabedNarrowing.build(terrain)
    k = 4000
    xy = rng.uniform(-3, 43, (k, 2))  # some outside the grid (clamped)
    p0 = np.column_stack([xy, terrain.height_at(xy) + rng.uniform(-2.0, 8.0, k)])
    # still, ordinary, fast and very fast sweeps: narrow and wide footprints
    p1 = p0 + rng.normal(0, 1, (k, 3)) * rng.choice([0.0, 0.01, 0.3, 3.0, 12.0], (k, 1))
    radius = rng.uniform(0.1, 1.0, k)
    got = narrowing.candidates(p0, p1, radius)
    want = candidates_numpy(narrowing, p0, p1, radius)
    assert 0 < want.sum() < k and np.array_equal(got, want)
    high = p0 + np.array([0.0, 0.0, 100.0])  # test 1 alone: all above the highest vertex
    assert not narrowing.candidates(high, high, radius).any()
