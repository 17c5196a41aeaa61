"""The router's hierarchical line of sight equals full sampling (the numpy terrain rule)."""

import numpy as np
import pytest
from reference import terrain_los
from reference.router_los import clear_numpy

from shoal.errors import ShoalError
from shoal.rng import stream
from shoal.router.los import LineOfSight
from shoal.world.terrain import Terrain, line_of_sight, random_terrain


@pytest.fixture(scope="module")
def terrain():
    return random_terrain(65, 256.0, 192.0, 0.6, stream(3, "terrain"), depth=30, relief=20)


def _segments(terrain, rng, k, low=0.5, high=12.0):
    xy = rng.uniform(-10.0, 266.0, (2 * k, 2))
    z = terrain.height_at(xy) + rng.uniform(low, high, 2 * k)
    pos = np.column_stack([xy, z])
    return pos[:k], pos[k:]


@pytest.mark.parametrize("step", [1.0, 2.5])
def test_equals_terrain_line_of_sight(terrain, step):
    rng = np.random.default_rng(1)
    a, b = _segments(terrain, rng, 4000)
    # some above the surface, some buried endpoints, some vertical, a non-finite one
    a[:50, 2] = rng.uniform(0.1, 3.0, 50)
    b[50:100, 2] = terrain.height_at(b[50:100, :2]) - 0.5
    b[100:120, :2] = a[100:120, :2]
    a[120] = np.nan
    los = LineOfSight.from_terrain(terrain, step=step, engine="router")
    mine = los.clear(a, b)
    theirs = terrain_los.line_of_sight(terrain, a, b, step=step)
    assert np.array_equal(line_of_sight(terrain, a, b, step=step), theirs)
    assert np.array_equal(mine, theirs)
    assert np.array_equal(clear_numpy(los, a, b), theirs)
    assert np.array_equal(LineOfSight.from_terrain(terrain, step=step).clear(a, b), theirs)
    assert 0.2 < mine.mean() < 0.95  # a mixed sample
    assert np.array_equal(los.clear(b, a), mine)  # symmetric


@pytest.mark.parametrize("engine", ["terrain", "router"])
def test_surface_bound_switch(terrain, engine):
    los = LineOfSight.from_terrain(terrain, engine=engine)
    a = np.array([[10.0, 10.0, -1.0]])
    b = np.array([[200.0, 150.0, 5.0]])
    assert not los.clear(a, b)[0]
    assert los.clear(a, b, surface=False)[0] == line_of_sight(terrain, a, b, surface=False)[0]
    assert clear_numpy(los, a, b, surface=False)[0] == los.clear(a, b, surface=False)[0]
    with pytest.raises(ValueError):
        LineOfSight.from_terrain(terrain, engine="magic")


@pytest.mark.parametrize("engine", ["terrain", "router"])
def test_ridge_blocks_and_clear_water_does_not(engine):
    x = np.linspace(0, 100, 101)
    heights = np.tile(np.where(np.abs(x - 50) < 3, -5.0, -30.0), (51, 1))
    ridge = Terrain(heights=heights, origin=(0.0, 0.0), spacing=(1.0, 1.0))
    los = LineOfSight.from_terrain(ridge, engine=engine)
    a = np.array([[20.0, 25.0, -25.0], [20.0, 25.0, -2.0], [20.0, 25.0, -25.0]])
    b = np.array([[80.0, 25.0, -25.0], [80.0, 25.0, -2.0], [40.0, 25.0, -25.0]])
    assert list(los.clear(a, b)) == [False, True, True]


def test_clear_among_matches_pairs(terrain):
    rng = np.random.default_rng(2)
    a, _ = _segments(terrain, rng, 40)
    los = LineOfSight.from_terrain(terrain)
    vis = los.clear_among(a)
    i, j = np.nonzero(~np.eye(40, dtype=bool))
    assert np.array_equal(vis[i, j], line_of_sight(terrain, a[i], a[j]))
    assert np.array_equal(vis, vis.T)


@pytest.mark.parametrize("engine", ["terrain", "router"])
def test_threads_give_the_answers_of_one_pass(terrain, engine, monkeypatch):
    rng = np.random.default_rng(4)
    a, b = _segments(terrain, rng, 9000)  # chunks of 2048 and more: several threads
    los = LineOfSight.from_terrain(terrain, engine=engine)
    monkeypatch.setenv("SHOAL_ROUTER_THREADS", "1")
    one = los.clear(a, b)
    monkeypatch.setenv("SHOAL_ROUTER_THREADS", "3")
    assert np.array_equal(los.clear(a, b), one)
    assert np.array_equal(one, line_of_sight(terrain, a, b))
    monkeypatch.setenv("SHOAL_ROUTER_THREADS", "none")
    with pytest.raises(ShoalError, match="SHOAL_ROUTER_THREADS"):
        los.clear(a, b)
