"""The slick and oil_recovered metrics (analyzer.slick) on hand-made world/state messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoal import protocol
from shoal.analyzer.context import Setup
from shoal.analyzer.core import AnalyzerCore
from shoal.analyzer.slick import raster
from shoal.errors import ScenarioError


def setup(metrics):
    return Setup(sim="t", agent_kinds=("skimmer",), agent_params=({},), cycle=0.01,
                 metrics=metrics)


def state(tick, patches, radius, oil=(0.0, 0.0, 0.0)):
    msg = {"v": 1, "tick": tick, "time": tick * 0.01, "n": 1, "kinds": ["skimmer"],
           "kind": np.zeros(1, "<i2").tobytes(), "pos": np.zeros(3).tobytes(),
           "vel": np.zeros(3).tobytes(), "heading": np.zeros(1).tobytes(),
           "battery": np.ones(1).tobytes(), "alive": np.ones(1, "u1").tobytes(),
           "emitting": np.zeros(1, "u1").tobytes(),
           "slick": np.asarray(patches, "<f8").reshape(-1, 3).tobytes()}
    if radius is not None:
        msg["slick_radius"] = np.asarray(radius, "<f8").tobytes()
        msg.update(zip(("oil_surfaced", "oil_recovered", "oil_dispersed"), oil, strict=True))
    return protocol.encode("state", msg)


def values(metrics, *messages):
    core = AnalyzerCore(setup(metrics))
    out = None
    for m in messages:
        got = core.state(m)
        out = got.values if got is not None else out
    return out


def test_union_area_of_one_patch_and_of_overlapping_patches():
    one = np.array([[0.0, 0.0, 1e-4]])
    area, mass, _ = raster(one, np.array([5.0]), 0.05, 10**7)
    assert area == pytest.approx(math.pi * 25.0, rel=0.01)
    assert mass.sum() == pytest.approx(math.pi * 25.0 * 1e-4, rel=1e-12)
    same = np.array([[0.0, 0.0, 1e-4], [0.0, 0.0, 2e-4]])  # on top of each other: counted once
    assert raster(same, np.array([5.0, 5.0]), 0.05, 10**7)[0] == pytest.approx(area)
    apart = np.array([[0.0, 0.0, 1e-4], [20.0, 0.0, 1e-4]])
    assert raster(apart, np.array([5.0, 5.0]), 0.05, 10**7)[0] == pytest.approx(2 * area)
    tiny = np.array([[0.0, 0.0, 1e-3], [0.01, 0.0, 1e-3]])  # below a cell: π R² each
    assert raster(tiny, np.array([0.01, 0.01]), 0.5, 10**7)[0] == pytest.approx(
        2 * math.pi * 1e-4)


def test_entropy_is_zero_in_one_cell_and_one_bit_more_for_two_equal_patches():
    from shoal.analyzer import functions as fn

    tiny = raster(np.array([[0.2, 0.2, 1e-3]]), np.array([0.01]), 0.5, 10**7)[1]
    assert fn.shannon_entropy(tiny) == 0.0
    r = np.array([2.0, 2.0])
    one = fn.shannon_entropy(raster(np.array([[0.0, 0.0, 1e-4]]), r[:1], 0.25, 10**7)[1])
    two = fn.shannon_entropy(raster(np.array([[0.0, 0.0, 1e-4], [10.0, 0.0, 1e-4]]), r,
                                    0.25, 10**7)[1])
    assert one > 5.0
    assert two == pytest.approx(one + 1.0, abs=1e-9)  # the grid is aligned on both centres


def test_the_metrics_through_the_analyzer_core():
    metrics = {"use": ["slick", "oil_recovered"], "slick": {"cell": 0.1, "interval": 0.0}}
    got = values(metrics, state(1, [[0.0, 0.0, 1e-4]], [3.0], oil=(0.004, 0.001, 0.0005)))
    assert got["slick.area"] == pytest.approx(math.pi * 9.0, rel=0.01)
    assert got["slick.volume"] == pytest.approx(math.pi * 9.0 * 1e-4, rel=1e-12)
    assert got["slick.entropy"] > 0.0
    assert got["oil_recovered"] == 0.001 and got["oil_recovered.share"] == 0.25
    assert got["oil_dispersed.share"] == pytest.approx(0.125)
    older = values(metrics, state(1, [[0.0, 0.0, 1e-4]], None))  # a world without the fields
    assert older["slick.area"] is None and older["oil_recovered"] is None


def test_the_raster_is_held_between_intervals():
    metrics = {"use": ["slick"], "slick": {"cell": 0.1, "interval": 1.0}}
    core = AnalyzerCore(setup(metrics))
    first = core.state(state(0, [[0.0, 0.0, 1e-4]], [1.0])).values
    later = core.state(state(50, [[0.0, 0.0, 1e-4]], [2.0])).values  # 0.5 s on: held
    last = core.state(state(100, [[0.0, 0.0, 1e-4]], [2.0])).values
    assert later["slick.area"] == first["slick.area"]
    assert last["slick.area"] == pytest.approx(4 * first["slick.area"], rel=0.05)


@pytest.mark.parametrize(("table", "where"), [({"cell": 0.0}, "metrics.slick.cell"),
                                              ({"interval": -1.0}, "metrics.slick.interval"),
                                              ({"max_cells": 0}, "metrics.slick.max_cells")])
def test_bad_options_name_the_key(table, where):
    with pytest.raises(ScenarioError, match=where.replace(".", r"\.")):
        AnalyzerCore(setup({"use": ["slick"], "slick": table}))
