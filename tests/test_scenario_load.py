"""Scenario parsing: packaged files load, errors name the file, key and expectation."""

import textwrap

import numpy as np
import pytest

from shoal.errors import ScenarioError
from shoal.rng import stream
from shoal.scenarios import TOP_LEVEL, default_path, load, packaged
from shoal.scenarios.placement import place

MINIMAL = """
[simulation]
name = "t"
[kinds.auv]
[[agents]]
kind = "auv"
behaviour = "pkg.mod:Cls"
placement = {kind = "point", pos = [0.0, 0.0, -5.0]}
"""


def write(tmp_path, text, name="x.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def error_for(tmp_path, text):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load(path)
    return str(err.value)


@pytest.mark.parametrize("name", packaged())
def test_every_packaged_scenario_loads(name):
    scenario = load(name)
    assert scenario.num_agents == len(scenario.agent_kinds) > 0
    assert scenario.label == f"scenarios/{name}.toml"


def test_default_scenario_is_the_papers_setup():
    scenario = load()
    assert default_path().name == "explorer_supporters.toml"
    assert scenario.agent_kinds.count("explorer") == 1
    assert scenario.agent_kinds.count("supporter") == 10
    assert scenario.agent_kinds[0] == "explorer"  # ids follow group order
    assert scenario.clock.mode == "lockstep" and scenario.clock.cycle == 0.01
    assert scenario.group_of(5).kind == "supporter"
    assert scenario.simulation.total_ticks(scenario.clock.cycle) == 6000


def test_minimal_file_gets_documented_defaults(tmp_path):
    s = load(write(tmp_path, MINIMAL))
    assert s.simulation.seed == 0 and s.simulation.duration == 60.0
    assert s.clock.lockstep_timeout == 1.0 and s.clock.join_timeout == 20.0
    assert s.world.gravity == 9.81 and s.world.restitution == 1.0
    assert s.features.collision and s.features.slick
    assert s.agents[0].count == 1 and s.agents[0].ids == range(0, 1)
    assert dict(s.terrain) == {} and s.faults == ()


def test_scenario_is_frozen(tmp_path):
    s = load(write(tmp_path, MINIMAL))
    with pytest.raises(AttributeError):
        s.clock = None
    with pytest.raises(TypeError):
        s.kinds["auv"]["mass"] = 3.0


def test_unknown_top_level_key_lists_the_valid_ones(tmp_path):
    msg = error_for(tmp_path, MINIMAL + "\n[bogus]\n")
    assert "x.toml: bogus" in msg
    for key in TOP_LEVEL:
        assert key in msg


@pytest.mark.parametrize(("change", "where", "expected"), [
    ("count = 0", "agents[0].count", "expected an integer >= 1"),
    ("count = -3", "agents[0].count", ">= 1"),
    ("count = 2.5", "agents[0].count", "expected an integer"),
    ("count = true", "agents[0].count", "expected an integer"),
])
def test_bad_counts(tmp_path, change, where, expected):
    text = MINIMAL.replace('kind = "auv"\n', f'kind = "auv"\n{change}\n')
    text = text.replace('kind = "point", pos = [0.0, 0.0, -5.0]',
                        'kind = "grid", origin = [0.0, 0.0, -5.0], spacing = [1.0, 1.0]')
    msg = error_for(tmp_path, text)
    assert f"x.toml: {where}" in msg and expected in msg


def test_unknown_kind_in_an_agent_group(tmp_path):
    msg = error_for(tmp_path, MINIMAL.replace('kind = "auv"\nbehaviour', 'kind = "sub"\nbehaviour'))
    assert "agents[0].kind" in msg and "unknown kind 'sub'" in msg and "auv" in msg


@pytest.mark.parametrize("behaviour", ["pkg.mod", "pkg.mod:", ":Cls", "pkg mod:Cls", "a:b:c"])
def test_behaviour_must_be_module_colon_class(tmp_path, behaviour):
    msg = error_for(tmp_path, MINIMAL.replace('"pkg.mod:Cls"', f'"{behaviour}"'))
    assert "agents[0].behaviour" in msg and "module.path:ClassName" in msg


def test_command_instead_of_behaviour(tmp_path):
    s = load(write(tmp_path, MINIMAL.replace('behaviour = "pkg.mod:Cls"',
                                             'command = ["./agent", "--fast"]')))
    assert s.agents[0].command == ("./agent", "--fast") and s.agents[0].behaviour is None
    both = MINIMAL.replace('behaviour = "pkg.mod:Cls"',
                           'behaviour = "a:B"\ncommand = ["x"]')
    assert "exactly one of behaviour" in error_for(tmp_path, both)
    assert "agents[0].command" in error_for(
        tmp_path, MINIMAL.replace('behaviour = "pkg.mod:Cls"', 'command = []'))


@pytest.mark.parametrize(("table", "line", "where", "expected"), [
    ("clock", 'mode = "fast"', "clock.mode", "expected one of lockstep, realtime"),
    ("clock", "cycle = 0", "clock.cycle", "expected a number > 0"),
    ("clock", "tempo = 1", "clock.tempo", "unknown key"),
    ("world", "restitution = 1.5", "world.restitution", "<= 1.0"),
    ("features", "collision = 1", "features.collision", "expected true or false"),
    ("features", "gravity = true", "features.gravity", "unknown key"),
    ("simulation", "seed = -1", "simulation.seed", ">= 0"),
    ("simulation", 'name = "a/b"', "simulation.name", "letters, digits"),
])
def test_type_and_range_errors_name_the_key(tmp_path, table, line, where, expected):
    text = MINIMAL.replace("[kinds.auv]", f"[{table}]\n{line}\n[kinds.auv]")
    if table == "simulation":
        text = MINIMAL.replace('name = "t"', line)
    msg = error_for(tmp_path, text)
    assert f"x.toml: {where}" in msg and expected in msg


def test_duration_and_ticks_are_exclusive(tmp_path):
    both = MINIMAL.replace('name = "t"', 'name = "t"\nduration = 1.0\nticks = 5')
    msg = error_for(tmp_path, both)
    assert "simulation.ticks" in msg
    s = load(write(tmp_path, MINIMAL.replace('name = "t"', 'name = "t"\nticks = 5')))
    assert s.simulation.total_ticks(0.01) == 5


def test_missing_kinds_and_agents(tmp_path):
    assert "x.toml: kinds: required" in error_for(tmp_path, '[simulation]\nname = "t"\n')
    assert "x.toml: agents: required" in error_for(tmp_path, "[kinds.auv]\n")


def test_faults_check_agent_ids(tmp_path):
    ok = load(write(tmp_path, MINIMAL + '\n[[faults]]\nat = 2.0\nkill = [0, "router"]\n'))
    assert ok.faults[0].at == 2.0 and ok.faults[0].kill == (0, "router")
    msg = error_for(tmp_path, MINIMAL + "\n[[faults]]\nat = 2.0\nkill = [3]\n")
    assert "faults[0].kill[0]" in msg and "0..0" in msg


def test_params_must_be_scalars(tmp_path):
    text = MINIMAL.replace('behaviour = "pkg.mod:Cls"',
                           'behaviour = "pkg.mod:Cls"\nparams = {range = 10.0, nested = [1]}')
    assert "agents[0].params.nested" in error_for(tmp_path, text)


def test_invalid_toml_names_the_file(tmp_path):
    assert "x.toml: not valid TOML" in error_for(tmp_path, "[simulation\n")


def test_unknown_packaged_name_lists_the_packaged_ones():
    with pytest.raises(ScenarioError, match="explorer_supporters"):
        load("no_such_scenario")


@pytest.mark.parametrize(("placement", "where", "expected"), [
    ('{kind = "circle"}', "placement.kind", "expected one of point, random_box, grid, seabed"),
    ('{kind = "point"}', "placement.pos", "required"),
    ('{kind = "point", pos = [1.0, 2.0]}', "placement.pos", "array of 3 numbers"),
    ('{kind = "random_box", min = [0.0, 0.0, 0.0], max = [1.0, -1.0, 1.0]}', "placement.max",
     "max >= min"),
    ('{kind = "seabed"}', "placement", "xy"),
    ('{kind = "point", pos = [0.0, 0.0, 0.0], heading = "north"}', "placement.heading",
     "expected a number"),
    ('{kind = "point", pos = [0.0, 0.0, 0.0], spread = 1}', "placement.spread", "unknown key"),
])
def test_placement_errors(tmp_path, placement, where, expected):
    text = MINIMAL.replace('{kind = "point", pos = [0.0, 0.0, -5.0]}', placement)
    msg = error_for(tmp_path, text)
    assert f"agents[0].{where}" in msg and expected in msg


def _placement(tmp_path, table, count):
    text = MINIMAL.replace('{kind = "point", pos = [0.0, 0.0, -5.0]}', table)
    text = text.replace('kind = "auv"\n', f'kind = "auv"\ncount = {count}\n')
    return load(write(tmp_path, text)).agents[0].placement


def seabed(xy):
    return -20.0 + 0.1 * xy[:, 0]


def test_grid_placement_is_row_major(tmp_path):
    p = _placement(tmp_path, '{kind = "grid", origin = [1.0, 2.0, -5.0], spacing = [3.0, 4.0], '
                             'columns = 2}', 5)
    pos, heading = place(p, 5, seabed, stream(0, "placement"))
    assert pos.tolist() == [[1, 2, -5], [4, 2, -5], [1, 6, -5], [4, 6, -5], [1, 10, -5]]
    assert heading.tolist() == [0.0] * 5


def test_random_box_is_deterministic_inside_the_box_and_above_the_seabed(tmp_path):
    p = _placement(tmp_path, '{kind = "random_box", min = [0.0, 0.0, -30.0], '
                             'max = [100.0, 10.0, -5.0], heading = "random"}', 50)
    a, ha = place(p, 50, seabed, stream(7, "placement"))
    b, hb = place(p, 50, seabed, stream(7, "placement"))
    assert np.array_equal(a, b) and np.array_equal(ha, hb)
    assert (a[:, 0] >= 0).all() and (a[:, 0] <= 100).all() and (a[:, 2] <= -5).all()
    assert (a[:, 2] >= seabed(a[:, :2]) + 1.0 - 1e-12).all()
    assert (ha >= 0).all() and (ha < 2 * np.pi).all() and len(set(ha.tolist())) == 50
    c, _ = place(p, 50, seabed, stream(8, "placement"))
    assert not np.array_equal(a, c)


def test_seabed_placement_anchors_at_terrain_plus_offset(tmp_path):
    p = _placement(tmp_path, '{kind = "seabed", xy = [[10.0, 0.0], [50.0, 5.0]], offset = 0.5}', 2)
    pos, _ = place(p, 2, seabed, stream(0, "placement"))
    assert pos.tolist() == [[10.0, 0.0, -18.5], [50.0, 5.0, -14.5]]
    bad = MINIMAL.replace('{kind = "point", pos = [0.0, 0.0, -5.0]}',
                          '{kind = "seabed", xy = [[1.0, 2.0]]}').replace(
        'kind = "auv"\n', 'kind = "auv"\ncount = 2\n')
    assert "placement.xy" in error_for(tmp_path, bad)


def test_point_placement_with_jitter_spreads_a_group(tmp_path):
    p = _placement(tmp_path, '{kind = "point", pos = [0.0, 0.0, -5.0], jitter = 1.0}', 4)
    pos, _ = place(p, 4, seabed, stream(0, "placement"))
    assert np.abs(pos - [0.0, 0.0, -5.0]).max() <= 1.0 and len({tuple(r) for r in pos}) == 4


@pytest.mark.parametrize("name", packaged())
def test_every_packaged_behaviour_can_be_imported(name):
    import importlib

    from shoal.agents.behaviour import Behaviour

    for group in load(name).agents:
        module, _, cls = group.behaviour.partition(":")
        assert issubclass(getattr(importlib.import_module(module), cls), Behaviour)
