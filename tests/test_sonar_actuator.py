"""The sonar as an actuator: pings cost their energy, readings follow pings, the fan turns.

Each test steps a small world through the world's own act gate (``validate_action``) and reads
the sonar the next sense would carry, against closed forms: the battery after a ping, the range
to a flat seabed and to a sloping wall along a steered beam.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.errors import ScenarioError
from shoal.world.actions import Actions, validate_action
from shoal.world.kindinfo import kind_params
from shoal.world.sensors import compute_sensors
from shoal.world.sensors.config import SensorModel
from shoal.world.sensors.sonar_command import rejoined
from shoal.world.step import step
from shoal.world.terrain import Terrain

BEAMS = {"beams": [[0, 0], [0, -90]], "max_range": 80.0}
NODE = {"anchored": True, "radius": 0.5, "hotel_power": 0.0, "sensors": ["sonar", "battery"]}


def actions(n: int, *acts: dict | None) -> Actions:
    """The Actions of one tick from act maps per agent (None: that agent sent nothing)."""
    fields = {}
    for i, act in enumerate(acts):
        if act is not None:
            valid, problems = validate_action(act, n)
            assert valid is not None, problems
            fields[i] = valid
    return Actions.from_fields(n, fields)


def advance(model, state, *acts):
    return step(model, state, actions(state.bodies.agent_pos.shape[0], *acts),
                np.random.default_rng(0))


def sonar(model, state) -> np.ndarray:
    return compute_sensors(model, state, np.random.default_rng(0))["sonar"]


def node_world(pos=((100.0, 100.0, -20.0),), sensors=None, **kind):
    return make_world(pos, kinds={"node": {**NODE, **kind}}, sensors={"sonar": {**BEAMS,
                      **(sensors or {})}})


# ---------------------------------------------------------------- energy
def test_a_ping_draws_the_stated_energy_from_the_battery() -> None:
    model, state = node_world(hotel_power=5.0)
    b0 = float(state.bodies.agent_battery[0])
    dt = model.dt
    pinged = advance(model, state, {"sonar_ping": True})
    # closed form: the hotel load over the step plus one ping of the default 1 J
    assert pinged.bodies.agent_battery[0] == pytest.approx(b0 - 5.0 * dt - 1.0, rel=0, abs=1e-9)
    quiet = advance(model, pinged, {"sonar_ping": False})
    assert quiet.bodies.agent_battery[0] == pytest.approx(
        pinged.bodies.agent_battery[0] - 5.0 * dt, rel=0, abs=1e-9)


def test_the_ping_energy_is_the_scenarios() -> None:
    model, state = node_world(sensors={"ping_energy": 2.5})
    b0 = float(state.bodies.agent_battery[0])
    after = advance(model, state, {"sonar_ping": True})
    assert b0 - after.bodies.agent_battery[0] == pytest.approx(2.5, rel=1e-12)
    assert after.bodies.agent_power[0] == pytest.approx(2.5 / model.dt)


def test_an_always_on_sonar_costs_nothing_and_an_empty_battery_cannot_ping() -> None:
    model, state = node_world(battery_initial=0.0)
    after = advance(model, state, {"sonar_ping": True})
    assert after.bodies.agent_battery[0] == 0.0
    assert sonar(model, after)[0].tolist() == [80.0, 80.0]  # no ping: no reading
    model, state = node_world()
    b0 = float(state.bodies.agent_battery[0])
    assert advance(model, state, {}).bodies.agent_battery[0] == b0


# ---------------------------------------------------------------- readings follow pings
def test_a_reading_appears_only_on_the_sense_after_a_ping() -> None:
    model, state = node_world()
    down = 50.0 - 20.0 - 0.5  # flat seabed at -50, hull 0.5 m below the centre at -20
    assert sonar(model, state)[0].tolist() == pytest.approx([80.0, down])  # always on
    state = advance(model, state, {"sonar_ping": True})
    assert sonar(model, state)[0].tolist() == pytest.approx([80.0, down])  # the echo
    state = advance(model, state, {})  # commanded: no ping, no reading ...
    assert sonar(model, state)[0].tolist() == [80.0, 80.0]
    state = advance(model, state, None)  # ... even without any act
    assert sonar(model, state)[0].tolist() == [80.0, 80.0]
    state = advance(model, state, {"sonar_ping": True})
    assert sonar(model, state)[0].tolist() == pytest.approx([80.0, down])
    # a new agent in the slot starts with the always-on sonar again
    state = advance(model, state, {})
    back = type(state)(**{**state.__dict__, "sonar": rejoined(state.sonar, [0])})
    assert sonar(model, back)[0].tolist() == pytest.approx([80.0, down])


def test_without_the_field_the_sonar_is_always_on_and_the_state_unchanged() -> None:
    model, state = node_world(pos=((100.0, 100.0, -20.0), (150.0, 100.0, -30.0)))
    before = sonar(model, state)
    for act in ({}, {"thrust": [0.0, 0.0, 0.0]}, None):
        state = advance(model, state, act, {})
        assert state.sonar is None
        np.testing.assert_array_equal(sonar(model, state), before)


def test_one_agents_pings_leave_the_others_always_on() -> None:
    model, state = node_world(pos=((100.0, 100.0, -20.0), (150.0, 100.0, -30.0)))
    state = advance(model, state, {"sonar_ping": False}, {})
    got = sonar(model, state)
    assert got[0].tolist() == [80.0, 80.0]
    assert got[1].tolist() == pytest.approx([80.0, 50.0 - 30.0 - 0.5])


# ---------------------------------------------------------------- steering
def test_a_pitched_fan_hits_the_flat_seabed_at_the_closed_form_range() -> None:
    model, state = node_world()
    state = advance(model, state, {"sonar_ping": True, "sonar_steer": [0.0, -1.0]})
    s = math.sin(math.radians(45.0))  # steer_max pitch 45°: the level beam looks 45° down
    assert sonar(model, state)[0, 0] == pytest.approx((30.0 - 0.5 * s) / s, abs=1e-4)


def test_a_yawed_fan_hits_a_sloping_wall_at_the_computed_range() -> None:
    # a wall rising eastwards, z = -100 + 0.5 x; the agent heads north, parallel to it
    xs = np.arange(50) * 4.0
    terrain = Terrain(np.tile(-100.0 + 0.5 * xs, (50, 1)), spacing=(4.0, 4.0))
    pos, r = np.array([[60.0, 100.0, -40.0]]), 0.5
    model, state = make_world(pos, terrain=terrain, kinds={"node": NODE},
                              sensors={"sonar": BEAMS}, heading=[math.pi / 2])
    state = advance(model, state, {"sonar_ping": True})
    assert sonar(model, state)[0, 0] == 80.0  # ahead runs along the wall: no echo
    state = advance(model, state, {"sonar_ping": True, "sonar_steer": [-1.0, 0.0]})
    wall_x = (-40.0 + 100.0) / 0.5  # turned 90° right, the level beam looks east
    assert sonar(model, state)[0, 0] == pytest.approx(wall_x - 60.0 - r, abs=1e-4)
    state = advance(model, state, {"sonar_ping": True, "sonar_steer": [-2.0 / 3.0, 0.0]})
    slant = (wall_x - 60.0) / math.sin(math.radians(60.0))  # 60° right: a longer slant path
    assert sonar(model, state)[0, 0] == pytest.approx(slant - r, abs=1e-4)


def test_steering_out_of_range_is_clipped_and_said() -> None:
    valid, problems = validate_action({"sonar_ping": True, "sonar_steer": [2.0, -0.5]}, 1)
    assert valid.sonar_steer == (1.0, -0.5)
    assert problems == ["act.sonar_steer[0]: 2.0 is outside [-1, 1], clipped to 1.0"]
    assert validate_action({"sonar_ping": 1}, 1) == (
        None, ["act.sonar_ping: expected true or false, got int"])


# ---------------------------------------------------------------- configuration
def test_the_limits_are_scenario_options_listed_in_the_kind_params() -> None:
    model, _ = node_world(sensors={"ping_energy": 0.2, "steer_max": [30, 10]})
    params = kind_params(model.bodies.kinds[0], model.sensors)
    assert params["sonar_ping_energy"] == 0.2
    assert params["sonar_steer_max"] == [30.0, 10.0]
    for bad, where in (({"steer_max": [200, 10]}, "steer_max"),
                       ({"steer_max": 5}, "steer_max"),
                       ({"ping_energy": -1.0}, "ping_energy")):
        with pytest.raises(ScenarioError, match=f"sensors.sonar.{where}"):
            SensorModel.from_config({"sonar": bad}, model.bodies.kinds, where="x.toml: sensors")


# ---------------------------------------------------------------- the SDK and the checker
def test_the_python_sdk_sends_the_sonar_fields_clipped_in_canonical_order() -> None:
    from shoal.agents.behaviour import Action
    from shoal.protocol import decode_act, encode

    msg = Action(sonar_ping=True, sonar_steer=(2.0, -0.25)).message(2, 41)
    assert list(msg) == ["v", "id", "tick", "thrust", "sonar_ping", "sonar_steer"]
    assert msg["sonar_steer"] == [1.0, -0.25]
    assert decode_act(encode("act", msg), 2) == msg
    assert "sonar_ping" not in Action(thrust=(0.5, 0.0, 0.0)).message(2, 41)  # always on


def test_the_checker_answers_pings_as_the_world_does() -> None:
    from shoal.protocol import decode_act, encode
    from shoal.protocol.conform_checks import ActLog, Report

    log = ActLog(0)
    for tick, ping in ((0, None), (1, True), (2, False), (3, None), (4, True)):
        fields = {} if ping is None else {"sonar_ping": ping}
        log.add("shoal/s/act/0", encode("act", {"id": 0, "tick": tick, **fields}), tick,
                decode_act)
    # always on until the act of tick 1 commands it; then a reading only after a ping
    assert [log.sonar_reads(t) for t in range(6)] == [True, True, True, False, False, True]
    report = Report()
    log.report(report, 5)
    status = {name.partition(" —")[0]: (s, d) for s, name, d in report.checks}
    sonar = next(v for k, v in status.items() if k.startswith("sonar:"))
    assert sonar[0] == "PASS" and "2 pings at ticks 1, 4" in sonar[1]


def test_a_pinging_agent_in_a_whole_run_reads_only_after_its_pings(tmp_path) -> None:
    """The default scenario with Supporter 1 pinging (tests/sonar_pinger.py), in process: the
    world's act intake, step and sense writer between the behaviour and its readings."""
    import copy

    from shoal.analyzer.study.inprocess import InProcessRun
    from shoal.scenarios import load, parse_document, resolve

    doc = copy.deepcopy(dict(load("explorer_supporters").raw))
    doc["simulation"] = {**doc["simulation"], "duration": 0.2}
    supporters = doc["agents"][1]
    doc["agents"] = [doc["agents"][0], {**supporters, "count": 1,
                                        "behaviour": "sonar_pinger:Pinger"},
                     {**supporters, "count": supporters["count"] - 1}]
    run = InProcessRun(parse_document(doc, "pinging", path=resolve("explorer_supporters")[0]),
                       tmp_path)
    run.run()
    pinger = run.agents[1].behaviour
    max_range = pinger.max_range
    assert len(pinger.seen) >= 15
    for tick, ranges in pinger.seen:
        reads = tick == 0 or tick % 3 == 1  # always on at first; then the sense after a ping
        assert (ranges != [max_range] * len(ranges)) == reads, (tick, ranges)
    other = run.agents[2].behaviour  # an ordinary Supporter beside it keeps the always-on sonar
    assert other.__class__.__name__ == "Supporter"
    assert run.engine.state.sonar.commanded.tolist() == [False, True] + [False] * 9
