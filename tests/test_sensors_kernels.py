"""The compiled sensor kernels give the answers of their numpy definitions.

Line of sight and seabed hits of the geometry library against their numpy definition
(``tests/reference/terrain_los.py``), nearest
bodies against a k-d tree, the noise finish against numpy's rounding, rotations against the
closed form; the sonar's lost echoes are per beam; a warmed-up kernel is never recompiled.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from reference import terrain_los
from scipy.spatial import cKDTree
from test_sensors_world import make_world

from shoal.world.sensors import compute_sensors
from shoal.world.sensors.frames import body_to_world, world_to_body
from shoal.world.sensors.nearby import nearest_bodies
from shoal.world.sensors.noise import NoiseSpec, quantise
from shoal.world.terrain import geometry, line_of_sight, random_terrain, segment_terrain_hit


@pytest.fixture(scope="module")
def terrain():
    return random_terrain(129, 256.0, 256.0, 0.6, np.random.default_rng(3), depth=30.0,
                          relief=25.0)


def segments(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Random segments over and beyond a 256 m terrain: long, short, vertical, broken."""
    a = np.c_[rng.uniform(-20.0, 276.0, (k, 2)), rng.uniform(-55.0, 3.0, k)]
    b = a + np.c_[rng.normal(0.0, 60.0, (k, 2)), rng.normal(0.0, 10.0, k)]
    b[:50] = a[:50] + [0.0, 0.0, -40.0]  # straight down
    b[50:60] = a[50:60]  # zero length
    a[60, 0] = np.nan
    b[61, 2] = np.inf
    return a, b


@pytest.mark.parametrize("step", [0.5, 1.0, 3.7])
def test_line_of_sight_is_the_terrain_rule(terrain, step) -> None:
    a, b = segments(np.random.default_rng(int(step * 10)), 4000)
    for surface in (True, False):
        expected = terrain_los.line_of_sight(terrain, a, b, step=step, surface=surface)
        got = line_of_sight(terrain, a, b, step=step, surface=surface)
        assert got.tolist() == expected.tolist()
    assert 0.2 < expected.mean() < 0.8  # both outcomes are exercised


@pytest.mark.parametrize("step", [0.5, 1.0, 3.7])
def test_first_hits_are_the_terrain_rule(terrain, step) -> None:
    a, b = segments(np.random.default_rng(int(step * 100)), 4000)
    expected = terrain_los.segment_terrain_hit(terrain, a, b, step=step)
    got = segment_terrain_hit(terrain, a, b, step=step)
    assert np.isnan(got).tolist() == np.isnan(expected).tolist()
    assert np.isinf(got).tolist() == np.isinf(expected).tolist()
    hit = np.isfinite(expected)
    length = np.linalg.norm(b - a, axis=1)[hit]
    # the same bracket between two samples; where it holds several crossings the halving
    # kernel and the reference's many-way search may pick different ones (either is right)
    n = np.maximum(1, np.ceil(np.hypot(*(b[:, :2] - a[:, :2]).T) / step))[hit]
    assert np.all(np.abs(got[hit] - expected[hit]) <= 1 / n + 1e-12)
    close = np.abs(got[hit] - expected[hit]) * length <= 1e-6
    assert close.mean() > 0.99
    assert hit.sum() > 1000


@pytest.mark.parametrize(("n", "k", "spread"), [(2, 6, 500.0), (40, 6, 500.0), (1500, 6, 500.0),
                                                (800, 20, 15.0)])
def test_nearest_bodies_are_the_k_d_tree_neighbours(n, k, spread) -> None:
    rng = np.random.default_rng(n + k)
    pos = np.c_[rng.uniform(0.0, spread, (n, 2)), rng.uniform(-40.0, -1.0, n)]
    reach = 51.0
    kk = min(k + 1, n)
    _, idx = cKDTree(pos).query(pos, k=kk, distance_upper_bound=reach)
    idx = idx.reshape(n, kk)
    rows = np.arange(n)
    got = nearest_bodies(pos, rows, min(k, n - 1), reach)
    for i in range(n):
        expected = [j for j in idx[i].tolist() if j < n and j != i][: min(k, n - 1)]
        found = [j for j in got[i].tolist() if j >= 0]
        assert sorted(found) == sorted(expected), i
        d = np.linalg.norm(pos[found] - pos[i], axis=1)
        assert np.all(np.diff(d) >= 0.0)  # nearest first


def test_nearest_bodies_skips_non_finite_positions() -> None:
    pos = np.array([[0.0, 0.0, -5.0], [1.0, 0.0, -5.0], [np.nan, 0.0, -5.0]])
    got = nearest_bodies(pos, np.arange(3), 2, 10.0)
    assert got.tolist() == [[1, -1], [0, -1], [-1, -1]]


@pytest.mark.parametrize("resolution", [0.1, 0.01, 0.001, 1e-7, 0.25, 1.0, 10.0, 0.05])
def test_noise_finish_rounds_like_numpy(resolution) -> None:
    rng = np.random.default_rng(11)
    true = rng.normal(0.0, 50.0, (500, 3))
    spec = NoiseSpec(sigma=0.3, bias=0.01, resolution=resolution)
    got = spec.apply(true, np.random.default_rng(5), low=-60.0, high=60.0)
    expected = true + np.random.default_rng(5).normal(0.0, 0.3, true.shape)
    expected += 0.01
    expected = np.clip(quantise(expected, resolution), -60.0, 60.0)
    assert np.array_equal(got, expected)


