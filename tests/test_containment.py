"""The containment task: the Skimmer behaviour, and oil_containment run in-process."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from shoal.agents.behaviour import AgentInfo, Reading
from shoal.agents.skimmer import Skimmer
from shoal.analyzer.runlog import load_run
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.scenarios import parse_document, resolve

KIND = {"skim_rate": 1e-6, "skim_depth": 0.6}


def skimmer(**params) -> Skimmer:
    b = Skimmer()
    b.bind(AgentInfo(id=0, kind="skimmer", sim="t", pos=(0.0, 0.0, -5.0), heading=0.0, dt=0.05,
                     tick=0, mode="lockstep", sensors=("pressure", "compass", "slick"),
                     params=params, kind_params=KIND))
    return b


def reading(tick: int, depth: float, slick: float, compass: float = 90.0) -> Reading:
    return Reading(0, tick, tick * 0.05, {"pressure": depth * 1.0197, "compass": compass,
                                          "slick": slick})


def test_it_climbs_then_skims_only_in_oil():
    b = skimmer()
    deep = b.act(reading(0, 4.0, 0.0))
    assert deep.thrust == (0.0, 0.0, 1.0) and not deep.skim and b.state == "surface"
    searching = b.act(reading(1, 0.4, 0.0))
    assert not searching.skim and b.state == "search"
    assert math.hypot(*searching.thrust[:2]) == pytest.approx(0.8)
    oil = b.act(reading(2, 0.4, 5e-7))
    assert oil.skim and b.state == "skim"
    assert math.hypot(*oil.thrust[:2]) == pytest.approx(0.3) and oil.thrust[2] == 0.3


def test_falling_thickness_turns_it_and_losing_the_oil_turns_it_back():
    b = skimmer(window=1.0, turn=90.0, lost_after=1.0)
    courses = set()
    for k in range(40):  # thickness halves every 10 ticks (0.5 s): log-rate −1.4 /s
        b.act(reading(k, 0.4, 1e-6 * 0.5 ** (k / 10)))
        courses.add(round(b.course, 9))
    assert b.state == "skim" and courses == {0.0, round(math.pi / 2, 9)}  # turns, alternating
    turned = b.course
    for k in range(40, 80):  # no oil: a moment's gap, then it turns back once
        b.act(reading(k, 0.4, 0.0))
    assert b.course == pytest.approx(turned + math.pi)
    for k in range(80, 140):
        b.act(reading(k, 0.4, 0.0))
    assert b.state == "search"


def test_a_kind_without_a_skimmer_is_refused():
    b = Skimmer()
    with pytest.raises(ValueError, match="carries no skimmer"):
        b.bind(AgentInfo(id=0, kind="auv", sim="t", pos=(0.0, 0.0, 0.0), heading=0.0, dt=0.05,
                         tick=0, mode="lockstep", sensors=(), kind_params={"skim_rate": 0.0}))


def test_the_containment_scenario_skims_oil_and_logs_its_metrics(tmp_path):
    """One Skimmer started over where the oil surfaces recovers oil; the run log has it all."""
    path, _ = resolve("oil_containment")
    doc = tomllib.loads(path.read_text())
    doc["simulation"]["duration"] = 100.0
    doc["agents"][0].update(count=1, placement={"kind": "point", "pos": [56.0, 62.0, -1.0]})
    InProcessRun(parse_document(doc, str(path)), tmp_path).run()
    _, metrics = load_run(tmp_path)
    recovered = np.array(metrics.column("oil_recovered").to_pylist(), dtype=float)
    share = metrics.column("oil_recovered.share").to_pylist()[-1]
    area = np.array(metrics.column("slick.area").to_pylist(), dtype=float)
    entropy = np.array(metrics.column("slick.entropy").to_pylist(), dtype=float)
    assert recovered[0] == 0.0 and recovered[-1] > 0.0
    assert np.all(np.diff(recovered) >= 0.0)
    assert 0.0 < share <= 1.0
    assert np.nanmax(area) > 0.0 and np.nanmax(entropy) > 0.0


def test_the_behaviour_check_before_a_run_sees_the_kinds_tools():
    """``shoal sweep``/``run`` check each group's setup first; the Skimmer needs kind_params."""
    from shoal.analyzer.study.paths import check_behaviours
    from shoal.scenarios import load

    check_behaviours(load("oil_containment"))
