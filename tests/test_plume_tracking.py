"""The paper's task, tracking a leak to its source: the PlumeTracker, the dvl sensor and the
source_distance metric, in the plume_tracking scenario run by the in-process engine."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from shoal.agents.behaviour import AgentInfo, Reading
from shoal.agents.plume import PlumeTracker, log_rate
from shoal.analyzer.runlog import load_run
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.errors import ScenarioError
from shoal.scenarios import load, parse_document, resolve
from shoal.world.build import build_initial_state, build_model
from shoal.world.sensors import compute_sensors

LEAK = np.array([25.0, 30.0, -19.5])


def scenario(seed: int, **changes):
    doc = copy.deepcopy(dict(load("plume_tracking").raw))
    doc["simulation"] = {**doc["simulation"], "seed": seed}
    doc.update(changes)
    return parse_document(doc, "plume_tracking", path=resolve("plume_tracking")[0])


def test_the_tracker_reaches_the_leak_and_the_metric_says_so(tmp_path):
    """Started 25-35 m downstream in a developed plume, it comes within 5 m of the leak."""
    InProcessRun(scenario(4), tmp_path).run()
    state, metrics = load_run(tmp_path)
    distance = np.array(metrics.column("source_distance").to_pylist(), dtype=float)
    closest = np.array(metrics.column("source_distance.min").to_pylist(), dtype=float)
    pos = np.column_stack([state.column(k).to_numpy() for k in ("x", "y", "z")])
    assert distance == pytest.approx(np.linalg.norm(pos - LEAK, axis=1), abs=1e-9)
    assert distance[0] > 25.0
    assert closest[-1] < 5.0 and closest[-1] == pytest.approx(distance.min())


def test_the_spin_up_starts_the_run_in_a_developed_plume():
    sc = scenario(1)
    model = build_model(sc, warm=False)
    state = build_initial_state(model, sc)
    assert state.dissolved.time == 0.0 and state.dissolved.released == pytest.approx(0.3)
    readings = compute_sensors(model, state, np.random.default_rng(0))
    assert readings.fields["dissolved"][0] > 0.02  # mg/L where the tracker starts


def test_the_dvl_reads_the_velocity_over_ground_in_the_body_frame():
    sc = scenario(1, sensors={"dvl": {"sigma": 0.0, "resolution": 0.0}})
    model = build_model(sc, warm=False)
    state = build_initial_state(model, sc)
    b = state.bodies
    heading = float(b.agent_heading[0])
    b.agent_vel[0] = [0.3 * math.cos(heading), 0.3 * math.sin(heading), 0.0]  # straight ahead
    dvl = compute_sensors(model, state, np.random.default_rng(0)).fields["dvl"][0]
    assert dvl == pytest.approx([0.3, 0.0, 0.0], abs=1e-12)


def test_the_dvl_loses_bottom_lock_high_above_the_seabed():
    sc = scenario(1, sensors={"dvl": {"max_altitude": 0.5}})
    model = build_model(sc, warm=False)
    state = build_initial_state(model, sc)
    assert np.isnan(compute_sensors(model, state, np.random.default_rng(0)).fields["dvl"][0]).all()


def info(**params) -> AgentInfo:
    return AgentInfo(id=0, kind="tracker", sim="t", pos=(0.0, 0.0, -10.0), heading=0.0,
                     dt=0.05, tick=0, mode="lockstep", sensors=(), params=params)


def test_in_the_plume_it_steers_up_current_and_casts_across_it_when_lost():
    """The current flows east (0.2 m/s); the tracker heads north (compass 0)."""
    tracker = PlumeTracker()
    tracker.setup(info(zigzag=0.0))
    # body frame, heading north: east is to the right (−y); water at rest relative to the body
    # while the body drifts east with it: flow 0, dvl (0, −0.2, 0)
    sensors = {"compass": 0.0, "flow": [0.0, 0.0, 0.0], "dvl": [0.0, -0.2, 0.0],
               "dissolved": 0.2, "pressure": 10.0}
    act = tracker.act(Reading(0, 0, 0.0, sensors))
    assert tracker.upstream() == pytest.approx(math.pi)  # west
    assert tracker.state == "surge" and act.fins[0] > 0  # turn left, from north to west
    for k in range(1, 200):  # 10 s without the plume
        act = tracker.act(Reading(0, k, 0.05 * k, {**sensors, "dissolved": 0.0}))
    assert tracker.state == "cast" and act.thrust[0] == pytest.approx(0.5)


def test_log_rate_is_the_least_squares_slope():
    from collections import deque

    samples = deque((t, 0.3 * t + 1.0) for t in np.linspace(0.0, 3.0, 61))
    assert log_rate(samples) == pytest.approx(0.3, rel=1e-12)


def test_source_distance_needs_the_true_source():
    with pytest.raises(ScenarioError, match=r"metrics\.source_distance\.source"):
        InProcessRun(scenario(1, metrics={"use": ["source_distance"],
                                          "source_distance": {"source": [1.0, 2.0]}}), "/tmp/x")
