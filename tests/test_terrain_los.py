"""Line of sight, first hits and ray ranges against the bilinear heightfield.

The library (the geometry kernels) and its numpy reference (``tests/reference/terrain_los.py``,
through its tree and its direct path) are both checked against full sampling.
"""

import numpy as np
import pytest
from reference import terrain_los as reference

from shoal.world.terrain import (
    Terrain,
    flat,
    line_of_sight,
    random_terrain,
    ray_terrain_distance,
    segment_terrain_hit,
)


def ridge(top=-5.0, floor=-30.0):
    """A north-south ridge at x = 50 m rising to ``top`` on a floor at ``floor``, 1 m cells."""
    x = np.arange(101.0)
    profile = np.maximum(floor, top - 2.0 * np.abs(x - 50))
    return Terrain(np.tile(profile, (61, 1)))


def use(impl, monkeypatch):
    """The library's (line_of_sight, segment_terrain_hit), or the reference's tree or direct."""
    if impl == "compiled":
        return line_of_sight, segment_terrain_hit
    monkeypatch.setattr(reference, "DIRECT_SAMPLES", 1 << 30 if impl == "direct" else 0)
    return reference.line_of_sight, reference.segment_terrain_hit


def brute_force(terrain, a, b, step):
    """Sample every segment in full with a Python loop: the definition."""
    visible = np.ones(len(a), bool)
    first = np.full(len(a), np.inf)
    for q in range(len(a)):
        n = max(1, int(np.ceil(np.hypot(*(b[q, :2] - a[q, :2])) / step)))
        points = a[q] + (np.arange(n + 1) / n)[:, None] * (b[q] - a[q])
        below = points[:, 2] < terrain.height_at(points[:, :2])
        if below.any():
            visible[q] = False
            first[q] = np.argmax(below) / n
    return visible, first


def test_flat_terrain_is_clear():
    t = flat(30.0, 200.0, 200.0)
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.uniform(0, 200, (500, 2)), rng.uniform(-29.9, 0, 500)])
    b = np.column_stack([rng.uniform(0, 200, (500, 2)), rng.uniform(-29.9, 0, 500)])
    assert line_of_sight(t, a, b).all()
    assert np.isinf(segment_terrain_hit(t, a, b)).all()


def test_ridge_blocks_low_lines_and_not_high_ones():
    t = ridge()
    a = np.array([[20.0, 30.0, -20.0], [20.0, 30.0, -3.0], [20.0, 30.0, -20.0], [35.0, 5, -20]])
    b = np.array([[80.0, 30.0, -20.0], [80.0, 30.0, -3.0], [40.0, 50.0, -20.0], [35.0, 55, -20]])
    assert line_of_sight(t, a, b).tolist() == [False, True, True, True]
    hit = segment_terrain_hit(t, a[:1], b[:1])[0]
    # the floor-level line meets the ridge flank where -5 - 2|x - 50| = -20, x = 42.5
    assert 20 + hit * 60 == pytest.approx(42.5, abs=1e-5)


def test_above_sea_level_is_blocked_unless_surface_is_off():
    t = flat(30.0, 100.0, 100.0)
    a = np.array([[10.0, 10.0, -5.0], [10.0, 10.0, 0.0], [10.0, 10.0, 2.0]])
    b = np.array([[90.0, 90.0, 1.0], [90.0, 90.0, 0.0], [90.0, 90.0, -3.0]])
    assert line_of_sight(t, a, b).tolist() == [False, True, False]
    assert line_of_sight(t, a, b, surface=False).all()


def test_island_blocks_even_with_surface_off():
    t = ridge(top=10.0)
    a, b = np.array([[20.0, 30.0, -1.0]]), np.array([[80.0, 30.0, -1.0]])
    assert not line_of_sight(t, a, b, surface=False)[0]


def test_buried_endpoint_blocks():
    t = flat(30.0, 100.0, 100.0)
    a, b = np.array([[10.0, 10.0, -31.0]]), np.array([[90.0, 10.0, -10.0]])
    assert not line_of_sight(t, a, b)[0]
    assert segment_terrain_hit(t, a, b)[0] == 0.0


