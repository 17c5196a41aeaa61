"""Body dynamics against closed forms: terminal velocities, current drift, fins, speed cap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state, uniform_water
from shoal.world.kinds import KindSpec
from shoal.world.model import Features
from shoal.world.step import step
from shoal.world.terrain import flat
from shoal.world.water.currents import CurrentField

G = 9.81
DEEP = flat(490.0, 200.0, 200.0)
NO_COLLISION = Features(collision=False)


def run(model, state, actions=None, steps=1, seed=0):
    actions = actions or Actions.none(model.num_agents)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        state = step(model, state, actions, rng)
    return state


def forward(n: int, thrust=(1.0, 0.0, 0.0), fins=(0.0, 0.0)) -> Actions:
    actions = Actions.none(n)
    actions.present[:] = True
    actions.thrust[:] = thrust
    actions.fins[:] = fins
    return actions


def test_sinking_heavy_body_reaches_closed_form_terminal_velocity():
    kind = KindSpec("weight", mass=60.0, volume=0.03, drag_coefficient=0.9, speed_max=20.0)
    model = make_model(DEEP, (kind,), features=NO_COLLISION)
    state = run(model, make_state(model, [[100.0, 100.0, -20.0]]), steps=2000)
    z = state.bodies.agent_pos[0, 2]
    rho = float(model.water.density_at(np.array([z]))[0])
    area = math.pi * 0.3**2
    v_t = math.sqrt(2 * (kind.mass - rho * kind.volume) * G / (rho * kind.drag_coefficient * area))
    vz = state.bodies.agent_vel[0, 2]
    assert vz < 0
    assert abs(-vz - v_t) / v_t < 0.01
    np.testing.assert_allclose(state.bodies.agent_vel[0, :2], 0.0, atol=1e-12)


def test_buoyant_body_rises_at_closed_form_terminal_speed():
    kind = KindSpec("float", mass=20.0, volume=0.03, drag_coefficient=0.6, speed_max=20.0)
    model = make_model(DEEP, (kind,), features=NO_COLLISION)
    state = run(model, make_state(model, [[100.0, 100.0, -400.0]]), steps=1500)
    z = state.bodies.agent_pos[0, 2]
    assert -400.0 < z < -1.0
    rho = float(model.water.density_at(np.array([z]))[0])
    area = math.pi * 0.3**2
    v_t = math.sqrt(2 * (rho * kind.volume - kind.mass) * G / (rho * kind.drag_coefficient * area))
    assert abs(state.bodies.agent_vel[0, 2] - v_t) / v_t < 0.01


def test_no_downward_thrust_means_floating_up_to_the_surface():
    model = make_model(flat(40.0, 50.0, 50.0))  # the default kind is slightly buoyant
    state = run(model, make_state(model, [[25.0, 25.0, -10.0]]), steps=12000)
    r = model.bodies.agent_radius[0]
    assert state.bodies.agent_pos[0, 2] == -r
    assert state.bodies.agent_vel[0, 2] <= 0.0


def test_neutral_body_in_a_constant_current_reaches_the_current_velocity():
    current = np.array([0.4, -0.25, 0.0])
    water = uniform_water(current=CurrentField.constant(current))
    z0 = -50.0
    rho = float(water.density_at(np.array([z0]))[0])
    kind = KindSpec("drifter", mobile=False, mass=20.0, volume=20.0 / rho)
    model = make_model(DEEP, (kind,), water=water, features=NO_COLLISION)
    steps = 6000
    state = run(model, make_state(model, [[20.0, 100.0, z0]]), steps=steps)
    # quadratic drag: the slip u = w - v decays as u0 / (1 + c u0 t), c = rho C_d A / (2 M),
    # M = m + C_a rho V the mass with the water it carries (the slip's inertia)
    c = rho * 0.5 * kind.drag_coefficient * kind.drag_area / (
        kind.mass + kind.added_mass * rho * kind.volume)
    u0, t = np.linalg.norm(current), steps * model.dt
    slip = current - state.bodies.agent_vel[0]
    assert abs(np.linalg.norm(slip) - u0 / (1 + c * u0 * t)) < 0.02 * u0 / (1 + c * u0 * t)
    np.testing.assert_allclose(slip / np.linalg.norm(slip), current / u0, atol=1e-9)
    assert np.linalg.norm(slip) < 0.016 * u0
    assert abs(state.bodies.agent_pos[0, 2] - z0) < 0.05


def test_drag_is_relative_to_the_water():
    """A body moving with the current feels no drag: it keeps its velocity exactly."""
    current = np.array([0.3, 0.1, 0.0])
    water = uniform_water(current=CurrentField.constant(current))
    kind = KindSpec("drifter", mobile=False, volume=20.0 / 1027.0)
    model = make_model(DEEP, (kind,), water=water, gravity=0.0, features=NO_COLLISION)
    state = run(model, make_state(model, [[20.0, 20.0, -50.0]], vel=[current]), steps=10)
    np.testing.assert_allclose(state.bodies.agent_vel[0], current, atol=1e-15)


def test_fins_turn_a_moving_body_and_not_a_stationary_one():
    kind = KindSpec("auv", fin_gain=0.5, drag_coefficient=0.0, thrust_max=(0.0, 0.0, 0.0))
    model = make_model(DEEP, (kind,), n=2, gravity=0.0, features=NO_COLLISION)
    speed = 1.0
    state = make_state(model, [[50, 50, -50], [80, 80, -50]], vel=[[speed, 0, 0], [0, 0, 0]])
    steps = 100
    state = run(model, state, forward(2, thrust=(0, 0, 0), fins=(1.0, 0.0)), steps=steps)
    turned = 0.5 * speed * 1.0 * model.dt * steps  # fin_gain * speed * command * time
    np.testing.assert_allclose(state.bodies.agent_heading, [turned, 0.0], atol=1e-12)
    vel = state.bodies.agent_vel
    np.testing.assert_allclose(vel[0], [math.cos(turned), math.sin(turned), 0.0], atol=1e-12)
    np.testing.assert_array_equal(vel[1], 0.0)


def test_pitch_fin_is_limited():
    kind = KindSpec("auv", fin_gain=2.0, pitch_max=0.4, drag_coefficient=0.0)
    model = make_model(DEEP, (kind,), gravity=0.0, features=NO_COLLISION)
    state = make_state(model, [[50, 50, -100]], vel=[[1.5, 0, 0]])
    state = run(model, state, forward(1, thrust=(0, 0, 0), fins=(0.0, 1.0)), steps=300)
    assert state.bodies.agent_pitch[0] == 0.4
    vel = state.bodies.agent_vel[0]
    np.testing.assert_allclose(vel, 1.5 * np.array([math.cos(0.4), 0.0, math.sin(0.4)]), atol=1e-9)


def test_thrust_follows_heading_and_pitch():
    kind = KindSpec("auv", drag_coefficient=0.0, thrust_max=(10.0, 4.0, 2.0), speed_max=100.0)
    model = make_model(DEEP, (kind,), gravity=0.0, features=NO_COLLISION)
    heading, pitch = 0.7, -0.3
    state = make_state(model, [[50, 50, -100]], heading=[heading], pitch=[pitch])
    state = run(model, state, forward(1, thrust=(1.0, -0.5, 0.25)), steps=1)
    f = np.array([math.cos(pitch) * math.cos(heading), math.cos(pitch) * math.sin(heading)])
    f = np.append(f, math.sin(pitch))
    left = np.array([-math.sin(heading), math.cos(heading), 0.0])
    up = np.cross(f, left)
    force = 10.0 * f - 2.0 * left + 0.5 * up
    rho = float(model.water.density_at(np.array([-100.0]))[0])
    inertia = kind.mass + kind.added_mass * rho * kind.volume
    np.testing.assert_allclose(state.bodies.agent_vel[0], force / inertia * model.dt, atol=1e-15)


@pytest.mark.parametrize("added_mass", [0.5, 0.0])
def test_thrust_step_response_includes_the_added_mass(added_mass):
    """From rest under full thrust with quadratic drag, neutrally buoyant, no gravity:

    (m + C_a ρ V) dv/dt = F − b v², b = ρ C_d A / 2, so v = v_t tanh(t / τ) with
    v_t = sqrt(F / b) and τ = (m + C_a ρ V) / sqrt(F b). A sphere's added mass (C_a = 0.5,
    half the displaced water) makes it 1.5 times slower to respond, not faster to top out.
    """
    kind = KindSpec("auv", mass=20.0, volume=20.0 / 1027.0, added_mass=added_mass,
                    thrust_max=(8.0, 0.0, 0.0), drag_coefficient=0.5, speed_max=50.0)
    model = make_model(DEEP, (kind,), gravity=0.0, features=NO_COLLISION)
    z = -100.0
    rho = float(model.water.density_at(np.array([z]))[0])
    b = rho * 0.5 * kind.drag_coefficient * kind.drag_area
    inertia = kind.mass + added_mass * rho * kind.volume
    v_t, tau = math.sqrt(8.0 / b), inertia / math.sqrt(8.0 * b)
    state = make_state(model, [[20.0, 100.0, z]])
    actions = forward(1)
    rng = np.random.default_rng(0)
    for k in range(1, 601):
        state = step(model, state, actions, rng)
        if k % 100 == 0:
            want = v_t * math.tanh(k * model.dt / tau)
            assert state.bodies.agent_vel[0, 0] == pytest.approx(want, rel=0.01)


def test_added_mass_is_checked():
    from shoal.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"kinds\.auv\.added_mass"):
        KindSpec.from_config("auv", {"added_mass": -0.1}, where="x.toml: kinds.auv")


def test_speed_cap_holds_at_full_thrust():
    kind = KindSpec("fast", speed_max=1.5, thrust_max=(500.0, 500.0, 500.0), drag_coefficient=0.1)
    model = make_model(DEEP, (kind,), n=4, features=NO_COLLISION)
    state = make_state(model, [[50, 50, -200], [60, 60, -200], [70, 70, -200], [80, 80, -200]])
    actions = forward(4, thrust=(1.0, 1.0, -1.0), fins=(0.3, -0.2))
    rng = np.random.default_rng(0)
    for _ in range(500):
        state = step(model, state, actions, rng)
        assert np.all(np.linalg.norm(state.bodies.agent_vel, axis=1) <= 1.5 * (1 + 1e-12))
    np.testing.assert_allclose(np.linalg.norm(state.bodies.agent_vel, axis=1), 1.5)


def test_dead_agent_drifts_with_buoyancy_and_current_and_ignores_thrust():
    current = np.array([0.2, 0.0, 0.0])
    water = uniform_water(current=CurrentField.constant(current))
    model = make_model(DEEP, n=2, water=water, features=NO_COLLISION)
    pos = [[50.0, 50.0, -100.0], [50.0, 80.0, -100.0]]
    state = make_state(model, pos, alive=[False, True])
    actions = forward(2, thrust=(-1.0, 0.0, -1.0))
    state = run(model, state, actions, steps=3000)
    dead, live = state.bodies.agent_vel
    assert dead[2] > 0  # slightly buoyant: floats up
    np.testing.assert_allclose(dead[:2], current[:2], atol=1e-3)
    assert live[2] < 0 and live[0] < 0  # thrusting backwards and down
    assert state.bodies.agent_battery[0] == model.bodies.agent_battery_initial[0]


def test_anchored_nodes_hold_position_or_stay_on_their_tether():
    held = KindSpec("node", anchored=True)
    moored = KindSpec("buoy", anchored=True, tether_length=5.0, volume=0.05)
    model = make_model(flat(60.0, 100.0, 100.0), (held, moored), ["node", "buoy"])
    pos = [[30.0, 30.0, -59.0], [60.0, 60.0, -50.0]]
    state = make_state(model, pos)
    anchor = state.bodies.agent_anchor[1].copy()
    np.testing.assert_allclose(anchor, [60.0, 60.0, -60.0])
    state = run(model, state, forward(2), steps=2000)
    np.testing.assert_array_equal(state.bodies.agent_pos[0], pos[0])
    np.testing.assert_array_equal(state.bodies.agent_vel[0], 0.0)
    off = state.bodies.agent_pos[1] - anchor
    assert np.linalg.norm(off) <= 5.0 + 1e-9
    np.testing.assert_allclose(state.bodies.agent_pos[1], anchor + [0, 0, 5.0], atol=1e-6)


def test_same_seed_same_run():
    import hashlib

    def digest(seed):
        model = make_model(flat(30.0, 60.0, 60.0), n=5)
        rng = np.random.default_rng(seed)
        pos = np.column_stack([rng.uniform(5, 55, (5, 2)), rng.uniform(-29, -1, 5)])
        state = make_state(model, pos, heading=rng.uniform(-3, 3, 5))
        actions = forward(5, thrust=(0.8, 0.1, -0.6), fins=(0.4, 0.2))
        state = run(model, state, actions, steps=300, seed=seed)
        h = hashlib.sha256()
        for name in ("agent_pos", "agent_vel", "agent_heading", "agent_pitch", "agent_battery"):
            h.update(np.ascontiguousarray(getattr(state.bodies, name)).tobytes())
        return h.hexdigest()

    assert digest(3) == digest(3)
    assert digest(3) != digest(4)


def test_expanded_thrust_matches_the_body_axes_formulas():
    from reference import thrust

    rng = np.random.default_rng(2)
    n = 64
    cmd, tmax = rng.uniform(-1, 1, (n, 3)), rng.uniform(0, 50, (n, 3))
    heading, pitch = rng.uniform(-3, 3, n), rng.uniform(-1.2, 1.2, n)
    rel, u0 = rng.normal(size=(n, 3)), rng.uniform(0, 1, n)
    axes = thrust.body_axes(heading, pitch)
    np.testing.assert_allclose(
        np.einsum("nij,nkj->nik", axes, axes), np.broadcast_to(np.eye(3), (n, 3, 3)), atol=1e-12
    )
    axis_force, force = thrust.thrust_forces(cmd, tmax, axes)
    power = thrust.thrust_power(axis_force, rel, axes, u0)
    force2, power2 = thrust.thrust_and_power(cmd, tmax, heading, pitch, rel, u0)
    np.testing.assert_allclose(force2, force, atol=1e-12)
    np.testing.assert_allclose(power2, power, atol=1e-12)
