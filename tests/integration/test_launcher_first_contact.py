"""A new user's first runs, with real processes: cold caches, bad input, parallel runs, odd folders.

Each test starts ``shoal run`` as a real process with its own run-state registry
(``XDG_RUNTIME_DIR``) and run folders under ``tmp_path``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from launcher_support import REPO, LauncherProcess, env_for, free_port, small_scenario

pytestmark = pytest.mark.integration

DEFAULT_AGENTS = 11


def world_line(lines: list[str]) -> str:
    return next(line for line in lines if "stopped at tick" in line)


def acts_accepted(line: str) -> int:
    return int(re.search(r"(\d+) acts accepted", line).group(1))


def join_ticks(folder: Path) -> dict[int, int]:
    from shoal.analyzer.runlog import load_events

    events = load_events(folder).to_pylist()
    return {e["id"]: e["tick"] for e in events if e["type"] == "join"}


def test_cold_numba_cache_every_agent_acts_from_the_first_tick_to_the_last(tmp_path):
    env = dict(env_for(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    run = LauncherProcess(["--ticks", "300"], tmp_path, env=env)
    code = run.wait(900)
    out = "\n".join(run.lines)
    assert code == 0, out + run.stderr
    assert any(Path(tmp_path, "numba-cache").rglob("*.nbi"))  # it really compiled afresh
    assert "starting:" in out  # the warm-up showed as progress
    stopped = world_line(run.lines)
    assert "stopped at tick 300 after 300 cycles" in stopped
    assert "0 lockstep timeouts" in stopped  # every live agent acted in every cycle
    assert acts_accepted(stopped) >= 300 * DEFAULT_AGENTS, stopped
    assert "deaths 0" in out and "alive 11/11" in out
    folder = next((tmp_path / "runs").iterdir())
    assert join_ticks(folder) == {i: 0 for i in range(DEFAULT_AGENTS)}  # all there at tick 0


def test_two_runs_of_the_default_scenario_one_second_apart_both_finish_apart(tmp_path):
    first = LauncherProcess(["--ticks", "300"], tmp_path)
    time.sleep(1.0)
    second = LauncherProcess(["--ticks", "300"], tmp_path)
    codes = [first.wait(600), second.wait(600)]
    outs = ["\n".join(r.lines) for r in (first, second)]
    assert codes == [0, 0], outs + [first.stderr, second.stderr]
    folders = [re.search(r"run folder (\S+)", out).group(1) for out in outs]
    assert folders[0] != folders[1]
    for run, out, other in ((first, outs[0], folders[1]), (second, outs[1], folders[0])):
        # neither's summary mentions the other's run (a whole path: two runs started in the
        # same second are <stamp> and <stamp>-2, and the first is a prefix of the second)
        assert not re.search(re.escape(other) + r"(?![\w-])", out), (other, out)
        stopped = world_line(run.lines)
        assert "stopped at tick 300 after 300 cycles" in stopped and "0 lockstep timeouts" in \
            stopped
        # its world took acts from its own 11 agents only (another run's would add up)
        assert 300 * DEFAULT_AGENTS <= acts_accepted(stopped) <= 301 * DEFAULT_AGENTS, stopped
        assert "join: slot" not in run.stderr
    for folder in folders:
        assert join_ticks(Path(folder)) == {i: 0 for i in range(DEFAULT_AGENTS)}


def test_a_folder_holding_shoal_and_a_behaviour_in_the_working_directory(tmp_path):
    work = tmp_path / "work"
    (work / "shoal").mkdir(parents=True)  # e.g. the parent of a clone named shoal
    (work / "drifter.py").write_text(
        "from shoal.agents.behaviour import Action, Behaviour\n\n\n"
        "class Drifter(Behaviour):\n    accepts = ('range', 'tolerance')\n\n"
        "    def act(self, reading):\n        return Action()\n")
    path = small_scenario(tmp_path / "drift.toml", "ldrift", supporters=2,
                          supporter="drifter:Drifter")
    run = LauncherProcess([str(path), "--ticks", "100", "--no-analyzer"], tmp_path, cwd=work)
    code = run.wait(300)
    assert code == 0, "\n".join(run.lines) + run.stderr
    assert "stopped at tick 100" in world_line(run.lines)


def test_a_component_dying_in_start_up_fails_the_run_at_once_naming_it(tmp_path):
    (tmp_path / "broken.py").write_text(
        "from shoal.agents.behaviour import Behaviour\n\n\n"
        "class Broken(Behaviour):\n    accepts = ('range', 'tolerance')\n\n"
        "    def setup(self, info):\n        raise RuntimeError('broken on purpose')\n")
    path = small_scenario(tmp_path / "broken.toml", "lbroken", supporters=1,
                          supporter="broken:Broken")  # found beside the scenario
    run = LauncherProcess([str(path), "--no-analyzer"], tmp_path)
    code = run.wait(300)
    assert code == 1
    assert "agent-1 exited during start-up" in run.stderr, run.stderr
    assert "broken on purpose" in run.stderr  # the last lines of its stderr
    assert not any("tick" in line and "/6000" in line for line in run.lines)  # never ticked


@pytest.mark.parametrize("args, expected", [
    (["--seed", "-1"], "argument --seed: expected an integer in 0.."),
    (["--ticks", "-5"], "argument --ticks: expected an integer >= 1, got -5"),
    (["--ticks", "0"], "argument --ticks: expected an integer >= 1, got 0"),
    (["--per-process", "0"], "argument --per-process: expected an integer >= 1"),
    (["--grpc-port", "70000"], "argument --grpc-port: expected an integer in 1..65535"),
])
def test_bad_numbers_on_the_command_line_exit_2_at_once(tmp_path, args, expected):
    out = subprocess.run([sys.executable, "-m", "shoal.cli", "run", *args], cwd=tmp_path,
                         env=env_for(tmp_path), capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert expected in out.stderr, out.stderr
    assert not (tmp_path / "runs").exists()  # nothing was started


def test_rerun_without_a_display_says_so_before_the_run(tmp_path):
    env = {k: v for k, v in env_for(tmp_path).items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-m", "shoal.cli", "run", "--rerun"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "needs a display" in out.stderr and "--web" in out.stderr and "--save" in \
        out.stderr
    assert not (tmp_path / "runs").exists()


def test_bad_scenarios_exit_2_before_any_process_starts(tmp_path):
    path = small_scenario(tmp_path / "typo.toml", "ltypo", supporters=1,
                          extra="").read_text().replace("range = 8.0", "rnage = 8.0")
    (tmp_path / "typo.toml").write_text(path)
    out = subprocess.run([sys.executable, "-m", "shoal.cli", "run", str(tmp_path / "typo.toml")],
                         cwd=tmp_path, env=env_for(tmp_path), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2
    assert "typo.toml: agents[1].params.rnage" in out.stderr
    assert "did you mean 'range'?" in out.stderr
    assert not (tmp_path / "runs").exists()
    assert os.environ.get("SHOAL_SIM") != "ltypo"


def test_a_world_started_to_wait_for_go_ticks_only_after_ctl_start(tmp_path):
    path = small_scenario(tmp_path / "go.toml", "lgo", supporters=1)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = env_for(tmp_path)
    world = subprocess.Popen(
        [sys.executable, "-m", "shoal.cli", "world", str(path), "--wait-go", "--ticks", "50",
         "--join-timeout", "0.5", "--listen", endpoint], env=env, cwd=REPO,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def ctl(cmd):
        return subprocess.run([sys.executable, "-m", "shoal.cli", "ctl", cmd, "--sim", "lgo",
                               "--connect", endpoint], env=env, cwd=REPO, capture_output=True,
                              text=True, timeout=60)

    try:
        deadline = time.monotonic() + 120
        status = ctl("status")
        while status.returncode != 0 and time.monotonic() < deadline:
            status = ctl("status")
        assert status.returncode == 0, status.stderr
        time.sleep(1.0)  # longer than its join timeout: a world without --wait-go would tick
        status = ctl("status")
        assert "started: False" in status.stdout and "   tick: 0" in status.stdout
        assert ctl("start").returncode == 0
        out, _ = world.communicate(timeout=120)
    finally:
        if world.poll() is None:
            world.kill()
            world.wait()
    assert world.returncode == 0
    assert "listening on " + endpoint in out
    assert "stopped at tick 50" in out
