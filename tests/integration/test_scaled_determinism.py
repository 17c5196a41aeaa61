"""Lockstep determinism at a few hundred agents: ``shoal run --agents 200`` twice, one state stream.

The default scenario grown by the generator (``--agents``, :mod:`shoal.scenarios.scale`) to 200
agents in two Python host processes (``--per-process 100``) runs twice under one seed; the
analyzer's run logs of both hold every agent at every tick and hash the same, column by column
(the two runs go side by side). The grown scenario file the launcher wrote into each run
folder is the same file too.

The default scenario's terrain is taken at 33 vertices a side instead of 129 (4 m spacing
instead of 1 m): grown, it has 257 a side instead of the cap's 1025, and building the world's
collision mesh (FCL's BVH over two million triangles) no longer takes most of each run. The
states do not depend on it being fine: the swarm, its hosts and the generator are the same.
"""

from __future__ import annotations

import hashlib

import pytest
from launcher_support import LauncherProcess

from shoal.analyzer.runlog import load_run
from shoal.scenarios import default_path

pytestmark = pytest.mark.integration

AGENTS = 200
TICKS = 30
EDITS = {"resolution = 129": "resolution = 33", "lockstep_timeout = 1.0": "lockstep_timeout = 10.0"}


def coarse_default(tmp_path):
    """The default scenario with the coarser terrain, and a lockstep timeout of 10 s instead
    of 1 s (two runs go side by side on a possibly loaded machine: one starved agent would
    end the determinism a timeout-free run shows; see the module text)."""
    text = default_path().read_text()
    for old, new in EDITS.items():
        assert old in text, f"the default scenario's {old!r} moved: update EDITS"
        text = text.replace(old, new)
    path = tmp_path / "explorer_supporters.toml"
    path.write_text(text)
    return path


def digest(table) -> str:
    h = hashlib.sha256()
    for name in table.column_names:
        h.update(name.encode())
        h.update(table.column(name).combine_chunks().to_numpy(zero_copy_only=False).tobytes())
    return h.hexdigest()


def start_scaled(scenario, tmp_path, name: str) -> LauncherProcess:
    """One run of the grown swarm (the launcher picks its port: two runs never race for one)."""
    return LauncherProcess([str(scenario), "--agents", str(AGENTS), "--per-process", "100",
                            "--ticks", str(TICKS), "--seed", "11", "--no-router", "--quiet",
                            "--run-dir", str(tmp_path / name)], tmp_path / f"state-{name}")


def finish_scaled(run: LauncherProcess, run_dir):
    """The run's states and the grown scenario file it wrote, once it ended cleanly."""
    code = run.wait(600)  # minutes when the machine is loaded
    assert code == 0, "\n".join(run.lines) + run.stderr
    assert f"{AGENTS} agents in 3 processes" in run.lines[0]
    state, _ = load_run(run_dir)
    return state, (run_dir / f"scenario-{AGENTS}.toml").read_text()


def test_a_grown_swarm_runs_the_same_twice(tmp_path):
    # side by side: their own processes, ports and folders, each run's timing disturbed by the
    # other's (lockstep makes the states independent of it)
    scenario = coarse_default(tmp_path)
    runs = {name: start_scaled(scenario, tmp_path, name) for name in ("first", "second")}
    try:
        (first, first_file), (second, second_file) = [
            finish_scaled(run, tmp_path / name) for name, run in runs.items()]
    finally:
        for run in runs.values():
            if run.proc.poll() is None:  # the other one failed
                run.proc.kill()
                run.proc.wait()
    assert first_file == second_file and "resolution = 257" in first_file
    assert first.num_rows == second.num_rows == (TICKS + 1) * AGENTS
    assert sorted(set(first.column("id").to_pylist())) == list(range(AGENTS))
    assert digest(first) == digest(second)