def test_noise_dropout_loses_whole_rows_after_the_gaussian_draws() -> None:
    spec = NoiseSpec(sigma=1.0, dropout=0.3)
    got = spec.apply(np.zeros((400, 2)), np.random.default_rng(2))
    rng = np.random.default_rng(2)
    gauss = rng.normal(0.0, 1.0, (400, 2))
    lost = rng.random(400) < 0.3
    assert np.isnan(got).tolist() == np.repeat(lost[:, None], 2, axis=1).tolist()
    np.testing.assert_array_equal(got[~lost], gauss[~lost])


def test_compiled_rotation_inverts_body_to_world() -> None:
    rng = np.random.default_rng(4)
    v = rng.normal(size=(50, 3))
    h, p = rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1.5, 1.5, 50)
    np.testing.assert_allclose(world_to_body(body_to_world(v, h, p), h, p), v, atol=1e-12)
    # the (N, K, 3) numpy path and the (N, 3) kernel agree
    np.testing.assert_allclose(world_to_body(v[:, None, :], h, p)[:, 0], world_to_body(v, h, p),
                               atol=1e-14)


def test_sonar_echoes_are_lost_per_beam() -> None:
    pos = [[100.0 + 0.5 * i, 100.0, -20.0] for i in range(300)]
    model, state = make_world(pos, sensors={"sonar": {"dropout": 0.5, "bodies": False}},
                              noise=True)
    sonar = compute_sensors(model, state, np.random.default_rng(1))["sonar"]
    max_range = model.sensors.sonar.max_range
    lost = sonar[:, 2] == max_range  # the altimeter always has an echo (the seabed, 29.5 m)
    assert 0.35 < lost.mean() < 0.65
    assert (sonar[:, 1] == max_range).tolist() != lost.tolist()  # beams drop independently


def test_warmed_up_kernels_are_not_recompiled_mid_run() -> None:
    from shoal.world.physics import kernel, narrowing
    from shoal.world.precompile import warm_up
    from shoal.world.runtime import sense_writer
    from shoal.world.sensors import compass, frames, nearby, noise, signal, sonar
    from shoal.world.terrain import mesh_kernel
    from shoal.world.water import model as water

    kernels = (sonar._sonar_lane, sonar._sonar_alone, sonar._silence, geometry.detect_pairs,
               signal._perceive, noise._finish, frames._into_body, frames._same, nearby._nearest,
               nearby._nearest_alone, nearby._grid,
               compass._wrap_compass, kernel.advance_bodies, kernel.wall_bodies,
               water._interpolate, sense_writer._write, mesh_kernel.triangle_heights,
               mesh_kernel.triangle_normals, narrowing._near_cells)
    pos = [[100.0, 100.0, -20.0], [110.0, 100.0, -20.0], [100.0, 120.0, -25.0]]
    model, state = make_world(pos, agent_emitting=[True, False, True], noise=True)
    warm_up(model)
    sense_writer.warm_up()
    before = [len(k.signatures) for k in kernels]
    compute_sensors(model, state, np.random.default_rng(0))
    alive = np.array([True, False, True])  # a dead agent: masks and ids built per tick
    bodies = replace(state.bodies, agent_alive=alive,
                     agent_heading=np.asfortranarray(state.bodies.agent_heading[::-1]))
    readings = compute_sensors(model, replace(state, bodies=bodies), np.random.default_rng(0))
    sense_writer.sense_messages(readings, [2, 0], 7, 0.07)
    xy = np.asarray(pos)[:, :2]
    model.terrain.mesh_height_at(xy)
    model.terrain.normal_at(xy)
    radius = np.full(3, 0.3)
    radius.setflags(write=False)  # as the body model's arrays are
    sweep = np.asarray(pos)
    narrowing.SeabedNarrowing.build(model.terrain).candidates(sweep, sweep + 0.01, radius)
    assert [len(k.signatures) for k in kernels] == before


def test_shared_trigonometry_follows_angles_changed_in_place() -> None:
    from shoal.world.sensors.frames import body_trig

    heading, pitch = np.array([0.0, 1.0]), np.array([0.0, 0.2])
    np.testing.assert_allclose(body_trig(heading, pitch)[:, 1], np.sin(heading))
    heading[0] = 0.5
    np.testing.assert_allclose(body_trig(heading, pitch)[:, 1], np.sin(heading))
    v = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(world_to_body(body_to_world(v, heading, pitch), heading, pitch), v,
                               atol=1e-12)


def test_noise_applies_to_empty_readings() -> None:
    spec = NoiseSpec(sigma=1.0, resolution=0.1, dropout=0.1)
    for shape in ((0,), (0, 3)):
        assert spec.apply(np.zeros(shape), np.random.default_rng(0), low=-1.0).shape == shape


def test_a_replaced_sensor_model_is_planned_afresh() -> None:
    model, state = make_world([[100.0, 100.0, -2.0]], sensors={"sonar": {"max_range": 60.0}})
    rng = np.random.default_rng(0)
    assert compute_sensors(model, state, rng)["sonar"][0].tolist() == [60.0, 60.0, 47.5]
    sonar = replace(model.sensors.sonar, max_range=10.0, beams_deg=((0.0, -90.0),))
    shorter = replace(model, sensors=replace(model.sensors, sonar=sonar))
    assert compute_sensors(shorter, state, rng)["sonar"][0].tolist() == [10.0]
    silent = replace(model, sensors=replace(model.sensors, suites={"auv": frozenset()}))
    assert "sonar" not in compute_sensors(silent, state, rng).fields
