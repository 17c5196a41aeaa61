"""Signal: exact direction and strength, occlusion, detection falling with distance, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.world.sensors import compute_sensors
from shoal.world.terrain import Terrain

SURE = {"signal": {"range_scale": 1e9, "absorption": 1.0}}  # p_detect = 1 at these ranges
LISTENERS = {"auv": {"sensors": ["signal"]}}


def detect(model, state, seed=0):
    return compute_sensors(model, state, np.random.default_rng(seed))


def test_direction_and_strength_are_exact_without_noise() -> None:
    emitter = [130.0, 140.0, -20.0]
    receivers = [[100.0, 100.0, -20.0], [130.0, 100.0, -20.0], [130.0, 140.0, -30.0]]
    model, state = make_world([emitter, *receivers], sensors=SURE,
                              heading=[0.0, 0.0, math.pi / 2, 0.0], pitch=[0, 0, 0, 0.3],
                              agent_emitting=[True, False, False, False])
    readings = detect(model, state)
    out = readings.encode_all(range(4))
    assert out[0]["signal_id"] == []  # an emitter does not sense itself
    assert [o["signal_id"] for o in out[1:]] == [[0], [0], [0]]
    np.testing.assert_allclose(out[1]["signal_dir"][0], [0.6, 0.8, 0.0], atol=1e-12)
    np.testing.assert_allclose(out[2]["signal_dir"][0], [1.0, 0.0, 0.0], atol=1e-12)  # north
    p = 0.3  # straight up seen from a body pitched nose-up by p
    np.testing.assert_allclose(out[3]["signal_dir"][0], [math.sin(p), 0.0, math.cos(p)],
                               atol=1e-12)
    for o, d in zip(out[1:], (50.0, 40.0, 10.0), strict=True):
        expected = 170.0 - 20.0 * math.log10(d) - d / 1000.0
        assert o["signal_strength"][0] == pytest.approx(expected, abs=0.05 + 1e-9)


def test_a_ridge_between_emitter_and_receiver_hides_the_signal() -> None:
    xs = np.arange(65) * 4.0
    ridge = np.where((xs >= 100.0) & (xs <= 112.0), -5.0, -50.0)
    terrain = Terrain(np.tile(ridge, (65, 1)), spacing=(4.0, 4.0))
    pos = [[60.0, 128.0, -30.0], [160.0, 128.0, -30.0], [90.0, 128.0, -30.0]]
    model, state = make_world(pos, terrain=terrain, sensors=SURE,
                              agent_emitting=[True, False, False])
    out = detect(model, state).encode_all(range(3))
    assert out[1]["signal_id"] == []  # behind the ridge
    assert out[2]["signal_id"] == [0]  # same side


def test_dead_or_silent_agents_emit_nothing_and_dead_receivers_sense_nothing() -> None:
    pos = [[100.0, 100.0, -20.0], [110.0, 100.0, -20.0], [120.0, 100.0, -20.0]]
    model, state = make_world(pos, sensors=SURE, agent_emitting=[True, True, False],
                              alive=[False, True, True])
    out = detect(model, state).encode_all(range(3))
    assert out[2]["signal_id"] == [1]
    assert out[0]["signal_id"] == []


def test_several_emitters_are_listed_by_id_with_beacons_sensed_like_the_explorer() -> None:
    kinds = {"auv": {"sensors": ["signal"]},
             "beacon": {"mobile": False, "anchored": True, "emits_signal": True,
                        "sensors": []}}
    pos = [[100.0, 100.0, -20.0], [100.0, 150.0, -49.0], [150.0, 100.0, -49.0],
           [120.0, 100.0, -20.0]]
    model, state = make_world(pos, kinds=kinds, agent_kinds=["auv", "beacon", "beacon", "auv"],
                              sensors=SURE, agent_emitting=[False, True, True, True])
    readings = detect(model, state)
    out = readings.encode_all(range(4))
    assert out[0]["signal_id"] == [1, 2, 3]
    assert out[1] == {}  # a beacon carrying no sensors gets an empty reading
    emitters, mask, direction, strength = readings.signal_padded()
    assert emitters.tolist() == [1, 2, 3]
    assert mask[0].tolist() == [True, True, True] and mask[3].tolist() == [True, True, False]
    np.testing.assert_allclose(direction[0, 1], np.array([50.0, 0.0, -29.0]) / math.hypot(50, 29))
    assert strength[0, 1] == pytest.approx(out[0]["signal_strength"][1])


def ring(distances: np.ndarray, depth: float = -20.0) -> np.ndarray:
    """Receivers at ``distances`` from an emitter at (256, 256, depth), on a spiral."""
    angle = np.arange(distances.size) * 2.399963
    pos = np.c_[256.0 + distances * np.cos(angle), 256.0 + distances * np.sin(angle),
                np.full(distances.size, depth)]
    return np.vstack([[256.0, 256.0, depth], pos])


@pytest.mark.parametrize(("detection", "scale", "expected"),
                         [("gaussian", 100.0, math.exp(-1.0)), ("logistic", 100.0, 0.5)])
def test_detection_probability_at_the_range_scale(detection, scale, expected) -> None:
    n = 3000
    pos = ring(np.full(n, scale))
    emitting = np.zeros(n + 1, bool)
    emitting[0] = True
    model, state = make_world(pos, kinds=LISTENERS, sensors={"signal": {"detection": detection,
                                                       "range_scale": scale}},
                              agent_emitting=emitting)
    _, mask, _, _ = detect(model, state, seed=11).signal_padded()
    rate = mask[1:, 0].mean()
    assert abs(rate - expected) < 4.0 * math.sqrt(expected * (1 - expected) / n)


def test_detection_falls_with_distance_and_stops_at_max_range() -> None:
    d = np.repeat([25.0, 100.0, 200.0, 260.0], 1500)
    emitting = np.zeros(d.size + 1, bool)
    emitting[0] = True
    model, state = make_world(ring(d), agent_emitting=emitting, kinds=LISTENERS,
                              sensors={"signal": {"range_scale": 150.0, "max_range": 250.0}})
    _, mask, _, _ = detect(model, state, seed=5).signal_padded()
    rates = mask[1:, 0].reshape(4, -1).mean(axis=1)
    expected = np.exp(-np.square(np.array([25.0, 100.0, 200.0]) / 150.0))
    np.testing.assert_allclose(rates[:3], expected, atol=4 * math.sqrt(0.25 / 1500))
    assert rates[0] > rates[1] > rates[2] > rates[3] == 0.0


def test_angular_noise_grows_with_distance_and_strength_noise_has_its_sigma() -> None:
    d = np.repeat([40.0, 160.0], 2000)
    emitting = np.zeros(d.size + 1, bool)
    emitting[0] = True
    table = {"signal": {"range_scale": 1e9, "angle_sigma": 0.0, "angle_sigma_per_m": 5e-4,
                        "strength_sigma": 2.0, "strength_resolution": 0.0}}
    model, state = make_world(ring(d), agent_emitting=emitting, sensors=table, noise=True,
                              kinds=LISTENERS)
    readings = detect(model, state, seed=2)
    _, mask, direction, strength = readings.signal_padded()
    assert mask[1:, 0].all()
    true = state.bodies.agent_pos[0] - state.bodies.agent_pos[1:]
    true /= np.linalg.norm(true, axis=1)[:, None]  # headings are 0, pitch 0: body = world
    error = np.arccos(np.clip(np.sum(direction[1:, 0] * true, axis=1), -1, 1)).reshape(2, -1)
    rms = np.sqrt(np.mean(error**2, axis=1))
    np.testing.assert_allclose(rms, math.sqrt(2) * 5e-4 * np.array([40.0, 160.0]), rtol=0.1)
    clean = 170.0 - 20.0 * np.log10(d) - d / 1000.0
    residual = strength[1:, 0] - clean
    assert abs(residual.mean()) < 4 * 2.0 / math.sqrt(d.size)
    assert residual.std() == pytest.approx(2.0, rel=0.06)


def test_an_emitter_in_the_same_place_as_the_receiver_is_not_sensed() -> None:
    pos = [[100.0, 100.0, -20.0], [100.0, 100.0, -20.0]]
    model, state = make_world(pos, sensors=SURE, agent_emitting=[True, False])
    readings = detect(model, state)
    assert readings.signal["signal_receiver"].size == 0
    assert readings.for_agent(1)["signal_id"] == []
