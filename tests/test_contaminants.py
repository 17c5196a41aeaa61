"""Droplets: terminal rise, drift with the current, diffusion, release rate, seabed, surfacing."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.rng import stream
from shoal.world.contaminants import (
    ContaminantModel,
    DropletSource,
    ParticleState,
    droplet_concentration_at,
    droplets,
    initial_particles,
    oil_volume_fraction_at,
    step_particles,
)
from shoal.world.water import WaterModel

WHERE = "scenarios/t.toml: contaminants"
G = 9.81


class FlatSeabed:
    """A flat seabed at ``depth`` (tests only: what the contaminants use of a terrain)."""

    def __init__(self, height: float = -100.0, origin=(-1000.0, -1000.0), size=2000.0):
        self.height, self.origin, self.size_x, self.size_y = height, origin, size, size

    def height_at(self, xy):
        return np.full(np.asarray(xy).shape[0], self.height)


def world(contaminants: dict, *, dt=0.05, water: dict | None = None, seabed=-100.0):
    return SimpleNamespace(
        dt=dt,
        gravity=G,
        water=WaterModel.from_config(water or {}, where="t: water", deepest=-seabed),
        terrain=FlatSeabed(seabed),
        contaminants=ContaminantModel.from_config(contaminants, where=WHERE),
    )


def one_source(**source) -> dict:
    base = {"position": [0.0, 0.0, -40.0], "rate": 0.0, "diameter": 5e-4, "oil_density": 850.0}
    return {**base, **source}


def burst(n: int, dt: float, **source) -> dict:
    """A source that releases exactly n droplets in the first step."""
    return one_source(rate=n / dt, stop=dt, **source)


def run(model, steps: int, seed: int = 1) -> tuple[ParticleState, list]:
    state = initial_particles(model.contaminants)
    rng = stream(seed, "contaminants")
    surfaced = []
    for _ in range(steps):
        state, up = step_particles(model, state, rng)
        surfaced.append(up)
    return state, surfaced


def test_terminal_velocity_limits():
    mu = 1.08e-3
    d = np.array([2e-5])
    stokes = G * (1027 - 850) * d**2 / (18 * mu)
    got = droplets.terminal_velocity(d, np.array([850.0]), np.array([1027.0]), gravity=G,
                                     viscosity=mu)
    assert got == pytest.approx(stokes, rel=2e-3)
    d = np.array([2e-2])
    newton = np.sqrt(4 * G * (1027 - 850) * d / (3 * 0.44 * 1027))
    got = droplets.terminal_velocity(d, np.array([850.0]), np.array([1027.0]), gravity=G,
                                     viscosity=1e-9, drag_coefficient=0.44)
    assert got == pytest.approx(newton, rel=1e-6)
    sink = droplets.terminal_velocity(d, np.array([1200.0]), np.array([1027.0]), gravity=G,
                                      viscosity=mu)
    assert sink[0] < 0
    still = droplets.terminal_velocity(d, np.array([1027.0]), np.array([1027.0]), gravity=G,
                                       viscosity=mu)
    assert still[0] == 0.0


def _schiller_naumann_terminal(d: float, rho_o: float, rho_w: float, mu: float) -> float:
    """The terminal speed from the force balance solved by bracketing, independent of the model."""
    from scipy.optimize import brentq

    def imbalance(u: float) -> float:
        re = rho_w * u * d / mu
        cd = 24.0 / re * (1.0 + 0.15 * re**0.687)
        weight = (np.pi * d**3 / 6) * (rho_w - rho_o) * G
        return weight - 0.5 * rho_w * cd * (np.pi * d * d / 4) * u * u

    return brentq(imbalance, 1e-12, 10.0, xtol=1e-15)


@pytest.mark.parametrize("diameter, published", [(1e-4, None), (5e-4, 0.0143), (3e-3, None)])
def test_terminal_speed_follows_the_standard_drag_curve(diameter, published):
    """0.1, 0.5 and 3 mm crude-oil droplets (850 kg/m³) in sea water: Schiller–Naumann's speeds.

    A Stokes + constant-C_D sum gave 1.92 cm/s at 0.5 mm (C_D ≈ 3.1 at Re ≈ 7) against
    1.43 cm/s on the standard curve (C_D ≈ 5.5).
    """
    mu, rho_w = 1.08e-3, 1027.0
    got = droplets.terminal_velocity(np.array([diameter]), np.array([850.0]),
                                     np.array([rho_w]), gravity=G, viscosity=mu)[0]
    want = _schiller_naumann_terminal(diameter, 850.0, rho_w, mu)
    assert got == pytest.approx(want, rel=1e-9)
    if published is not None:
        assert got == pytest.approx(published, abs=5e-5)
    re = rho_w * got * diameter / mu
    cd = droplets.drag_coefficient(np.array([re]), 0.44)[0]
    assert cd * re * re == pytest.approx(
        4 / 3 * G * (rho_w - 850.0) * rho_w * diameter**3 / mu**2, rel=1e-9)


def test_drag_curve_joins_newton_plateau_continuously():
    re = np.geomspace(1e-3, 1e5, 2001)
    cd = droplets.drag_coefficient(re, 0.44)
    assert cd[0] == pytest.approx(24.0 / re[0], rel=2e-3)   # Stokes
    assert np.all(np.diff(cd) <= 0.0)                      # monotone in Re
    assert np.max(np.abs(np.diff(np.log(cd)))) < 0.02       # no jump where the branches meet
    assert cd[-1] == 0.44


@pytest.mark.parametrize("diameter", [1e-4, 5e-4, 3e-3])
def test_droplets_rise_at_the_closed_form_terminal_velocity(diameter):
    dt, steps = 0.05, 400
    model = world({"diffusivity": 0.0, "release": "steady",
                   "sources": [burst(3, dt, diameter=diameter)]}, dt=dt)
    state, _ = run(model, steps)
    z = state.particle_pos[state.particle_active, 2]
    assert z.size == 3
    mid = 0.5 * (-40.0 + z[0])
    rho_w = model.water.density_at([mid])
    want = droplets.terminal_velocity(np.array([diameter]), np.array([850.0]), rho_w,
                                      gravity=G, viscosity=model.water.viscosity)[0]
    rise = (z + 40.0) / (steps * dt)
    assert np.allclose(rise, want, rtol=0.01)
    assert np.allclose(state.particle_vel[state.particle_active, 2], want, rtol=0.01)


def test_droplets_drift_downstream_at_the_current_speed():
    dt, steps = 0.05, 400
    model = world({"diffusivity": 0.0, "release": "steady", "sources": [burst(2, dt)]}, dt=dt,
                  water={"current": {"kind": "constant", "velocity": [0.3, -0.1, 0.0]}})
    state, _ = run(model, steps)
    xy = state.particle_pos[state.particle_active, :2]
    assert np.allclose(xy / (steps * dt), [0.3, -0.1], rtol=0.01)


def test_diffusion_spreads_with_variance_2kt():
    dt, steps, n, k, kv = 0.1, 100, 4000, 0.05, 0.01
    model = world({"diffusivity": k, "vertical_diffusivity": kv, "release": "steady",
                   "capacity": n, "sources": [burst(n, dt)]}, dt=dt)
    state, _ = run(model, steps, seed=11)
    pos = state.particle_pos[state.particle_active]
    assert pos.shape[0] == n
    t = steps * dt
    # the sample variance of n normal draws has relative standard error sqrt(2 / (n - 1))
    tolerance = 4.0 * math.sqrt(2.0 / (n - 1))
    for axis, kk in ((0, k), (1, k), (2, kv)):
        assert np.var(pos[:, axis]) == pytest.approx(2 * kk * t, rel=tolerance)
    assert abs(np.mean(pos[:, 0])) < 4 * math.sqrt(2 * k * t / n)


def test_poisson_release_matches_the_rate():
    dt, steps, rate = 0.1, 500, 100.0
    model = world({"capacity": 60000, "diffusivity": 0.0,
                   "sources": [one_source(rate=rate)]}, dt=dt)
    state, _ = run(model, steps, seed=3)
    expected = rate * dt * steps
    assert state.released == state.count
    assert abs(state.released - expected) < 4 * math.sqrt(expected)


def test_steady_release_is_exact_and_respects_the_window():
    dt = 0.1
    model = world({"release": "steady", "capacity": 1000, "diffusivity": 0.0,
                   "sources": [one_source(rate=7.3, start=1.0, stop=11.0)]}, dt=dt)
    state, _ = run(model, 150)
    assert state.released == math.floor(7.3 * 10.0 + 1e-6)


def test_full_capacity_counts_dropped_droplets():
    dt = 0.1
    model = world({"release": "steady", "capacity": 50, "diffusivity": 0.0,
                   "sources": [one_source(rate=100.0)]}, dt=dt)
    state, _ = run(model, 10)
    assert state.count == 50 and state.released == 50 and state.dropped == 50


def test_surfacing_returns_positions_and_conserves_volume():
    dt = 0.05
    model = world({"release": "poisson", "capacity": 5000, "diffusivity": 0.01,
                   "sources": [one_source(position=[5.0, 2.0, -0.5], rate=200.0,
                                          diameter=1e-3, diameter_spread=0.3)]}, dt=dt,
                  water={"current": {"kind": "constant", "velocity": [0.1, 0.0, 0.0]}})
    state, surfaced = run(model, 200)
    xy = np.concatenate([s.xy for s in surfaced])
    volume = np.concatenate([s.volume for s in surfaced])
    assert xy.shape[0] == state.surfaced > 100
    assert volume.sum() == pytest.approx(state.surfaced_volume, rel=1e-12)
    assert np.mean(xy[:, 0]) > 5.0  # carried downstream on the way up
    in_water = state.particle_volume[state.particle_active].sum()
    # everything released is either still in the water or surfaced (nothing lost here)
    assert state.released == state.count + state.surfaced
    assert in_water + volume.sum() == pytest.approx(state.released_volume, rel=1e-12)
    assert np.all(volume > 0)


def test_sinking_droplets_stay_above_the_seabed():
    dt = 0.05
    model = world({"release": "steady", "diffusivity": 0.02,
                   "sources": [burst(50, dt, position=[0.0, 0.0, -9.5], oil_density=1100.0,
                                     diameter=2e-3)]}, dt=dt, seabed=-10.0)
    state, _ = run(model, 400)
    active = state.particle_active
    assert state.count == 50
    assert np.all(state.particle_pos[active, 2] >= -10.0 + state.particle_radius[active] - 1e-12)


def test_droplets_leaving_the_terrain_are_lost():
    dt = 0.5
    model = world({"release": "steady", "diffusivity": 0.0,
                   "sources": [burst(5, dt, position=[995.0, 0.0, -50.0])]}, dt=dt,
                  water={"current": {"kind": "constant", "velocity": [1.0, 0.0, 0.0]}})
    state, _ = run(model, 20)
    assert state.lost == 5 and state.count == 0


def test_droplets_move_every_motion_dt_with_the_same_result():
    table = {"diffusivity": 0.02, "motion_dt": 0.05,
             "sources": [one_source(rate=40.0, diameter_spread=0.3)]}
    water = {"current": {"kind": "constant", "velocity": [0.1, 0.05, 0.0]}}
    coarse, _ = run(world(table, dt=0.05, water=water), 100, seed=8)
    fine_model = world(table, dt=0.01, water=water)
    state = initial_particles(fine_model.contaminants)
    rng = stream(8, "contaminants")
    moved = 0
    for _ in range(500):
        before = state
        state, _ = step_particles(fine_model, state, rng)
        moved += state.particle_pos is not before.particle_pos
    assert moved == 100 and state.time == pytest.approx(5.0)
    assert state.released == coarse.released > 150
    a = state.particle_active
    assert np.array_equal(a, coarse.particle_active)
    assert np.allclose(state.particle_pos[a], coarse.particle_pos[a], rtol=0, atol=1e-9)
    # between moves the state, and its k-d tree, are shared
    tree = state.tree()
    waiting, _ = step_particles(fine_model, state, rng)
    assert waiting.tree() is tree and waiting.time == pytest.approx(state.time + 0.01)


def test_a_burst_in_one_short_step_is_released_whole():
    model = world({"release": "steady", "diffusivity": 0.0, "sources": [burst(7, 0.01)]},
                  dt=0.01)
    state, _ = run(model, 20)
    assert state.released == 7


def test_determinism_under_a_seed():
    model = world({"diffusivity": 0.05, "sources": [one_source(rate=30.0, diameter_spread=0.5)]})
    a, _ = run(model, 100, seed=5)
    b, _ = run(model, 100, seed=5)
    c, _ = run(model, 100, seed=6)
    assert np.array_equal(a.particle_pos, b.particle_pos)
    assert np.array_equal(a.particle_radius, b.particle_radius)
    assert not np.array_equal(a.particle_pos, c.particle_pos)


def test_disabled_costs_nothing_and_changes_nothing():
    model = world({"enabled": False, "sources": [one_source(rate=10.0)]})
    assert not model.contaminants.active
    state = initial_particles(model.contaminants)
    assert state.particle_pos.shape == (0, 3)
    new, surfaced = step_particles(model, state, stream(1, "c"))
    assert new is state and len(surfaced) == 0
    model = replace_model(model, ContaminantModel())
    assert step_particles(model, state, stream(1, "c"))[0] is state


def replace_model(model, cm):
    return SimpleNamespace(**{**vars(model), "contaminants": cm})


def placed(points: np.ndarray, radius: float = 1e-3) -> ParticleState:
    source = DropletSource(position=np.zeros(3), rate=0.0)
    state = initial_particles(ContaminantModel(enabled=True, capacity=len(points) + 3,
                                               sources=(source,)))
    active = state.particle_active.copy()
    active[: len(points)] = True
    pos = state.particle_pos.copy()
    pos[: len(points)] = points
    return replace(state, particle_pos=pos, particle_active=active,
                   particle_radius=np.full(active.shape, radius))


def test_concentration_counts_droplets_in_the_sphere():
    points = np.array([[0.0, 0, -5], [0.5, 0, -5], [0, 0.9, -5], [3.0, 0, -5]])
    state = placed(points)
    q = np.array([[0.0, 0.0, -5.0], [3.0, 0.0, -5.0], [50.0, 0, 0]])
    sphere = 4 / 3 * math.pi
    got = droplet_concentration_at(None, state, q, 1.0)
    assert got == pytest.approx([3 / sphere, 1 / sphere, 0.0])
    frac = oil_volume_fraction_at(None, state, q, 1.0)
    assert frac == pytest.approx(np.array([3, 1, 0]) * (4 / 3 * math.pi * 1e-9) / sphere)


def test_concentration_matches_brute_force():
    rng = np.random.default_rng(4)
    points = rng.uniform(-10, 10, (3000, 3))
    state = placed(points)
    q = rng.uniform(-10, 10, (500, 3))
    d = np.linalg.norm(q[:, None, :] - points[None, :, :], axis=-1)
    want = (d <= 1.5).sum(axis=1) / (4 / 3 * math.pi * 1.5**3)
    assert np.allclose(droplet_concentration_at(None, state, q, 1.5), want)
    dense = placed(np.vstack([rng.normal(0, 0.05, (50, 3)), [[5.0, 5.0, 5.0]]]))
    got = droplet_concentration_at(None, dense, np.array([[0.0, 0, 0], [5, 5, 5.5]]), 1.0)
    assert got == pytest.approx(np.array([50, 1]) / (4 / 3 * math.pi))
    empty = initial_particles(ContaminantModel())
    assert np.all(droplet_concentration_at(None, empty, q, 1.5) == 0)


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"capacity": -1}, "capacity"),
        ({"diffusivity": -0.1}, "diffusivity"),
        ({"release": "burst"}, "release"),
        ({"enabled": "yes"}, "enabled"),
        ({"sources": [{"rate": 1}]}, "sources[0].position"),
        ({"sources": [{"position": [0, 0, -1], "diameter": 0}]}, "sources[0].diameter"),
        ({"sources": [{"position": [0, 0, -1], "start": 5, "stop": 1}]}, "sources[0].stop"),
        ({"sources": [{"position": [0, 0, -1], "colour": "black"}]}, "sources[0].colour"),
        ({"sources": "oil"}, "sources"),
        ({"capacityy": 5}, "capacityy"),
    ],
)
def test_config_errors_name_the_key(table, key):
    with pytest.raises(ScenarioError) as err:
        ContaminantModel.from_config(table, where=WHERE)
    assert err.value.where == f"{WHERE}.{key}"
