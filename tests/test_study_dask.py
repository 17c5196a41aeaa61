"""A study on a Dask distributed cluster: two worker processes on loopback (LocalCluster)."""

from __future__ import annotations

import pytest

from shoal.analyzer import load_study
from shoal.analyzer.study.design import Design, grid_axis
from shoal.analyzer.study.sweep import SweepOptions, sweep

pytestmark = pytest.mark.integration


def test_a_study_runs_on_two_dask_workers(tmp_path):
    distributed = pytest.importorskip("distributed")
    design = Design("explorer_supporters", axes=(
        grid_axis("agents.supporter.params.range", [8.0, 12.0]),), repeats=1, seed=3,
        fixed={"simulation.duration": 1.0})
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        runs, ticks = sweep(design, tmp_path / "dask", SweepOptions(
            engine="inprocess", dask=cluster.scheduler_address, quiet=True, plots=False))
    assert runs.num_rows == 2
    assert runs.column("status").to_pylist() == ["ok", "ok"]
    assert runs.column("ticks").to_pylist() == [100, 100]
    assert sorted(runs.column("seed").to_pylist()) == sorted(r.seed for r in design.runs())
    assert ticks.num_rows > 0
    again, _ = load_study(tmp_path / "dask")
    assert again.column("run").to_pylist() == runs.column("run").to_pylist()
