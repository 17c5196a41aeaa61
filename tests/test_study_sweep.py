"""``shoal sweep`` acceptance: a small in-process study, its table, rerun, SIGKILL and resume.

2 ranges x 2 behaviours x 2 repeats of short runs (real processes: the sweep is a subprocess,
its workers real pool processes; the kill is a real SIGKILL).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shoal.analyzer import load_study
from shoal.analyzer.study.design import Design, grid_axis

pytestmark = pytest.mark.integration

RANGES = [8.0, 12.0]
GRID = ["--grid", "agents.supporter.params.range=8.0,12.0",
        "--grid", "agents.supporter.params.variant=basic,sphere"]
FIXED = ["--set", "simulation.duration=8", "--set", "metrics.range_ratio.after=4"]
VOLATILE = ("wall_s", "setup_s", "cycle.")  # wall-clock figures: not part of a run's outcome


def sweep(out: Path, *extra: str, check: bool = True, env=None) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "shoal.cli", "sweep", "explorer_supporters", *GRID, *FIXED,
            "--repeats", "2", "--seed", "5", "--engine", "inprocess", "--jobs", "2",
            "--out", str(out), "--quiet", *extra]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600, env=env)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def stable(table) -> list[dict]:
    keep = [c for c in table.column_names if not c.startswith(VOLATILE)]
    rows = table.select(keep).to_pylist()
    return sorted(rows, key=lambda r: r["index"])


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "small"
    sweep(out)
    return out


def test_table_has_a_row_per_run_with_its_seed(study):
    runs, ticks = load_study(study)
    assert runs.num_rows == 8
    design = Design("explorer_supporters", axes=(
        grid_axis("agents.supporter.params.range", RANGES),
        grid_axis("agents.supporter.params.variant", ["basic", "sphere"])), repeats=2, seed=5,
        fixed={"simulation.duration": 8, "metrics.range_ratio.after": 4})
    expected = {r.key: r for r in design.runs()}
    for row in runs.to_pylist():
        run = expected[row["run"]]
        assert row["seed"] == run.seed and row["repeat"] == run.repeat
        assert row["agents.supporter.params.range"] == run.combination[
            "agents.supporter.params.range"]
        assert row["status"] == "ok" and row["ticks"] == 800
        for stat in ("final", "mean", "std", "min", "max"):
            assert f"range_ratio.mean:{stat}" in runs.column_names
    assert len(set(runs.column("seed").to_pylist())) == 8
    assert set(ticks.column("run").to_pylist()) == set(expected)
    assert (study / "results.csv").read_text().count("\n") == 9
    assert (study / "range_ratio.closest.png").stat().st_size > 0


def test_the_closest_supporter_keeps_its_range(study):
    runs, _ = load_study(study)
    closest = runs.column("range_ratio.closest:mean").to_pylist()
    team = runs.column("range_ratio.mean:mean").to_pylist()
    mean = sum(closest) / len(closest)
    assert 0.75 < mean < 1.25, closest
    assert all(c <= t + 1e-9 for c, t in zip(closest, team, strict=True))


def test_rerun_skips_every_finished_run(study):
    def run_files():  # every file a run writes, with its mtime: a run that ran again shows
        return {p: p.stat().st_mtime_ns for p in study.glob("runs/**/*") if p.is_file()}

    before = run_files()
    assert any(p.name == "result.json" for p in before)
    sweep(study)
    assert run_files() == before


def test_sigkill_mid_way_then_resume_gives_the_unbroken_table(study, tmp_path):
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "shoal.cli", "sweep", "explorer_supporters", *GRID, *FIXED,
            "--repeats", "2", "--seed", "5", "--engine", "inprocess", "--jobs", "2",
            "--out", str(out), "--quiet"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(out.glob("runs/*/result.json"))) < 2:
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = {p: p.read_bytes() for p in out.glob("runs/*/result.json")}
    assert 2 <= len(kept) < 8
    from shoal.analyzer.study.plots import plot
    from shoal.analyzer.study.results import refresh

    partial, _ = refresh(out)  # a stopped study can be collated and plotted as it is
    assert partial.num_rows == len(kept)
    assert plot(partial, "agents.supporter.params.range", "range_ratio.closest", None,
                tmp_path / "partial.png").stat().st_size > 0
    time.sleep(1.0)  # the pool's workers die with it (parent-death signal)
    sweep(out)
    assert {p: p.read_bytes() for p in kept} == kept  # finished runs were not run again
    unbroken, _ = load_study(study)
    resumed, _ = load_study(out)
    assert stable(resumed) == stable(unbroken)
    meta = json.loads((out / "study.json").read_text())
    assert meta["seed"] == 5


def test_a_list_valued_axis_is_json_in_the_csv_and_a_list_in_parquet(tmp_path):
    """A grid over a kind's sensors: the CSV writer takes scalars only (it raised at the end of
    the study, after every run had finished)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from shoal.analyzer.study.results import write_tables

    runs = pa.table({"run": ["a", "b"], "kinds.k.sensors": [["pressure", "dvl"], ["pressure"]],
                     "x.final": [1.0, 2.0]})
    write_tables(tmp_path, runs, pa.table({"tick": [0]}))
    assert pq.read_table(tmp_path / "results.parquet").column("kinds.k.sensors").to_pylist() \
        == [["pressure", "dvl"], ["pressure"]]
    text = (tmp_path / "results.csv").read_text()
    assert '"[""pressure"", ""dvl""]"' in text


def test_tables_and_plots_group_by_a_list_valued_axis(tmp_path):
    import pyarrow as pa

    from shoal.analyzer.study.plots import _series
    from shoal.analyzer.study.report import markdown_table

    runs = pa.table({"status": ["ok"] * 3, "run": ["a", "b", "c"],
                     "k.sensors": [["dvl"], ["dvl"], []], "x:min": [1.0, 3.0, 5.0]})
    table = markdown_table(runs, ["k.sensors"], [("closest", "x:min")])
    assert '| ["dvl"] | 2 | 2.00 ± 1.00 |' in table and "| [] | 1 | 5.00 |" in table
    assert _series(runs, "k.sensors", "x:min", None)[None][0][0] in ('["dvl"]', "[]")
