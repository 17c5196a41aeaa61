"""First contact, the pure parts: range-checked flags, declared params, scenario checks, run ids.

Each bad scenario below is one a new user met (issue 10): ``shoal check`` (the same checks as
``shoal run``'s first step) must name the file, the key and what was expected.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from shoal.agents.behaviour import AgentInfo, Behaviour, check_params
from shoal.argtypes import PORT, SEED, count, seconds
from shoal.errors import ScenarioError, ShoalError
from shoal.preflight import check_scenario, describe_packaged, summary

DEFAULT = (Path(__file__).resolve().parents[1] / "scenarios" / "explorer_supporters.toml")


def test_range_checked_flags_say_what_was_expected():
    assert count(1)("3") == 3 and SEED("0") == 0 and PORT("7447") == 7447
    for parse, text, message in ((count(1), "0", "expected an integer >= 1, got 0"),
                                 (count(1), "x", "expected an integer >= 1, got 'x'"),
                                 (SEED, "-1", "expected an integer in 0.."),
                                 (PORT, "0", "expected an integer in 1..65535, got 0"),
                                 (seconds(0.0, open_low=True), "0", "> 0"),
                                 (seconds(0.0), "nan", "expected a number of seconds >= 0")):
        with pytest.raises(argparse.ArgumentTypeError, match=message):
            parse(text)


class Declared(Behaviour):
    accepts = ("range", "tolerance")


def test_an_unknown_param_is_an_error_with_a_close_match():
    check_params(Declared, {"range": 1.0}, "x.toml: agents[1].params")
    with pytest.raises(ScenarioError) as err:
        check_params(Declared, {"rnage": 1.0}, "x.toml: agents[1].params")
    assert str(err.value).startswith("x.toml: agents[1].params.rnage: Declared has no parameter")
    assert "did you mean 'range'?" in str(err.value)
    check_params(Behaviour, {"anything": 1}, "p")  # undeclared: not checked


class Recording(dict):
    """Params that remember every key a behaviour asked for."""

    def __init__(self) -> None:
        super().__init__()
        self.asked: set[str] = set()

    def get(self, key, default=None):
        self.asked.add(key)
        return default


@pytest.mark.parametrize("path", ["shoal.agents.explorer:Explorer",
                                  "shoal.agents.supporter:Supporter",
                                  "shoal.agents.beacon:Beacon", "shoal.agents.tender:Tender",
                                  "shoal.agents.relay:Relay", "shoal.agents.relay:Gateway"])
def test_every_shipped_behaviour_declares_exactly_the_params_it_reads(path):
    from shoal.agents.cli import load_behaviour

    cls = load_behaviour(path)
    params = Recording()
    info = AgentInfo(id=1, kind="k", sim="s", pos=(0.0, 0.0, -5.0), heading=0.0, dt=0.01,
                     tick=0, mode="lockstep", sensors=(), params=params)
    cls().setup(info)
    assert params.asked == set(cls.accepts)


def write(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT.read_text()
    assert old in text, old
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, key, expected", [
    ("resolution = 129", "resolution = 100", "terrain.resolution", "2^k + 1"),
    ("roughness = ", "roughnes = ", "terrain.roughnes", "unknown"),
    ("mass = 20.0", 'mass = "heavy"', "kinds.explorer.mass", "number, got 'heavy'"),
    ("speed_max = 1.5", "speed_max = -2", "kinds.explorer.speed_max", "positive number, got -2"),
    ("range = 10.0", "rnage = 10.0", "agents[1].params.rnage", "did you mean 'range'?"),
    ('behaviour = "shoal.agents.supporter:Supporter"', 'behaviour = "no_such_mod:Supporter"',
     "agents[1].behaviour", "cannot import no_such_mod"),
    ('model = "acoustic"', 'model = "carrier-pigeon"', "channel", "carrier-pigeon"),
])
def test_bad_scenarios_name_the_file_the_key_and_what_was_expected(tmp_path, old, new, key,
                                                                    expected):
    path = write(tmp_path, old, new)
    with pytest.raises(ShoalError) as err:
        check_scenario(str(path))
    message = str(err.value)
    assert message.startswith(f"{path}: {key}"), message
    assert expected in message, message


def test_an_unknown_metric_names_the_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(DEFAULT.read_text() + '\n[metrics]\nuse = ["alive", "nonsense"]\n'
                    if "[metrics]" not in DEFAULT.read_text() else
                    DEFAULT.read_text().replace("[metrics]", '[metrics]\nuse = ["alive", "x1"]'))
    with pytest.raises(ShoalError, match=rf"^{path}: metrics.use\[1\]: unknown metric"):
        check_scenario(str(path))


def test_check_summarises_what_the_scenario_declares():
    lines = summary(check_scenario("explorer_supporters"))
    text = "\n".join(lines)
    assert lines[0].startswith("scenarios/explorer_supporters.toml: ok")
    assert "11 in 2 groups" in text and "10 x supporter" in text and "channel: acoustic" in text


def test_scenarios_lists_every_packaged_one():
    from shoal.scenarios import packaged

    lines = describe_packaged()
    assert [line.split()[0] for line in lines] == packaged()


def test_top_level_help_imports_no_command_module():
    code = ("import sys\nfrom shoal.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('shoal.') and m not in "
            "('shoal.cli',)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_top_level_help_matches_each_commands_own(capsys):
    from shoal.cli import COMMANDS, HELP, build_parser

    assert list(HELP) == list(COMMANDS)
    for name in COMMANDS:
        parser = build_parser([name])
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        helps = {c.dest: c.help for c in sub._choices_actions}
        assert helps.get(name, HELP[name]) == HELP[name], name


def test_live_runs_are_told_apart_by_run_id(tmp_path, monkeypatch):
    from shoal.runstate import (
        RunState,
        live_runs,
        new_run_folder,
        pick_run,
        remove_run_state,
        write_run_state,
    )

    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    a, b = new_run_folder("s", tmp_path / "runs"), new_run_folder("s", tmp_path / "runs")
    assert a != b and a.is_dir() and b.is_dir()  # same second, two folders
    states = [RunState(sim="s", launcher=os.getpid(), endpoint=f"tcp/127.0.0.1:{p}",
                       run_id=f.name, folder=str(f)) for f, p in ((a, 1), (b, 2))]
    for state in states:
        write_run_state(state)
    assert (a / "run-state.json").is_file()
    assert [r.run_id for r in live_runs("s")] == [a.name, b.name]
    assert pick_run(None)[0] is None and "several runs are live" in pick_run(None)[1]
    remove_run_state(states[0])
    assert pick_run(None)[0].endpoint == "tcp/127.0.0.1:2"
    dead = RunState(sim="t", launcher=2**22 + 12345, endpoint="x", run_id="gone")
    write_run_state(dead)
    assert [r.run_id for r in live_runs()] == [b.name]  # a dead launcher's entry is ignored


def test_the_run_summary_counts_deaths_dockings_and_messages():
    import msgpack

    from shoal.launch.summary import RunTally

    class Sample:
        def __init__(self, msg):
            self.payload = type("Payload", (), {"to_bytes": lambda _: msgpack.packb(msg)})()

    tally = RunTally()
    tally.on_world_events(Sample({"events": [{"type": "death", "id": 2}, {"type": "dock"},
                                             {"type": "death", "id": 5}, "not a map"]}))
    tally.on_world_events(Sample([1, 2]))  # malformed: ignored
    tally.on_router_events(Sample({"events": [{"type": "links", "delivered": 3,
                                               "below_threshold": 2, "half_duplex": 1}]}))
    tally.on_metrics(Sample({"tick": 9, "values": {"alive": 9.0, "range_ratio.mean": None,
                                                   "connectivity.largest_fraction": 0.5}}))
    lines = tally.lines(killed={2: "fault at 1 s"}, router=True)
    assert lines[0] == "deaths 2: 2 (fault at 1 s), 5 (process ended)"
    assert lines[1].startswith("dockings 1, collisions 0")
    assert lines[2] == "messages: 3 delivered, 3 lost (below_threshold 2, half_duplex 1)"
    assert lines[3] == "metrics at tick 9: alive 9, connectivity.largest_fraction 0.5"


def test_the_summary_names_a_host_of_thousands_of_dead_agents_as_one_span():
    from shoal.launch.summary import RunTally

    tally = RunTally()
    tally.deaths.extend(range(1, 2501))
    lines = tally.lines(killed={7: "fault at 1 s"}, router=False)
    assert lines[0] == "deaths 2500: 7 (fault at 1 s), 1-6 (process ended), 8-2500 (process ended)"
