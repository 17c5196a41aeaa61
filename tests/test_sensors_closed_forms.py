"""Each sensor with noise off against its closed form."""

from __future__ import annotations

import math

import gsw
import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.world.sensors import compute_sensors
from shoal.world.water import Profile, WaterModel
from shoal.world.water.currents import CurrentField

RNG = np.random.default_rng(0)


def read(model, state, key):
    return compute_sensors(model, state, np.random.default_rng(1))[key]


def test_pressure_is_teos10_sea_pressure_from_depth() -> None:
    z = np.array([0.0, -1.0, -20.0, -49.0])
    water = WaterModel(latitude=45.0)
    model, state = make_world(np.c_[np.full(4, 5.0), np.full(4, 5.0), z], water=water)
    np.testing.assert_allclose(read(model, state, "pressure"), gsw.p_from_z(z, 45.0), atol=1e-3)


def test_temperature_follows_the_thermocline() -> None:
    # mixed layer 18 °C to 20 m, tanh thermocline 30 m thick, 10 °C below: midpoint 14 °C at 35 m
    water = WaterModel(temperature=Profile(18.0, 10.0, 20.0, 30.0), max_depth=300.0)
    z = np.array([0.0, -35.0, -200.0])
    model, state = make_world(np.c_[np.ones(3), np.ones(3), z], water=water)
    np.testing.assert_allclose(read(model, state, "temperature"), [18.0, 14.0, 10.0], atol=2e-3)


def test_conductance_at_the_surface_is_42_9_mS_per_cm_at_35_psu_15_degrees() -> None:
    water = WaterModel(temperature=Profile(15.0, 15.0, 20.0, 30.0),
                       salinity=Profile(35.0, 35.0, 20.0, 30.0))
    model, state = make_world([[1.0, 1.0, 0.0], [1.0, 1.0, -40.0]], water=water)
    got = read(model, state, "conductance")
    assert got[0] == pytest.approx(42.92, abs=0.01)
    p = gsw.p_from_z(-40.0, 0.0)
    assert got[1] == pytest.approx(float(gsw.C_from_SP(35.0, 15.0, p)), abs=1e-3)


@pytest.mark.parametrize("heading", [0.0, 0.7, math.pi / 2, -2.0])
def test_flow_on_a_stationary_body_is_the_current_rotated_into_the_body(heading: float) -> None:
    current = np.array([0.4, -0.2, 0.05])
    water = WaterModel(current=CurrentField.constant(current))
    model, state = make_world([[10.0, 10.0, -10.0]], water=water, heading=[heading])
    c, s = math.cos(heading), math.sin(heading)
    expected = [c * current[0] + s * current[1], -s * current[0] + c * current[1], current[2]]
    np.testing.assert_allclose(read(model, state, "flow")[0], expected, atol=1e-12)


def test_flow_of_a_body_moving_forward_in_still_water_comes_from_ahead() -> None:
    h = 1.1
    vel = [[2.0 * math.cos(h), 2.0 * math.sin(h), 0.0]]
    model, state = make_world([[10.0, 10.0, -10.0]], heading=[h], vel=vel)
    np.testing.assert_allclose(read(model, state, "flow")[0], [-2.0, 0.0, 0.0], atol=1e-12)


def test_flow_east_current_seen_by_a_body_heading_north_comes_from_the_right() -> None:
    water = WaterModel(current=CurrentField.constant([1.0, 0.0, 0.0]))
    model, state = make_world([[10.0, 10.0, -10.0]], water=water, heading=[math.pi / 2])
    np.testing.assert_allclose(read(model, state, "flow")[0], [0.0, -1.0, 0.0], atol=1e-12)


def test_compass_bearing_is_clockwise_from_north() -> None:
    headings = [0.0, math.pi / 2, math.pi, -math.pi / 2, math.radians(30.0)]
    pos = [[1.0, 1.0, -5.0]] * len(headings)
    model, state = make_world(pos, heading=headings, pitch=[0.0, 0.2, 0.0, -0.3, 0.0])
    readings = compute_sensors(model, state, RNG)
    np.testing.assert_allclose(readings["compass"], [90.0, 0.0, 270.0, 180.0, 60.0], atol=1e-9)
    np.testing.assert_allclose(readings["compass_pitch"],
                               np.degrees([0.0, 0.2, 0.0, -0.3, 0.0]), atol=1e-9)