@pytest.mark.parametrize(
    "roughness, relief, above, step",
    [
        (0.6, 20, (2, 20), 1.0),
        (0.85, 60, (1, 10), 1.0),
        (0.5, 40, (-3, 5), 0.7),
        (0.9, 40, (-5, 5), 3.0),
    ],
)
@pytest.mark.parametrize("impl", ["compiled", "tree", "direct"])
def test_matches_full_sampling(roughness, relief, above, step, impl, monkeypatch):
    line_of_sight, segment_terrain_hit = use(impl, monkeypatch)
    rng = np.random.default_rng(7)
    t = random_terrain(65, 150.0, 100.0, roughness, rng, relief=relief)
    xy = rng.uniform(-10, 160, (600, 2))
    pos = np.column_stack([xy, t.height_at(xy) + rng.uniform(*above, 600)])
    i, j = rng.integers(0, 600, (2, 1500))
    a, b = pos[i], pos[j]
    visible, first = brute_force(t, a, b, step)
    assert np.array_equal(line_of_sight(t, a, b, step=step, surface=False), visible)
    hit = segment_terrain_hit(t, a, b, step=step)
    assert np.array_equal(np.isfinite(hit), np.isfinite(first))
    n = np.maximum(1, np.ceil(np.hypot(*(b[:, :2] - a[:, :2]).T) / step))
    f = np.isfinite(first)
    # the refined crossing lies between the last sample above and the first below, on the seabed
    assert np.all(hit[f] <= first[f] + 1e-12) and np.all(hit[f] >= first[f] - 1 / n[f] - 1e-12)
    inside = f & (first > 0)
    p = a[inside] + hit[inside, None] * (b[inside] - a[inside])
    assert np.allclose(p[:, 2], t.height_at(p[:, :2]), atol=1e-6)


@pytest.mark.parametrize("impl", ["tree", "direct"])
def test_numpy_batching_matches_compiled(monkeypatch, impl):
    rng = np.random.default_rng(3)
    t = random_terrain(65, 100.0, 100.0, 0.8, rng, relief=30)
    xy = rng.uniform(0, 100, (120, 2))
    pos = np.column_stack([xy, t.height_at(xy) + rng.uniform(0, 8, 120)])
    i, j = np.triu_indices(120, 1)
    want_v = line_of_sight(t, pos[i], pos[j])
    want_h = segment_terrain_hit(t, pos[i], pos[j])
    numpy_line_of_sight, numpy_hit = use(impl, monkeypatch)
    monkeypatch.setattr(reference, "MAX_SEGMENTS", 97)
    monkeypatch.setattr(reference, "MAX_SAMPLES", 300)
    assert np.array_equal(numpy_line_of_sight(t, pos[i], pos[j]), want_v)
    hit = numpy_hit(t, pos[i], pos[j])
    found = np.isfinite(want_h)
    assert np.array_equal(np.isfinite(hit), found)
    # the same bracket between two samples (it may hold several crossings: either is right)
    a, b = pos[i][found], pos[j][found]
    n = np.maximum(1, np.ceil(np.hypot(*(b[:, :2] - a[:, :2]).T)))
    assert np.all(np.abs(hit[found] - want_h[found]) <= 1 / n + 1e-12)
    assert np.median(np.abs(hit[found] - want_h[found])) < 1e-9


def test_hit_fraction_on_flat_floor_is_exact():
    t = flat(30.0, 100.0, 100.0)
    a = np.array([[10.0, 10.0, -10.0], [10.0, 10.0, -10.0]])
    b = np.array([[10.0, 10.0, -50.0], [50.0, 10.0, -40.0]])
    # vertical: -10 -> -50 meets -30 at t = 0.5; slanted: -10 -> -40 meets it at t = 2/3
    assert segment_terrain_hit(t, a, b) == pytest.approx([0.5, 2 / 3], abs=1e-6)


def test_ray_distance_closed_forms():
    slope = 0.25
    gx = np.arange(0.0, 201.0, 4.0)
    t = Terrain(np.tile(-40.0 + slope * gx, (51, 1)), spacing=(4.0, 4.0))  # z = -40 + x / 4
    origins = np.array([[100.0, 100.0, -5.0], [100.0, 100.0, -5.0], [20.0, 50.0, -30.0]])
    dirs = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    d = ray_terrain_distance(t, origins, dirs, 100.0)
    # straight down: seabed at -15, 10 m below; east: -5 = -40 + x/4 at x = 140, 40 m away
    assert d[:2] == pytest.approx([10.0, 40.0], abs=1e-5)
    assert np.isinf(d[2])  # pointing up
    assert np.isinf(ray_terrain_distance(t, origins[:1], dirs[:1], 5.0)[0])
    # along a 45 degree dive toward the shallow side: -5 - s/√2 = -40 + (100 + s/√2)/4
    s = np.sqrt(2) * 10.0 / 1.25
    d = ray_terrain_distance(t, origins[:1], np.array([[1.0, 0.0, -1.0]]), [50.0])
    assert d[0] == pytest.approx(s, abs=1e-5)


def test_non_finite_endpoints_and_empty_input():
    t = flat(30.0, 10.0, 10.0)
    a = np.array([[1.0, 1.0, np.nan], [1.0, 1.0, -1.0]])
    b = np.array([[2.0, 2.0, -1.0], [2.0, 2.0, -1.0]])
    assert line_of_sight(t, a, b).tolist() == [False, True]
    hit = segment_terrain_hit(t, a, b)
    assert np.isnan(hit[0]) and np.isinf(hit[1])
    assert line_of_sight(t, np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ValueError, match="shape"):
        line_of_sight(t, np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="non-zero"):
        ray_terrain_distance(t, np.zeros((1, 3)), np.zeros((1, 3)), 5.0)
