"""A study survives its failed runs, and refuses a bad study before any run starts.

Real pool workers (spawned processes) run the in-process engine; the failing behaviour is a
real class that raises in the middle of its runs (tests/failing_behaviour.py).
"""

from __future__ import annotations

import pytest

from shoal.analyzer.study.design import Design, grid_axis
from shoal.analyzer.study.sweep import SweepOptions, sweep

pytestmark = pytest.mark.integration

GOOD, BAD = "shoal.agents.supporter:Supporter", "failing_behaviour:FailsAfterAMoment"


def test_a_failing_run_is_recorded_and_the_study_goes_on(tmp_path):
    design = Design("explorer_supporters",
                    axes=(grid_axis("agents.supporter.behaviour", [GOOD, BAD]),
                          grid_axis("agents.supporter.params.range", [8.0, 12.0])),
                    fixed={"simulation.duration": 1.0, "metrics.range_ratio.after": 0.5},
                    repeats=1, seed=3)
    runs, _ = sweep(design, tmp_path / "study",
                    SweepOptions(engine="inprocess", jobs=2, quiet=True, plots=False))
    rows = sorted(runs.to_pylist(), key=lambda r: r["index"])
    assert len(rows) == 4  # every run has its row, the failed ones too
    for row in rows:
        if row["agents.supporter.behaviour"] == GOOD:
            assert row["status"] == "ok" and row["error"] is None
            assert row["ticks"] == 100 and row["range_ratio.closest:mean"] is not None
        else:
            assert row["status"] == "failed"
            assert "RuntimeError: boom at t = 0.20 s" in row["error"]
            assert "failing_behaviour.py" in row["stderr_tail"]  # the traceback's tail
            assert "boom" in row["stderr_tail"]
            assert row["range_ratio.closest:mean"] is None
    # the CSV beside the Parquet table has the same rows
    csv = (tmp_path / "study" / "results.csv").read_text()
    assert csv.count("failed") >= 2 and csv.count("boom") >= 2


def test_the_command_reports_the_failures_and_exits_1(tmp_path, capsys):
    from shoal.cli import main

    code = main(["sweep", "explorer_supporters", "--grid", f"agents.supporter.behaviour={BAD}",
                 "--set", "simulation.duration=0.5", "--engine", "inprocess",
                 "--out", str(tmp_path / "s"), "--quiet", "--no-plots"])
    assert code == 1
    assert "1 runs, 1 failed" in capsys.readouterr().err


@pytest.mark.parametrize("fitness, words", [
    ('mean("range_ratio.nope")', "unknown metric 'range_ratio.nope'; did you mean"),
    ('final("nosuch") + 1', "unknown metric 'nosuch'"),
    ('mean("range_ratio.mean") + open("x")', "is not allowed"),
])
def test_a_bad_fitness_stops_evolve_before_any_run(tmp_path, capsys, fitness, words):
    from shoal.cli import main

    out = tmp_path / "evolve"
    code = main(["evolve", "explorer_supporters", "--params",
                 "agents.supporter.params.range=3:60", f"--fitness={fitness}",
                 "--set", "simulation.duration=0.5", "--out", str(out), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("shoal evolve: ") and words in err
    assert not out.exists()  # nothing ran, nothing was written


@pytest.mark.parametrize("argv, words", [
    (["--set", "simulation.duraton=5"], "simulation.duraton"),
    (["--set", "simulation.duration=-1"], "simulation.duration"),
    (["--grid", "faults[0].kill_fraction=0.5,1.5"], "kill_fraction"),
    (["--grid", "channel.acoustic.source_level_db=110,loud"], "source_level_db"),
])
def test_a_bad_set_or_grid_value_stops_the_sweep_before_any_run(tmp_path, capsys, argv, words):
    from shoal.cli import main

    out = tmp_path / "study"
    code = main(["sweep", "relay", *argv, "--out", str(out), "--engine", "inprocess",
                 "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("shoal sweep: ") and words in err, err
    assert not out.exists()


@pytest.mark.parametrize("sweep_table, words", [
    ("jobs = 0", "[sweep] jobs: expected an integer >= 1, got 0"),
    ('jobs = "two"', "[sweep] jobs: expected an integer >= 1, got 'two'"),
    ("timeout = -3", "[sweep] timeout: expected seconds > 0, got -3"),
])
def test_bad_run_options_in_a_study_file_stop_the_sweep_before_any_run(tmp_path, capsys,
                                                                        sweep_table, words):
    from shoal.cli import main

    study = tmp_path / "study.toml"
    study.write_text(f'[sweep]\nscenario = "explorer_supporters"\n{sweep_table}\n'
                     '[sweep.grid]\n"simulation.seed" = [1, 2]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shoal sweep: ") and words in err, err
    assert not out.exists()


@pytest.mark.parametrize("argv", [
    ["sweep", "explorer_supporters", "--grid", "simulation.seed=1,2", "--jobs", "0"],
    ["sweep", "explorer_supporters", "--grid", "simulation.seed=1,2", "--timeout", "-1"],
    ["evolve", "explorer_supporters", "--params", "agents.supporter.params.range=3:6",
     "--fitness=-1", "--population", "0"],
    ["table", "studies/none", "--by", "behaviour", "--y", "alive", "--digits", "-1"],
])
def test_bad_numbers_on_the_study_command_lines_exit_2_at_once(tmp_path, capsys, argv):
    from shoal.cli import main

    with pytest.raises(SystemExit) as exc:
        main([*argv, "--out", str(tmp_path / "out")] if argv[0] != "table" else argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {argv[-2]}: expected " in err and argv[-1] in err, err
    assert not (tmp_path / "out").exists()
