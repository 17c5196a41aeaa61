"""``[[faults]] kill_fraction``: random agents from the run's seed, killed at the fault's tick."""

from __future__ import annotations

import pytest

from shoal.analyzer.runlog import load_run
from shoal.analyzer.study import paths
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.errors import ScenarioError
from shoal.scenarios import load, parse_document


def with_faults(faults, seed=42):
    base = load("explorer_supporters")
    return parse_document({**base.raw, "faults": faults,
                           "simulation": {**base.raw["simulation"], "seed": seed}}, "test")


def test_kill_fraction_draws_agents_from_the_seed():
    a = with_faults([{"at": 2.0, "kill_fraction": 0.3, "kinds": ["supporter"]}]).faults[0]
    b = with_faults([{"at": 2.0, "kill_fraction": 0.3, "kinds": ["supporter"]}]).faults[0]
    c = with_faults([{"at": 2.0, "kill_fraction": 0.3, "kinds": ["supporter"]}], seed=7).faults[0]
    assert a.kill == b.kill and len(a.kill) == 3 and 0 not in a.kill  # the Explorer is id 0
    assert a.kill != c.kill
    every = with_faults([{"at": 2.0, "kill_fraction": 1.0}]).faults[0]
    assert every.kill == tuple(range(11))
    assert with_faults([{"at": 2.0, "kill_fraction": 0.0}]).faults[0].kill == ()
    both = with_faults([{"at": 2.0, "kill": [0], "kill_fraction": 0.2,
                         "kinds": ["supporter"]}]).faults[0]
    assert both.kill[0] == 0 and len(both.kill) == 3


@pytest.mark.parametrize("fault, words", [
    ({"at": 1.0, "kill_fraction": 1.5}, "kill_fraction"),
    ({"at": 1.0, "kill_fraction": 0.5, "kinds": ["shark"]}, "shark"),
    ({"at": 1.0, "kinds": ["supporter"], "kill": [1]}, "only with kill_fraction"),
    ({"at": 1.0}, "kill"),
])
def test_bad_fault_tables_are_named(fault, words):
    with pytest.raises(ScenarioError, match=words):
        with_faults([fault])


def test_a_study_path_adds_a_fault_and_inprocess_kills_on_its_tick(tmp_path):
    base = load("explorer_supporters")
    doc = paths.apply(base.raw, {"faults[0].at": 0.5, "faults[0].kill_fraction": 0.5,
                                 "faults[0].kinds": ["supporter"], "simulation.duration": 1.0})
    scenario = paths.check(doc, base.label, base.path)
    victims = scenario.faults[0].kill
    assert len(victims) == 5
    InProcessRun(scenario, tmp_path / "run").run()
    state, metrics = load_run(tmp_path / "run")
    alive = metrics.column("alive.supporter").to_pylist()
    assert alive[49] == 10 and alive[50] == 5 and alive[-1] == 5  # tick 50 = 0.5 s
    dead = state.filter(state.column("tick").to_numpy() == 100)
    assert sorted(i for i, a in zip(dead.column("id").to_pylist(),
                                    dead.column("alive").to_pylist(), strict=True) if not a) \
        == list(victims)


def test_a_rust_group_is_checked_by_the_bus_and_refused_in_process(tmp_path):
    import copy

    base = load("explorer_supporters")
    doc = copy.deepcopy(dict(base.raw))
    doc["agents"][1] = {**doc["agents"][1], "language": "rust", "behaviour": "supporter"}
    scenario = paths.check(doc, base.label, base.path)  # no Python import of "supporter"
    with pytest.raises(ScenarioError, match="--engine bus"):
        InProcessRun(scenario, tmp_path / "run")
