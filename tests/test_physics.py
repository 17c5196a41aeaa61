"""Kinds, batteries, docking, the emitter and the sea surface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.world.actions import Actions
from shoal.world.assemble import make_model, make_state
from shoal.world.bodies import BodyModel
from shoal.world.kinds import REFERENCE_DENSITY, KindSpec
from shoal.world.model import Features
from shoal.world.step import step
from shoal.world.terrain import flat

WHERE = "x.toml: kinds.auv"


def acting(n, **fields) -> Actions:
    a = Actions.none(n)
    a.present[:] = True
    for key, value in fields.items():
        getattr(a, key)[:] = value
    if "emit" in fields:
        a.emit_set[:] = True
    return a


def one_step(model, state, actions):
    return step(model, state, actions, np.random.default_rng(0))


# ---------------------------------------------------------------- kinds
def test_kind_defaults_are_a_small_slightly_buoyant_auv():
    k = KindSpec.from_config("auv", {}, where=WHERE)
    assert (k.mass, k.radius, k.mobile, k.anchored) == (20.0, 0.3, True, False)
    assert k.volume * REFERENCE_DENSITY == pytest.approx(20.2)
    assert k.drag_area == pytest.approx(math.pi * 0.09)
    assert k.battery_initial == k.battery_capacity


def test_kind_from_config_reads_every_key():
    k = KindSpec.from_config(
        "node",
        {
            "anchored": True,
            "mass": 80,
            "radius": 0.5,
            "buoyancy": 0.2,
            "tether_length": 12.0,
            "emits_signal": True,
            "sensors": ["pressure", "signal"],
            "battery_capacity": 1000.0,
            "battery_initial": 10.0,
            "dock_rate": 5.0,
        },
        where="x.toml: kinds.node",
    )
    assert k.mobile is False and k.thrust_max == (0.0, 0.0, 0.0)
    assert k.volume == pytest.approx(80 * 1.2 / REFERENCE_DENSITY)
    assert k.sensors == ("pressure", "signal") and k.emits_signal
    assert (k.battery_capacity, k.battery_initial, k.tether_length) == (1000.0, 10.0, 12.0)


@pytest.mark.parametrize(
    "table,where,problem",
    [
        ({"mass": -1}, "mass", "expected a positive number"),
        ({"mass": "heavy"}, "mass", "expected a finite number"),
        ({"radius": float("nan")}, "radius", "expected a finite number"),
        ({"thrust_max": [1, 2]}, "thrust_max", "expected a number or [x, y, z]"),
        ({"thrust_max": [1, -2, 3]}, "thrust_max", "expected non-negative"),
        ({"mobile": "yes"}, "mobile", "expected true or false"),
        ({"mobile": True, "anchored": True}, "mobile", "cannot be both"),
        ({"volume": 0.02, "buoyancy": 0.1}, "buoyancy", "either volume or buoyancy"),
        ({"wings": 2}, "wings", "unknown key"),
        ({"sensors": "sonar"}, "sensors", "expected a list"),
        ({"battery_initial": 5e6}, "battery_initial", "at most battery_capacity"),
        ({"dock_efficiency": 1.5}, "dock_efficiency", "fraction"),
    ],
)
def test_bad_kind_keys_name_the_key(table, where, problem):
    with pytest.raises(ScenarioError) as err:
        KindSpec.from_config("auv", table, where=WHERE)
    assert err.value.where == f"{WHERE}.{where}"
    assert problem in err.value.problem


def test_body_model_lays_kinds_out_per_agent():
    auv, node = KindSpec("auv"), KindSpec("node", anchored=True, radius=0.5)
    b = BodyModel.from_kinds([auv, node], ["auv", "node", "auv"])
    np.testing.assert_array_equal(b.agent_kind, [0, 1, 0])
    np.testing.assert_array_equal(b.agent_radius, [0.3, 0.5, 0.3])
    np.testing.assert_array_equal(b.agent_anchored, [False, True, False])
    assert b.agent_thrust_max.shape == (3, 3) and b.num_agents == 3
    with pytest.raises(ValueError, match="undeclared kinds"):
        BodyModel.from_kinds([auv], ["glider"])


# ---------------------------------------------------------------- battery
def test_battery_drains_in_proportion_to_thrust_power():
    kind = KindSpec(
        "auv",
        hotel_power=3.0,
        drain_coefficient=2.5,
        thrust_power_speed=0.4,
        thrust_max=(40.0, 20.0, 20.0),
        emit_power=0.0,
    )
    model = make_model(
        flat(100.0, 50.0, 50.0), (kind,), n=3, gravity=0.0, features=Features(collision=False)
    )
    state = make_state(model, [[10, 10, -50], [20, 20, -50], [30, 30, -50]])
    e0 = state.bodies.agent_battery.copy()
    actions = acting(3, thrust=[[0.0, 0, 0], [0.5, 0, 0], [1.0, -0.5, 0.25]])
    state = one_step(model, state, actions)
    used = (e0 - state.bodies.agent_battery) / model.dt
    # at rest u_rel = 0, so P_thrust = sum_k |F_k| * u0
    p_thrust = np.array([0.0, 20.0, 40.0 + 10.0 + 5.0]) * 0.4
    np.testing.assert_allclose(used, 3.0 + 2.5 * p_thrust, rtol=1e-8)  # J rounding of 3.6e5
    np.testing.assert_allclose(state.bodies.agent_power, 3.0 + 2.5 * p_thrust, rtol=1e-12)


def test_thrust_power_grows_with_flow_through_the_thruster():
    kind = KindSpec(
        "auv",
        hotel_power=0.0,
        drain_coefficient=1.0,
        thrust_power_speed=0.5,
        drag_coefficient=0.0,
        emit_power=0.0,
    )
    model = make_model(
        flat(100.0, 50.0, 50.0), (kind,), gravity=0.0, features=Features(collision=False)
    )
    state = make_state(model, [[10, 10, -50]], vel=[[1.5, 0.0, 0.0]])
    state = one_step(model, state, acting(1, thrust=[1.0, 0, 0]))
    assert state.bodies.agent_power[0] == pytest.approx(40.0 * (1.5 + 0.5))


def test_exhausted_agent_has_no_thrust_and_drifts():
    model = make_model(
        flat(100.0, 50.0, 50.0), n=2, gravity=0.0, features=Features(collision=False)
    )
    state = make_state(model, [[10, 10, -50], [20, 20, -50]], battery=[0.0, 1.0])
    actions = acting(2, thrust=[1.0, 0, 0], fins=[1.0, 0], emit=True)
    state = one_step(model, state, actions)
    np.testing.assert_array_equal(state.bodies.agent_vel[0], 0.0)
    assert state.bodies.agent_vel[1, 0] > 0
    assert state.bodies.agent_battery[0] == 0.0
    # the second one runs dry within the step's drain and stops thrusting from the next step
    for _ in range(5):
        state = one_step(model, state, actions)
    assert state.bodies.agent_battery[1] == 0.0
    v = state.bodies.agent_vel[1].copy()
    state = one_step(model, state, actions)
    np.testing.assert_allclose(state.bodies.agent_vel[1], v * 1.0, rtol=0.01)
    assert not state.bodies.agent_emitting.any()


# ---------------------------------------------------------------- docking
def _dock_model(efficiency=1.0):
    auv = KindSpec(
        "auv",
        dock_range=1.0,
        dock_rate=200.0,
        dock_efficiency=efficiency,
        hotel_power=0.0,
        emit_power=0.0,
    )
    node = KindSpec(
        "node", anchored=True, battery_capacity=1000.0, battery_initial=0.0, hotel_power=0.0
    )
    model = make_model(flat(60.0, 50.0, 50.0), (auv, node), ["auv", "node", "auv"], gravity=0.0)
    state = make_state(model, [[10.0, 10.0, -40.0], [10.0, 11.2, -40.0], [30.0, 30.0, -40.0]])
    return model, state


def test_docking_transfers_energy_and_conserves_it():
    model, state = _dock_model()
    total0 = state.bodies.agent_battery.sum()
    actions = acting(3, dock=[1, -1, 1])  # agent 2 is out of range
    for _ in range(100):
        state = one_step(model, state, actions)
    battery = state.bodies.agent_battery
    assert battery[1] == pytest.approx(200.0 * model.dt * 100)
    assert battery.sum() == pytest.approx(total0, rel=1e-12)
    np.testing.assert_array_equal(state.bodies.agent_docked, [1, -1, -1])


def test_docking_stops_when_the_node_is_full_and_loses_only_the_inefficiency():
    model, state = _dock_model(efficiency=0.8)
    e_auv = state.bodies.agent_battery[0]
    actions = acting(3, dock=[1, -1, -1])
    for _ in range(1000):
        state = one_step(model, state, actions)
    battery = state.bodies.agent_battery
    assert battery[1] == pytest.approx(1000.0)
    assert e_auv - battery[0] == pytest.approx(1000.0 / 0.8)


def test_docking_with_a_vehicle_or_itself_does_nothing():
    model, state = _dock_model()
    e0 = state.bodies.agent_battery.copy()
    state = one_step(model, state, acting(3, dock=[0, -1, 0]))
    np.testing.assert_array_equal(state.bodies.agent_battery, e0)


# ---------------------------------------------------------------- emitter and surface
def test_emitter_is_a_switch_only_for_emitting_kinds():
    beacon = KindSpec("beacon", anchored=True, emits_signal=True)
    model = make_model(flat(60.0, 50.0, 50.0), (beacon, KindSpec("auv")), ["beacon", "auv"])
    state = make_state(model, [[10, 10, -59], [20, 20, -30]])
    state = one_step(model, state, acting(2, emit=True))
    np.testing.assert_array_equal(state.bodies.agent_emitting, [True, False])
    state = one_step(model, state, Actions.none(2))
    np.testing.assert_array_equal(state.bodies.agent_emitting, [True, False])
    state = one_step(model, state, acting(2, emit=False))
    assert not state.bodies.agent_emitting.any()


def test_sea_surface_bounds_and_can_be_switched_off():
    model = make_model(flat(60.0, 50.0, 50.0), features=Features(surface=True))
    state = make_state(model, [[10, 10, -0.305]], vel=[[0, 0, 1.0]])
    state = one_step(model, state, Actions.none(1))
    assert state.bodies.agent_pos[0, 2] == -0.3 and state.bodies.agent_vel[0, 2] == 0.0
    off = make_model(flat(60.0, 50.0, 50.0), features=Features(surface=False, collision=False))
    state = one_step(off, make_state(off, [[10, 10, -0.305]], vel=[[0, 0, 1.0]]), Actions.none(1))
    assert state.bodies.agent_pos[0, 2] > -0.3


def test_world_edges_hold_agents_inside():
    model = make_model(flat(60.0, 50.0, 50.0), gravity=0.0)
    state = make_state(model, [[0.5, 49.5, -30]], vel=[[-2.0, 2.0, 0.0]])
    for _ in range(100):
        state = one_step(model, state, Actions.none(1))
    np.testing.assert_allclose(state.bodies.agent_pos[0, :2], [0.3, 49.7])


def test_step_does_not_mutate_its_input_state():
    model = make_model(flat(60.0, 50.0, 50.0), n=2)
    state = make_state(model, [[10, 10, -59.5], [20, 20, -0.2]], vel=[[1, 0, -1], [0, 0, 1]])
    copies = {k: np.copy(v) for k, v in vars(state.bodies).items()}
    new = one_step(model, state, acting(2, thrust=[1.0, 0.5, -1.0], fins=[0.5, 0.5], dock=1))
    for k, v in copies.items():
        np.testing.assert_array_equal(getattr(state.bodies, k), v)
    assert new.tick == 1 and new.time == pytest.approx(model.dt)


def test_switched_off_features_leave_their_state_untouched():
    from shoal.world.contaminants import ContaminantModel
    from shoal.world.slick import SlickModel

    contaminants = ContaminantModel.from_config(
        {"sources": [{"position": [25.0, 25.0, -50.0], "rate": 500.0}]}, where="t: contaminants"
    )
    slick = SlickModel.from_config({}, where="t: slick")
    off = Features(collision=False, contaminants=False, slick=False, docking=False)
    model = make_model(
        flat(60.0, 50.0, 50.0), n=2, features=off, contaminants=contaminants, slick=slick
    )
    assert model.collision is None
    state = make_state(model, [[10, 10, -30], [20, 20, -40]])
    new = one_step(model, state, acting(2, thrust=[1.0, 0, 0], dock=1))
    assert new.particles is state.particles and new.slick is state.slick
    np.testing.assert_array_equal(new.bodies.agent_docked, -1)
    on = make_model(flat(60.0, 50.0, 50.0), n=2, contaminants=contaminants, slick=slick)
    state = make_state(on, [[10, 10, -30], [20, 20, -40]])
    rng = np.random.default_rng(0)
    new = state
    for _ in range(20):
        new = step(on, new, Actions.none(2), rng)
    assert new.particles is not state.particles
    assert new.particles.particle_active.sum() > 0