def test_accelerometer_measures_specific_force_in_the_body_frame() -> None:
    pitch = 0.5
    acc = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    model, state = make_world([[1.0, 1.0, -5.0]] * 2, heading=[0.3, 0.0], pitch=[pitch, 0.0],
                              agent_acc=acc)
    got = read(model, state, "accelerometer")
    g = model.gravity
    # at rest, pitched nose-up by p: gravity's reaction tilts towards the nose
    np.testing.assert_allclose(got[0], [g * math.sin(pitch), 0.0, g * math.cos(pitch)],
                               atol=1e-12)
    np.testing.assert_allclose(got[1], [1.0, 0.0, g], atol=1e-12)


def test_accelerometer_without_gravity_reads_the_kinematic_acceleration() -> None:
    model, state = make_world([[1.0, 1.0, -5.0]], heading=[math.pi / 2],
                              agent_acc=[[0.0, 2.0, -1.0]],
                              sensors={"accelerometer": {"include_gravity": False}})
    np.testing.assert_allclose(read(model, state, "accelerometer")[0], [2.0, 0.0, -1.0],
                               atol=1e-12)


def test_battery_fraction_and_joules() -> None:
    kinds = {"auv": {"battery_capacity": 1000.0, "sensors": ["battery"]}}
    model, state = make_world([[1.0, 1.0, -5.0]] * 2, kinds=kinds, battery=[250.0, 1000.0])
    readings = compute_sensors(model, state, RNG)
    np.testing.assert_allclose(readings["battery"], [0.25, 1.0])
    np.testing.assert_allclose(readings["battery_j"], [250.0, 1000.0])


def test_collision_reports_the_impact_and_the_normal_in_the_body_frame() -> None:
    normal = [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.0, 0.0]]
    model, state = make_world([[1.0, 1.0, -5.0]] * 3, heading=[0.4, math.pi / 2, 0.0],
                              agent_impact=[True, True, False], agent_impact_normal=normal)
    readings = compute_sensors(model, state, RNG)
    assert readings["collision"].tolist() == [True, True, False]
    np.testing.assert_allclose(readings["collision_normal"],
                               [[0.0, 0.0, 1.0], [0.0, -0.6, 0.8], [0.0, 0.0, 0.0]], atol=1e-12)


def test_chemical_counts_droplets_near_the_body() -> None:
    from dataclasses import replace

    from shoal.world.model import Features

    model, state = make_world([[10.0, 10.0, -10.0], [100.0, 100.0, -10.0]],
                              features=Features(slick=False))
    drops = np.array([[10.2, 10.0, -10.0], [9.5, 10.3, -10.1], [13.0, 10.0, -10.0]])
    particles = replace(state.particles, particle_pos=drops, particle_vel=np.zeros((3, 3)),
                        particle_active=np.ones(3, bool), particle_radius=np.full(3, 1e-4),
                        particle_age=np.zeros(3), particle_source=np.zeros(3, np.int32))
    state = replace(state, particles=particles)
    volume = 4.0 / 3.0 * math.pi * model.sensors.chemical_radius**3
    np.testing.assert_allclose(read(model, state, "chemical"), [2.0 / volume, 0.0])


def test_slick_reads_zero_below_the_surface() -> None:
    model, state = make_world([[10.0, 10.0, -10.0], [10.0, 10.0, -0.5]])
    assert read(model, state, "slick").tolist() == [0.0, 0.0]


def test_slick_at_the_surface_reads_the_slick_thickness_model() -> None:
    from dataclasses import replace

    from shoal.world.model import Features
    from shoal.world.slick import slick_thickness_at
    from shoal.world.slick.mesh import SlickState

    model, state = make_world([[100.0, 100.0, -0.2], [103.0, 100.0, -0.1], [100.0, 100.0, -8.0]],
                              features=Features(contaminants=False))
    slick = SlickState(
        node_pos=np.array([[100.0, 100.0]]), node_vel=np.zeros((1, 2)),
        node_volume=np.array([0.01]), node_radius=np.array([5.0]),
        node_active=np.array([True]), spring_nodes=np.zeros((0, 2), np.int64),
        spring_length0=np.zeros(0), spring_active=np.zeros(0, bool))
    state = replace(state, slick=slick)
    got = read(model, state, "slick")
    expected = slick_thickness_at(None, slick, np.array([[100.0, 100.0], [103.0, 100.0]]))
    assert expected[0] > expected[1] > 0.0
    np.testing.assert_allclose(got, [*expected, 0.0])  # the deep body sees nothing
