"""Bus and in-process engines: one lockstep run, one seed, the same states and metrics.

The bus run is a real ``shoal run`` (world, router, analyzer, 11 agent processes on loopback);
the in-process run drives the same world step, sensors, behaviours and analyzer metrics with no
bus. What may differ is documented in docs/studies.md: the wall-clock ``cycle.*`` metrics,
``entropy.*`` at the few ticks where an agent's ``eval`` report and the world's state reach the
bus analyzer in the other order, and ``alive.tokens`` (liveliness tokens, heard on a channel of
their own, a little before or after the states around the start and the stop).
"""

from __future__ import annotations

import hashlib

import pytest

from shoal.analyzer.runlog import load_run
from shoal.analyzer.study import paths
from shoal.analyzer.study.engines import Task, execute
from shoal.analyzer.study.store import scenario_toml
from shoal.scenarios import load

pytestmark = pytest.mark.integration
TIMING = ("cycle.", "entropy.", "alive.tokens")


def run(engine: str, folder, toml: bytes) -> dict:
    outcome = execute(Task(key="k", engine=engine, toml=toml, label="equality",
                           run_dir=str(folder), initial=1.0, sim=f"eq-{engine}-{folder.name}"))
    assert outcome["result"]["status"] == "ok", outcome["result"]
    return outcome


def digest(table) -> str:
    h = hashlib.sha256()  # column by column over the whole table: batch sizes do not matter
    for column in table.combine_chunks().columns:
        h.update(column.to_numpy().tobytes())
    return h.hexdigest()


def test_bus_and_inprocess_give_the_same_states_and_metrics(tmp_path):
    base = load("explorer_supporters")
    doc = paths.apply(base.raw, {"simulation.duration": 3.0, "simulation.seed": 11,
                                 "clock.join_timeout": 120.0})
    toml = scenario_toml(doc, base.base_dir)
    bus = run("bus", tmp_path / "bus", toml)
    local = run("inprocess", tmp_path / "inprocess", toml)
    state_bus, metrics_bus = load_run(tmp_path / "bus")
    state_local, metrics_local = load_run(tmp_path / "inprocess")
    assert state_bus.num_rows == state_local.num_rows == 301 * 11
    assert digest(state_bus) == digest(state_local)  # every body, every tick, bit for bit
    assert bus["result"]["ticks"] == local["result"]["ticks"] == 300
    exact = [c for c in metrics_local.column_names[2:] if not c.startswith(TIMING)]
    assert "range_ratio.closest" in exact and "spatial_entropy" in exact
    for name in exact:
        assert metrics_bus.column(name).to_pylist() == metrics_local.column(name).to_pylist(), \
            name
    for name in exact:
        for stat in ("final", "mean", "std", "min", "max"):
            key = f"{name}:{stat}"
            assert bus["result"]["summary"][key] == local["result"]["summary"][key], key


def test_a_failing_run_is_a_result_with_its_error(tmp_path):
    base = load("explorer_supporters")
    doc = paths.apply(base.raw, {"simulation.duration": 0.5,
                                 "agents.supporter.behaviour": "shoal.agents.nosuch:Thing"})
    outcome = execute(Task(key="k", engine="inprocess", toml=scenario_toml(doc, base.base_dir),
                           label="broken", run_dir=str(tmp_path / "r"), initial=0.0, sim="x"))
    result = outcome["result"]
    assert result["status"] == "failed" and outcome["ticks"] is None
    assert "nosuch" in result["error"] and "nosuch" in result["stderr_tail"]
