"""Noise statistics, quantisation, dropout and determinism under a seed."""

from __future__ import annotations

import math

import gsw
import numpy as np
import pytest
from test_sensors_world import make_world

from shoal.world.sensors import NoiseSpec, compute_sensors

N = 4000


def test_gaussian_noise_has_its_mean_bias_and_sigma() -> None:
    spec = NoiseSpec(sigma=0.3, bias=0.1)
    out = spec.apply(np.full(N, 5.0), np.random.default_rng(1))
    assert abs(out.mean() - 5.1) < 4 * 0.3 / math.sqrt(N)
    assert out.std() == pytest.approx(0.3, rel=0.05)


def test_quantisation_and_clipping() -> None:
    spec = NoiseSpec(sigma=1.0, resolution=0.25)
    out = spec.apply(np.zeros(N), np.random.default_rng(2), low=-1.0, high=1.0)
    assert np.all(np.isclose(out * 4, np.round(out * 4)))
    assert out.min() == -1.0 and out.max() == 1.0
    tenth = NoiseSpec(sigma=10.0, resolution=0.1).apply(np.zeros(50), np.random.default_rng(3))
    assert all(len(repr(v).split(".")[-1]) <= 1 for v in tenth.tolist())  # 89.3, never 89.30..01


def test_dropout_drops_whole_rows_at_its_rate() -> None:
    spec = NoiseSpec(dropout=0.2)
    out = spec.apply(np.ones((N, 3)), np.random.default_rng(4))
    lost = np.isnan(out)
    assert np.all(lost.all(axis=1) == lost.any(axis=1))
    rate = lost[:, 0].mean()
    assert abs(rate - 0.2) < 4 * math.sqrt(0.2 * 0.8 / N)


def test_pressure_readings_scatter_around_teos10_with_the_configured_noise() -> None:
    pos = np.c_[np.full(N, 10.0), np.full(N, 10.0), np.full(N, -30.0)]
    model, state = make_world(pos, kinds={"auv": {"sensors": ["pressure"]}},
                              sensors={"pressure": {"sigma": 0.05, "bias": 0.02}}, noise=True)
    got = compute_sensors(model, state, np.random.default_rng(5))["pressure"]
    true = float(gsw.p_from_z(-30.0, 0.0))
    assert abs(got.mean() - (true + 0.02)) < 4 * 0.05 / math.sqrt(N) + 0.005  # + quantisation
    assert got.std() == pytest.approx(0.05, rel=0.1)


def test_compass_noise_wraps_into_0_360() -> None:
    pos = [[10.0, 10.0, -10.0]] * N
    model, state = make_world(pos, heading=np.full(N, math.pi / 2),
                              kinds={"auv": {"sensors": ["compass"]}},
                              sensors={"compass": {"sigma": 2.0}}, noise=True)
    got = compute_sensors(model, state, np.random.default_rng(6))["compass"]
    assert np.all((got >= 0.0) & (got < 360.0))
    assert (got > 350.0).any() and (got < 10.0).any()


def test_sonar_dropout_reads_max_range() -> None:
    pos = [[100.0, 100.0, -20.0]] * 500
    model, state = make_world(pos, kinds={"auv": {"radius": 0.5, "sensors": ["sonar"]}},
                              sensors={"sonar": {"beams": [[0, -90]], "dropout": 0.3,
                                                 "sigma": 0.0, "bodies": False}}, noise=True)
    got = compute_sensors(model, state, np.random.default_rng(7))["sonar"][:, 0]
    assert set(np.round(got, 6).tolist()) == {29.5, 50.0}
    assert abs((got == 50.0).mean() - 0.3) < 0.1


def world_with_everything():
    rng = np.random.default_rng(9)
    pos = np.c_[rng.uniform(50, 450, (60, 2)), rng.uniform(-45, -5, 60)]
    emitting = np.zeros(60, bool)
    emitting[[0, 7]] = True
    return make_world(pos, heading=rng.uniform(-3, 3, 60), noise=True,
                      agent_emitting=emitting, sensors={"pressure": {"dropout": 0.1}})


def test_the_same_seed_gives_the_same_readings_and_another_seed_differs() -> None:
    model, state = world_with_everything()
    ids = range(model.num_agents)
    a = compute_sensors(model, state, np.random.default_rng(42)).encode_all(ids)
    b = compute_sensors(model, state, np.random.default_rng(42)).encode_all(ids)
    c = compute_sensors(model, state, np.random.default_rng(43)).encode_all(ids)
    assert a == b
    assert a != c
