"""``shoal run --agents N``: the scenario grown to N agents at its own density, and bad counts."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from shoal.errors import ScenarioError
from shoal.scenarios import load, parse_document
from shoal.scenarios.scale import (
    JOIN_PER_AGENT,
    LOCKSTEP_PER_AGENT,
    MAX_RESOLUTION,
    scale_document,
)


@pytest.fixture(scope="module")
def default():
    return load("explorer_supporters")


def parsed(doc, default):
    return parse_document(doc, "scaled", path=default.path)


def test_the_largest_group_takes_the_difference(default):
    scaled = parsed(scale_document(default.raw, 10_000), default)
    assert [g.count for g in scaled.agents] == [1, 9_999]
    assert scaled.num_agents == 10_000
    assert [g.first_id for g in scaled.agents] == [0, 1]


def test_the_density_stays_the_scenarios(default):
    doc = scale_document(default.raw, 1100)
    factor = math.sqrt(1100 / 11)  # 100x the agents over 100x the area: 10x the side
    side = doc["terrain"]["size"]
    assert side == pytest.approx([128.0 * factor, 128.0 * factor])
    assert 1100 / (side[0] * side[1]) == pytest.approx(11 / 128 ** 2)
    # the explorer's point and the supporters' box move away from the origin by the same factor
    assert doc["agents"][0]["placement"]["pos"] == pytest.approx([64 * factor, 64 * factor, -10])
    box = doc["agents"][1]["placement"]
    assert box["min"] == pytest.approx([34 * factor, 34 * factor, -14])
    assert box["max"] == pytest.approx([94 * factor, 94 * factor, -6])
    area = (box["max"][0] - box["min"][0]) * (box["max"][1] - box["min"][1])
    assert area == pytest.approx(60 ** 2 * factor ** 2)
    # the vertex spacing (1 m) kept: 129 vertices over 128 m -> 1281 wanted, capped
    assert doc["terrain"]["resolution"] == MAX_RESOLUTION


def test_a_random_terrain_keeps_its_vertex_spacing_below_the_cap(default):
    doc = scale_document(default.raw, 44)  # side x 2: 257 vertices keep 1 m
    assert doc["terrain"]["resolution"] == 257
    assert doc["terrain"]["size"] == pytest.approx([256.0, 256.0])


def test_fewer_agents_shrink_no_terrain(default):
    doc = scale_document(default.raw, 3)
    assert doc["terrain"] == dict(default.raw["terrain"])
    assert [g["count"] for g in doc["agents"]] == [1, 2]
    assert doc["agents"][1]["placement"] == dict(default.raw["agents"][1]["placement"])


def test_the_clock_waits_grow_with_the_agents(default):
    doc = scale_document(default.raw, 10_000)
    assert doc["clock"]["join_timeout"] == pytest.approx(JOIN_PER_AGENT * 10_000)
    assert doc["clock"]["lockstep_timeout"] == pytest.approx(LOCKSTEP_PER_AGENT * 10_000)
    small = scale_document(default.raw, 20)["clock"]
    assert (small["join_timeout"], small["lockstep_timeout"]) == (20.0, 1.0)


def test_the_file_is_left_unchanged(default):
    before = repr(default.raw)
    scale_document(default.raw, 500, language="rust")
    assert repr(default.raw) == before


def test_language_rust_runs_each_kinds_packaged_behaviour(default):
    scaled = parsed(scale_document(default.raw, 50, language="rust"), default)
    assert [(g.language, g.behaviour) for g in scaled.agents] == [
        ("rust", "explorer"), ("rust", "supporter")]


@pytest.mark.parametrize("bad", [0, -3, 1.5, "100", True, None])
def test_a_bad_count_is_refused_naming_the_flag(default, bad):
    with pytest.raises(ScenarioError, match=r"--agents.*whole number of agents >= 1"):
        scale_document(default.raw, bad)


def test_a_count_the_other_groups_already_fill_is_refused(default):
    with pytest.raises(ScenarioError, match=r"more than 1 agents.*agents\[1\]"):
        scale_document(default.raw, 1)


def test_a_kind_without_a_rust_behaviour_is_named(default):
    doc = scale_document(default.raw, 11)
    doc["agents"][0]["kind"] = "plume"
    with pytest.raises(ScenarioError, match=r"agents\[0\].*'plume' has no packaged Rust"):
        scale_document(doc, 11, language="rust")


@pytest.mark.parametrize(("value", "shown"), [("0", "got 0"), ("-5", "got -5"),
                                              ("1.5", "got '1.5'"), ("many", "got 'many'")])
def test_shoal_run_refuses_a_bad_agents_flag_before_starting_anything(value, shown):
    done = subprocess.run([sys.executable, "-m", "shoal.cli", "run", "--agents", value],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert f"argument --agents: expected an integer >= 1, {shown}" in done.stderr
