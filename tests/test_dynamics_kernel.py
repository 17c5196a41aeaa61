"""The compiled dynamics pass equals the vectorised one (fins, buoyancy, thrust, drag, cap)."""

from __future__ import annotations

import numpy as np
import pytest
from reference.dynamics import advance_numpy

from shoal.world.bodies import BodyModel
from shoal.world.kinds import KindSpec
from shoal.world.physics.dynamics import advance


def bodies(n: int) -> BodyModel:
    kinds = [
        KindSpec.from_config("auv", {"mass": 15.0, "radius": 0.35, "speed_max": 2.0}, where="t"),
        KindSpec.from_config("node", {"mobile": False, "anchored": True}, where="t"),
        KindSpec.from_config("heavy", {"mass": 40.0, "buoyancy": -0.05, "fin_gain": 2.0},
                             where="t"),
    ]
    names = [("auv", "node", "heavy")[i % 3] for i in range(n)]
    return BodyModel.from_kinds(kinds, names)


@pytest.mark.parametrize("currents", [False, True])
@pytest.mark.parametrize("thrusting", [False, True])
@pytest.mark.parametrize("steering", [False, True])
def test_compiled_advance_matches_the_vectorised_one(currents, thrusting, steering) -> None:
    n = 60
    rng = np.random.default_rng(7)
    b = bodies(n)
    vel = rng.normal(0.0, 1.5, (n, 3))
    heading = rng.uniform(-np.pi, np.pi, n)
    heading[:3] = [np.pi - 1e-4, -np.pi + 1e-4, 3.0]  # fins may turn these past +-pi
    pitch = rng.uniform(-0.5, 0.5, n)
    density = rng.uniform(1020.0, 1028.0, n)
    current = rng.normal(0.0, 0.3, (n, 3)) if currents else None
    thrust = rng.uniform(-1.0, 1.0, (n, 3)) if thrusting else None
    fins = rng.uniform(-1.0, 1.0, (n, 2)) if steering else None
    if fins is not None:
        fins[::4, 1] = 0.0  # yaw only
    args = (b, vel, heading, pitch, density, current, thrust, fins, 9.81, 0.05)
    got, expected = advance(*args), advance_numpy(*args)
    np.testing.assert_allclose(got.vel, expected.vel, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got.heading, expected.heading, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.pitch, expected.pitch, rtol=0, atol=1e-12)
    if thrusting:
        np.testing.assert_allclose(got.thrust_power, expected.thrust_power, rtol=1e-12)
    else:
        assert got.thrust_power is None and expected.thrust_power is None
    if not steering:
        assert got.heading is heading and got.pitch is pitch


def test_compiled_world_edges_match_the_vectorised_ones() -> None:
    from reference.world_edges import world_edges_numpy

    from shoal.world.physics.bounds import world_edges

    rng = np.random.default_rng(3)
    pos = np.c_[rng.uniform(-2.0, 102.0, (400, 2)), rng.uniform(-30.0, -1.0, 400)]
    vel = rng.normal(0.0, 1.0, (400, 3))
    radius = rng.uniform(0.2, 1.5, 400)
    bounds = (0.0, 0.0, 100.0, 100.0)
    p1, v1, p2, v2 = pos.copy(), vel.copy(), pos.copy(), vel.copy()
    moved = world_edges(p1, v1, radius, bounds)
    expected = world_edges_numpy(p2, v2, radius, bounds)
    assert moved.tolist() == expected.tolist() and moved.size > 10
    assert np.array_equal(p1, p2) and np.array_equal(v1, v2)
    inside = np.c_[rng.uniform(10.0, 90.0, (5, 2)), np.full(5, -5.0)]
    assert world_edges(inside, np.zeros((5, 3)), np.ones(5), bounds) is None
