"""Kept neighbours (shoal.world.sensors.kept): a kept answer is always the grid's answer."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.world.sensors import compute_sensors, sonar
from shoal.world.sensors.kept import (
    KEEP_FROM,
    REACH_MARGIN,
    KeptNeighbours,
    keep_row,
    kept_row,
)
from shoal.world.sensors.nearby import nearest_bodies
from shoal.world.sensors.plan import plan_for


def _rebuild(near: KeptNeighbours, pos: np.ndarray, reach: float) -> None:
    """Every row's candidates from the grid, as a rebuilding tick of the sonar stores them."""
    near.rebuild = True
    assert near.begin(pos) == (True, 0.0)
    far = REACH_MARGIN * reach
    rows = np.arange(near.n)
    grid = nearest_bodies(pos, rows, near.m, far)
    best, found = np.empty(near.k), np.empty(near.k, np.int64)
    for i in rows:
        found_m = grid[i]
        best_m = np.where(found_m >= 0, np.sum((pos[found_m] - pos[i]) ** 2, axis=1), np.inf)
        keep_row(*near.arrays[:3], near.epoch, i, reach, far, best_m, found_m, best, found)
        assert found.tolist() == nearest_bodies(pos, np.array([i]), near.k, reach)[0].tolist()
    near.rebuild = False


def test_a_kept_answer_is_the_grids_while_bodies_move_jump_vanish_and_return() -> None:
    rng = np.random.default_rng(8)
    n, k, reach = 300, 6, 12.0
    pos = np.c_[rng.uniform(0.0, 30.0, (n, 2)), rng.uniform(-10.0, -2.0, n)]
    near = KeptNeighbours(n, k)
    _rebuild(near, pos, reach)
    best, found = np.empty(k), np.empty(k, np.int64)
    kept = fell_back = 0
    for tick in range(60):
        pos = pos + rng.normal(0.0, 0.02, pos.shape)
        if tick in (10, 40):
            pos[rng.integers(n)] = rng.uniform(0.0, 30.0, 3) * [1, 1, -0.3]  # one body jumps
        if tick == 20:
            pos[5] = np.nan  # a body without a position: neither found nor searched from
        if tick == 30:
            pos[5] = [15.0, 15.0, -5.0]  # ... and back: it could be anywhere, keep nothing
        if tick % 15 == 14:
            _rebuild(near, pos, reach)
        _, slack = near.begin(pos)
        for i in range(n):
            if kept_row(*near.arrays[:4], near.epoch, pos, i, slack, reach, best, found):
                kept += 1
                grid = nearest_bodies(pos, np.array([i]), k, reach)[0]
                assert found.tolist() == grid.tolist(), (tick, i)
            else:
                fell_back += 1
    assert kept > 2 * fell_back > 0


def _moved(state, pos: np.ndarray):
    return replace(state, bodies=replace(state.bodies, agent_pos=pos))


def test_the_sonar_reads_the_same_with_kept_neighbours_or_without(monkeypatch) -> None:
    """A moving crowd, 40 ticks: the same sonar bytes as a sonar asking the grid every tick
    (a fresh plan each tick), on two lanes (400 carriers) and on one; 60 carriers keep none."""
    for n, side, one_lane in ((400, 20.0, ""), (400, 20.0, "1"), (60, 8.0, "")):
        monkeypatch.setenv("SHOAL_WORLD_LANES", one_lane)
        rng = np.random.default_rng(n)
        pos = np.c_[rng.uniform(100.0, 100.0 + side, (n, 2)), rng.uniform(-15.0, -5.0, n)]
        heading = rng.uniform(-np.pi, np.pi, n)
        model, state = make_world(pos.tolist(), noise=True, heading=heading.tolist(),
                                  sensors={"sonar": {"beams": [[a, e] for a in (-30, 0, 30)
                                                               for e in (-20, 0, 20)]}})
        for tick in range(40):
            pos = pos + rng.normal(0.0, 0.03, pos.shape)
            state = _moved(state, pos)
            got = compute_sensors(model, state, np.random.default_rng(tick))["sonar"]
            fresh = replace(model, sensors=replace(model.sensors))
            want = compute_sensors(fresh, state, np.random.default_rng(tick))["sonar"]
            assert np.array_equal(got, want, equal_nan=True), (n, one_lane, tick)
        near = plan_for(model.sensors, model.bodies).scratch.get("sonar")
        if n < KEEP_FROM:
            assert near is None
        else:
            assert near.hits > 20 * n and near.rebuilds < 10
        assert (got < model.sensors.sonar.max_range - 1.0).sum() > n // 2  # bodies echo


def test_a_second_thread_sensing_meanwhile_keeps_its_own_candidates() -> None:
    """While one computation holds the kept candidates (a running world's tick), another (a
    ctl set's check, on another thread) gets fresh ones: the same readings, and the held
    candidates are not touched."""
    rng = np.random.default_rng(2)
    n = 300
    pos = np.c_[rng.uniform(100.0, 120.0, (n, 2)), rng.uniform(-15.0, -5.0, n)]
    model, state = make_world(pos.tolist())
    first = compute_sensors(model, state, np.random.default_rng(0))["sonar"]
    near = plan_for(model.sensors, model.bodies).scratch["sonar"]
    seen = (near.hits, near.misses, near.rebuilds, near.kept.copy())
    with near.lock:
        again = compute_sensors(model, _moved(state, pos + 0.01), np.random.default_rng(0))
    assert (near.hits, near.misses, near.rebuilds) == seen[:3]
    assert np.array_equal(near.kept, seen[3])
    fresh = replace(model, sensors=replace(model.sensors))
    want = compute_sensors(fresh, _moved(state, pos + 0.01), np.random.default_rng(0))
    assert np.array_equal(again["sonar"], want["sonar"], equal_nan=True)
    assert first.shape == again["sonar"].shape


def test_a_sensor_failing_after_the_launch_leaves_the_candidates_free() -> None:
    """The sonar is launched before the others; when one ahead of it in the order fails, the
    tick raises and the sonar is finished all the same, so the next tick keeps using its
    candidates."""
    rng = np.random.default_rng(4)
    n = 300
    pos = np.c_[rng.uniform(100.0, 120.0, (n, 2)), rng.uniform(-15.0, -5.0, n)]
    model, state = make_world(pos.tolist())

    def broken(model, state, rng):
        raise RuntimeError("a broken collision sensor")

    failing = replace(model, sensors=replace(model.sensors, catalog=tuple(
        replace(s, compute=broken) if s.name == "collision" else s
        for s in model.sensors.catalog)))
    assert [s.name for s in failing.sensors.catalog].index("collision") < [
        s.name for s in failing.sensors.catalog].index("sonar")
    with pytest.raises(RuntimeError, match="a broken collision sensor"):
        compute_sensors(failing, state, np.random.default_rng(0))
    near = plan_for(failing.sensors, failing.bodies).scratch["sonar"]
    assert not near.lock.locked()
    sonar.sonar(failing, _moved(state, pos + 0.01), np.random.default_rng(0))
    assert near.hits == n  # the same candidates, kept for every row on the next tick
