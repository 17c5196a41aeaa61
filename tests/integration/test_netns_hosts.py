"""Across machines with no broker: world, router + analyzer, and agents on four hosts.

Each host is a network namespace on a private bridge (tests/integration/netns_lab.py); the
processes are the real ``shoal`` roles, found through explicit endpoints with multicast
scouting off, by multicast scouting alone (which stays inside the namespaces), or through a
``shoal hub`` (a Zenoh router) whose clients they all are. The lockstep
run must complete and give the same states, every body at every tick bit for bit, as the same
seed on one host (the in-process engine, whose states equal a loopback bus run's:
tests/test_study_engines.py).
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import time

import pytest
from launcher_support import small_scenario
from netns_lab import Lab, permitted

from shoal.analyzer.runlog import load_run
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.scenarios import load

pytestmark = pytest.mark.integration
WHY_NOT = permitted()
SECONDS = 3.0  # 300 ticks
CHANNEL = '[channel]\nmodel = "acoustic"\n'


def digest(table) -> str:
    h = hashlib.sha256()
    for column in table.combine_chunks().columns:
        h.update(column.to_numpy().tobytes())
    return h.hexdigest()


def shoal(*args: str) -> list[str]:
    return [sys.executable, "-m", "shoal.cli", *args]


def wait(proc, timeout: float, what: str, log) -> int:
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired as late:
        raise AssertionError(f"{what} did not finish within {timeout} s:\n"
                             f"{log.read_text()}") from late


def run_on_four_hosts(tmp_path, scenario, sim: str, how: str) -> None:
    with Lab(4) as lab:
        world_ep = f"tcp/{lab.address(0)}:7447"
        if how == "endpoints":
            net_world = ["--listen", world_ep]
            net = ["--connect", world_ep]
        elif how == "hub":  # a Zenoh router on host 0; every role its client
            hub = lab.start(0, shoal("hub", "--listen", world_ep), tmp_path / "hub.log")
            up_by = time.monotonic() + 60  # a client that finds no hub ends at once
            while "hub listening on" not in (tmp_path / "hub.log").read_text():
                assert hub.poll() is None and time.monotonic() < up_by, \
                    (tmp_path / "hub.log").read_text()
                time.sleep(0.1)
            net_world = net = ["--zenoh-mode", "client", "--connect", world_ep]
        else:
            net_world = net = ["--discover"]
        logs = {name: tmp_path / f"{name}.log" for name in
                ("world", "router", "analyzer", "explorer", "supporter1", "supporters", "ctl")}
        world = lab.start(0, shoal("world", str(scenario), "--sim", sim, "--wait-go",
                                   *net_world), logs["world"])
        lab.start(1, shoal("router", str(scenario), "--sim", sim, *net), logs["router"])
        analyzer = lab.start(1, shoal("analyzer", str(scenario), "--sim", sim, "--run-dir",
                                      str(tmp_path / "run"), *net), logs["analyzer"])
        lab.start(2, shoal("agent", "explorer", "--id", "0", "--sim", sim, *net),
                  logs["explorer"])
        lab.start(2, shoal("agent", "supporter", "--id", "1", "--sim", sim, *net),
                  logs["supporter1"])
        lab.start(3, shoal("agent", "supporter", "--id", "2", "--count", "2", "--sim", sim,
                           *net), logs["supporters"])
        deadline = time.monotonic() + 180
        # the analyzer logs from tick 0 only if it subscribed before the clock starts
        while "ready" not in logs["analyzer"].read_text():
            assert time.monotonic() < deadline, logs["analyzer"].read_text()
            time.sleep(0.2)
        while True:  # start the clock once every agent has joined (ctl answers with status)
            ctl = lab.start(3, shoal("ctl", "--sim", sim, "--timeout", "5", *net, "start"),
                            logs["ctl"])
            if wait(ctl, 60, "shoal ctl start", logs["ctl"]) == 0:
                break
            assert time.monotonic() < deadline, logs["ctl"].read_text()
            time.sleep(2)
        assert wait(world, 240, "the world", logs["world"]) == 0, logs["world"].read_text()
        assert wait(analyzer, 60, "the analyzer", logs["analyzer"]) == 0, \
            logs["analyzer"].read_text()
        if how == "hub":
            assert hub.poll() is None  # it serves until stopped
            hub.terminate()
            assert wait(hub, 10, "the hub", tmp_path / "hub.log") == 0
            assert "hub listening on" in (tmp_path / "hub.log").read_text()
        assert lab.namespaces_left()
    assert not lab.namespaces_left()


@pytest.mark.skipif(WHY_NOT is not None, reason=f"network namespaces: {WHY_NOT}")
@pytest.mark.parametrize("how", ["endpoints", "multicast", "hub"])
def test_a_lockstep_run_across_four_hosts_equals_one_host(tmp_path, how):
    sim = f"hosts-{how}"
    scenario = small_scenario(tmp_path / "hosts.toml", sim, duration=SECONDS, extra=CHANNEL)
    run_on_four_hosts(tmp_path, scenario, sim, how)
    state_hosts, _ = load_run(tmp_path / "run")
    InProcessRun(load(scenario), tmp_path / "local").run()
    state_local, _ = load_run(tmp_path / "local")
    assert state_hosts.num_rows == state_local.num_rows == (int(SECONDS / 0.01) + 1) * 4
    assert digest(state_hosts) == digest(state_local)


def test_the_hub_refuses_another_mode_and_says_why():
    import subprocess as sp

    done = sp.run(shoal("hub", "--zenoh-mode", "peer"), capture_output=True, text=True,
                  timeout=60)
    assert done.returncode == 2 and "the hub is a Zenoh router" in done.stderr
