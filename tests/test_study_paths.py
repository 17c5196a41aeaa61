"""Scenario value paths and the study design: applying, checking, seeds (pure units)."""

from __future__ import annotations

import pytest

from shoal.analyzer.study import paths
from shoal.analyzer.study.design import Design, grid_axis, run_seed
from shoal.errors import ScenarioError
from shoal.scenarios import load


@pytest.fixture(scope="module")
def base():
    return load("explorer_supporters")


def test_apply_addresses_groups_by_name_and_creates_tables(base):
    doc = paths.apply(base.raw, {"agents.supporter.params.range": 12.5,
                                 "simulation.seed": 3,
                                 "channel.acoustic.source_level_db": 160.0})
    groups = {g.get("name", g["kind"]): g for g in doc["agents"]}
    assert groups["supporter"]["params"]["range"] == 12.5
    assert groups["explorer"]["params"] == {"emit": True}
    assert doc["simulation"]["seed"] == 3
    assert doc["channel"]["acoustic"]["source_level_db"] == 160.0
    assert base.raw["agents"][1]["params"]["range"] == 10.0  # the scenario is untouched
    scenario = paths.check(doc, base.label, base.path)
    assert scenario.agents[1].params["range"] == 12.5


@pytest.mark.parametrize("path, value, words", [
    ("agents.nobody.params.range", 1.0, "no [[agents]] group named 'nobody'"),
    ("faults.kill_fraction", 0.5, "no [[faults]]"),
    ("simulation", 1, "not a whole table"),
    ("agents.supporter.params..range", 1, "dotted path"),
])
def test_bad_paths_are_named(base, path, value, words):
    with pytest.raises(ScenarioError) as info:
        paths.apply(base.raw, {path: value})
    assert path in str(info.value) and words in str(info.value)


@pytest.mark.parametrize("path, value, words", [
    ("agents.supporter.params.variant", "spheer", "params.variant"),
    ("agents.supporter.params.range", -5.0, "params.range"),
    ("simulation.duration", "long", "simulation.duration"),
    ("nosuchtable.x", 1, "unknown top-level table"),
    ("channel.acoustic.no_such_key", 1, "no_such_key"),
])
def test_bad_values_fail_the_check(base, path, value, words):
    doc = paths.apply(base.raw, {path: value})
    with pytest.raises(ScenarioError) as info:
        paths.check(doc, base.label, base.path)
    assert words in str(info.value)


def test_values_parse_as_toml():
    assert [paths.parse_value(v) for v in paths.split_values("5,5.0,true,basic,[1, 2]")] == \
        [5, 5.0, True, "basic", [1, 2]]


def test_seeds_derive_from_study_seed_combination_and_repeat():
    design = Design("explorer_supporters", axes=(grid_axis("agents.supporter.params.range",
                                                           [5.0, 10.0]),), repeats=2, seed=7)
    runs = design.runs()
    assert len(runs) == 4 and len({r.seed for r in runs}) == 4
    assert [r.seed for r in runs] == [r.seed for r in design.runs()]  # reproducible
    assert runs[0].seed == run_seed(7, {"agents.supporter.params.range": 5.0}, 0)
    other = Design("explorer_supporters", axes=(grid_axis("agents.supporter.params.range",
                                                          [5.0, 10.0]),), repeats=2, seed=8)
    assert {r.seed for r in other.runs()}.isdisjoint({r.seed for r in runs})
    grown = Design("explorer_supporters", axes=(grid_axis("agents.supporter.params.range",
                                                          [5.0, 10.0, 20.0]),), repeats=2, seed=7)
    keep = {r.key: r.seed for r in grown.runs()}
    assert all(keep[r.key] == r.seed for r in runs)  # growing the grid keeps finished runs


def test_seed_path_is_not_fixed():
    with pytest.raises(ScenarioError, match="--seed"):
        Design("explorer_supporters", fixed={"simulation.seed": 3})


@pytest.mark.parametrize("flag, words", [
    ("agents.nobody.params.range=1,2", "--grid agents.nobody.params.range=1"),
    ("agents.supporter.params.variant=basic,spheer", "'spheer'"),
    ("terrain.roughness=0.5,nope", "terrain.roughness"),
])
def test_a_bad_grid_stops_the_sweep_before_any_run(tmp_path, capsys, flag, words):
    from shoal.cli import main

    out = tmp_path / "study"
    code = main(["sweep", "explorer_supporters", "--grid", flag, "--out", str(out),
                 "--engine", "inprocess", "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert words in err and err.startswith("shoal sweep: ")
    assert not out.exists()  # nothing ran, nothing was written


def test_the_figure3_study_file_expands_to_90_checked_runs():
    import argparse
    from pathlib import Path

    from shoal.analyzer.study.cli import design_from
    from shoal.analyzer.study.sweep import prepare

    study = Path(__file__).resolve().parents[1] / "scenarios" / "studies" / "figure3.toml"
    args = argparse.Namespace(study=str(study), grid=[], set=[], repeats=None, seed=None,
                              jobs=None, engine=None, dask=None, out=None, timeout=None)
    design, run = design_from(args)
    prepared = prepare(design)
    assert len(prepared.runs) == 90 and run["engine"] == "inprocess" and run["jobs"] == 2
    assert run["out"] == str(Path("studies") / "figure3")
    cases = {r.combination["behaviour"]: r.values for r in prepared.runs}
    assert cases["extra_thrust"]["agents.supporter.params.extra_thrust"] is True
    assert cases["sphere"]["agents.supporter.params.variant"] == "sphere"
    assert {r.values["simulation.duration"] for r in prepared.runs} == {60.0}
