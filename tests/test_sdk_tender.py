"""Beacon and Tender behaviours on hand-made readings."""

import numpy as np
import pytest

from shoal.agents.beacon import Beacon
from shoal.agents.behaviour import AgentInfo, Reading
from shoal.agents.tender import Tender
from shoal.world.sensors.signal import SignalSpec


def info(agent_id, kind, **params):
    return AgentInfo(id=agent_id, kind=kind, sim="t", pos=(0.0, 0.0, -10.0), heading=0.0,
                     dt=0.01, tick=0, mode="lockstep", sensors=(), params=params)


def level(distance):
    return float(SignalSpec().strength(np.array([distance]))[0])


def reading(tick, beacons, battery=0.9):
    """``beacons``: {id: (body direction, distance)}; facing east."""
    ids = sorted(beacons)
    return Reading(5, tick, tick * 0.01, {
        "compass": 90.0, "battery": battery, "sonar": [50.0, 50.0, 10.0, 50.0, 50.0],
        "signal_id": ids, "signal_dir": [list(beacons[i][0]) for i in ids],
        "signal_strength": [level(beacons[i][1]) for i in ids]})


def tender(**params):
    b = Tender()
    b.bind(info(5, "auv", smoothing=1.0, **params))
    return b


def test_beacon_emits_and_reports_its_battery():
    b = Beacon()
    b.bind(info(0, "node"))
    action = b.act(Reading(0, 1, 0.01, {"battery": 0.4, "pressure": 20.0}))
    assert action.emit is True and action.thrust == (0.0, 0.0, 0.0)
    assert b.evaluate() == {"state": "emitting", "battery": 0.4, "pressure": 20.0}


def test_tender_approaches_the_first_beacon_of_its_tour():
    b = tender(thrust=0.5)
    action = b.act(reading(1, {3: ((0.0, 1.0, 0.0), 20.0), 1: ((1.0, 0.0, 0.0), 30.0)}))
    assert b.target == 3  # id 5 starts at tour[5 % 2] of the tour [1, 3]
    assert action.thrust == pytest.approx((0.0, 0.5, 0.0)) and action.dock == -1
    assert b.state == "approach"


def test_tender_docks_when_close_then_moves_on():
    b = tender(dock_time=0.05, dock_distance=1.5)
    beacons = {1: ((0.0, 1.0, 0.0), 20.0), 3: ((0.0, 0.0, 1.0), 9.0), 4: ((1.0, 0.0, 0.0), 1.2)}
    docked = [b.act(reading(t, beacons)).dock for t in range(1, 6)]  # id 5 starts at tour[2]
    assert docked == [4, 4, 4, 4, 4]
    assert b.state == "docking"
    b.act(reading(7, beacons))  # t = 0.07 s: the dock time (from 0.01 s) is over
    assert b.target == 1  # after 4 the tour [1, 3, 4] wraps round to 1
    assert b.act(reading(8, beacons)).thrust[1] > 0.0  # heading for beacon 1 (to the left)


def test_tender_keeps_its_reserve():
    b = tender(reserve=0.2)
    action = b.act(reading(1, {1: ((1.0, 0.0, 0.0), 1.0)}, battery=0.1))
    assert action.dock == -1 and b.state == "reserve"


def test_tender_follows_the_last_direction_when_the_signal_is_lost():
    b = tender(thrust=0.5)
    b.act(reading(1, {2: ((0.0, 1.0, 0.0), 20.0)}))
    assert b.act(reading(2, {})).thrust == pytest.approx((0.0, 0.5, 0.0))
    assert b.state == "lost"
