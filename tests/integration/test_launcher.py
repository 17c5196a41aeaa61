"""``shoal run`` and ``shoal kill`` with real processes and real signals.

Each test launches a small scenario (1 Explorer + 3 Supporters on a 33 x 33 terrain, no router)
with its own sim name, its own loopback port and its own run directory.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time

import pytest
from launcher_support import (
    REPO,
    EventWatcher,
    LauncherProcess,
    env_for,
    free_port,
    pid_alive,
    small_scenario,
)

pytestmark = pytest.mark.integration


def launch(tmp_path, sim, *extra_args, **scenario):
    path = small_scenario(tmp_path / f"{sim}.toml", sim, **scenario)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    if "--save" not in extra_args:
        extra_args = ("--no-analyzer", *extra_args)
    run = LauncherProcess([str(path), "--listen", endpoint, *extra_args], tmp_path)
    return run, endpoint


@pytest.fixture
def left_going():
    """Register a 600 s run: if the test fails before ending it, it is interrupted (SIGINT:
    the launcher stops its children) instead of loading the rest of the suite for 10 min."""
    runs: list[LauncherProcess] = []
    yield runs.append
    for run in runs:
        if run.proc.poll() is None:
            run.interrupt()
            with contextlib.suppress(subprocess.TimeoutExpired):  # wait() kills it then
                run.wait(60)


def all_pids(state: dict) -> set[int]:
    return {state["world"], *state["agents"].values()}


def test_run_finishes_with_progress_and_exit_zero(tmp_path):
    run, _ = launch(tmp_path, "lrun", "--ticks", "300")
    code = run.wait(120)
    out = "\n".join(run.lines)
    assert code == 0, out + run.stderr
    assert "4 agents in 4 processes" in out
    assert "finished: tick 300/300" in out  # the finish line
    assert "alive 4/4" in next(line for line in out.splitlines() if "finished:" in line)
    assert "stopped at tick 300" in out  # the world's own summary
    assert not list((tmp_path / "shoal-runs").glob("*.json"))  # the run-state is gone
    folder = next((tmp_path / "runs").iterdir())
    assert f"run folder {folder}" in out
    assert (folder / "logs" / "world.out").is_file()


def test_sigint_stops_everything_with_no_orphans(tmp_path, left_going):
    run, _ = launch(tmp_path, "lint", duration=600.0)
    left_going(run)
    state = run.wait_run_state("lint")
    run.wait_for_line("alive 4/4", 90)
    pids = all_pids(state)
    assert all(pid_alive(p) for p in pids)
    run.interrupt()
    code = run.wait(60)
    assert code == 130, run.stderr
    assert not [p for p in pids if pid_alive(p)]
    out = "\n".join(run.lines)
    assert "interrupted: tick" in out and "finished" not in out


def test_shoal_kill_kills_one_agent_and_the_world_marks_it_dead(tmp_path):
    run, endpoint = launch(tmp_path, "lkill", duration=600.0)
    watcher = EventWatcher("lkill", endpoint)
    try:
        state = run.wait_run_state("lkill")
        run.wait_for_line("alive 4/4", 90)
        killed = subprocess.run(
            [sys.executable, "-m", "shoal.cli", "kill", "2", "--sim", "lkill"],
            env=env_for(tmp_path), cwd=REPO, capture_output=True, text=True, timeout=30)
        assert killed.returncode == 0, killed.stderr
        assert f"process {state['agents']['2']}" in killed.stdout
        death = watcher.wait_for(lambda e: e.get("type") == "death" and e.get("id") == 2, 30)
        assert death["reason"] == "token"
        run.wait_for_line("alive 3/4", 30)
        assert not pid_alive(state["agents"]["2"])
        assert pid_alive(state["agents"]["1"])
        stop = subprocess.run(  # no --sim: the only live run, as shoal kill picks it
            [sys.executable, "-m", "shoal.cli", "ctl", "stop"],
            env=env_for(tmp_path), cwd=REPO, capture_output=True, text=True, timeout=30)
        assert stop.returncode == 0, stop.stderr
        assert "sim: lkill" in stop.stdout
        assert run.wait(60) == 0, run.stderr
    finally:
        watcher.close()
        if run.proc.poll() is None:
            run.interrupt()
            run.wait(60)
    assert "agent-2 failed" not in run.stderr  # a deliberate kill is not a failure
    out = "\n".join(run.lines)
    assert "stopped early (shoal ctl stop" in out
    assert "agent-2 was killed by SIGKILL from outside the launcher" in out
    assert "deaths 1: 2 (killed by SIGKILL from outside the launcher)" in out


def test_scenario_faults_kill_agents_at_their_time(tmp_path):
    faults = "\n[[faults]]\nat = 1.0\nkill = [2, 3]\n"
    run, endpoint = launch(tmp_path, "lfault", "--ticks", "400", extra=faults)
    watcher = EventWatcher("lfault", endpoint)
    try:
        code = run.wait(120)
        time.sleep(0.2)
    finally:
        watcher.close()
    out = "\n".join(run.lines)
    assert code == 0, out + run.stderr
    assert "fault at 1 s: killed 2, 3" in out
    deaths = {e["id"]: e for e in watcher.events if e.get("type") == "death"}
    assert set(deaths) == {2, 3}
    assert "fault at 1 s: killed 2, 3 (clock tick 100, t 1.000 s)" in out
    for event in deaths.values():
        # lockstep: the world is stepped to tick 100 = 1.0 s / 10 ms, the agents are killed
        # there, and the world marks them dead before it publishes tick 100's senses
        assert event["msg_tick"] == 100, event


def test_run_records_an_rrd_through_the_analyzer(tmp_path):
    from rerun.chunk import RrdReader

    rrd = tmp_path / "run.rrd"
    run, _ = launch(tmp_path, "lrrd", "--ticks", "200", "--save", str(rrd), "--no-log")
    code = run.wait(120)
    assert code == 0, "\n".join(run.lines) + run.stderr
    assert "analyzer" in run.lines[0]
    # none of our own components sent the world a message it had to reject (the analyzer's
    # readiness probe of world/ctl once did)
    stopped = next(line for line in run.lines if "stopped at tick 200" in line)
    assert "0 rejected messages" in stopped, stopped
    chunks = list(RrdReader(str(rrd)).stream())
    assert chunks and any(not c.is_static for c in chunks)


def test_a_killed_launcher_leaves_no_orphans(tmp_path, left_going):
    run, _ = launch(tmp_path, "lorph", duration=600.0)
    left_going(run)
    state = run.wait_run_state("lorph")
    run.wait_for_line("alive 4/4", 90)
    pids = all_pids(state)
    run.proc.kill()  # SIGKILL: no clean-up code runs in the launcher
    run.wait(30)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(pid_alive(p) for p in pids):
        time.sleep(0.1)
    assert not [p for p in pids if pid_alive(p)]
