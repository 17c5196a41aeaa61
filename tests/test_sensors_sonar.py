"""Sonar ranges against closed forms: flat and tilted seabeds, spheres ahead, max range."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.world.sensors import compute_sensors
from shoal.world.terrain import Terrain

BEAMS = {"beams": [[0, 0], [0, -90], [0, -45], [90, 0], [0, 90]], "max_range": 60.0}


def sonar(model, state):
    return compute_sensors(model, state, np.random.default_rng(0))["sonar"]


def test_straight_down_to_a_flat_seabed_is_depth_minus_radius() -> None:
    model, state = make_world([[100.0, 100.0, -20.0], [200.0, 50.0, -45.0]],
                              sensors={"sonar": BEAMS}, heading=[0.3, 2.0])
    got = sonar(model, state)
    r = 0.5
    np.testing.assert_allclose(got[:, 1], [50.0 - 20.0 - r, 50.0 - 45.0 - r], atol=1e-4)
    # 45° down: from the hull point along the beam
    s = math.sin(math.radians(45.0))
    np.testing.assert_allclose(got[:, 2], [(30.0 - r * s) / s, (5.0 - r * s) / s], atol=1e-4)
    # level and upward beams see nothing within range
    assert got[:, [0, 3, 4]].tolist() == [[60.0] * 3, [60.0] * 3]


def test_beyond_max_range_reads_max_range() -> None:
    model, state = make_world([[100.0, 100.0, -2.0]], sensors={"sonar": {"max_range": 10.0}})
    assert sonar(model, state)[0].tolist() == [10.0] * 3


def test_a_sphere_ahead_is_at_distance_minus_both_radii() -> None:
    h = math.radians(40.0)
    d = 12.0
    a = np.array([100.0, 100.0, -20.0])
    b = a + d * np.array([math.cos(h), math.sin(h), 0.0])
    model, state = make_world([a, b], sensors={"sonar": BEAMS}, heading=[h, 0.0])
    got = sonar(model, state)
    assert got[0, 0] == pytest.approx(d - 0.5 - 0.5, abs=1e-9)
    # the second body, heading east, sees the first off its left/right only if aligned: not here
    assert got[1, 0] == 60.0


def test_bodies_can_be_switched_off() -> None:
    model, state = make_world([[100.0, 100.0, -20.0], [110.0, 100.0, -20.0]],
                              sensors={"sonar": {**BEAMS, "bodies": False}})
    assert sonar(model, state)[0, 0] == 60.0


def test_tilted_seabed_down_beam_hits_the_plane() -> None:
    # plane z = -50 + 0.1 x sampled on a grid: bilinear is exact on a plane
    xs = np.arange(129) * 4.0
    heights = np.tile(-50.0 + 0.1 * xs, (129, 1))
    terrain = Terrain(heights, spacing=(4.0, 4.0))
    x = np.array([30.0, 101.0, 333.3])
    pos = np.c_[x, np.full(3, 200.0), np.full(3, -5.0)]
    model, state = make_world(pos, terrain=terrain, sensors={"sonar": BEAMS})
    got = sonar(model, state)[:, 1]
    np.testing.assert_allclose(got, -5.0 - (-50.0 + 0.1 * x) - 0.5, atol=1e-4)
