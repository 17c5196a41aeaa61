"""Across machines with no broker: world, router + analyzer, and agents on four hosts.

Each host is a network namespace on a private bridge (tests/integration/netns_lab.py); the
processes are the real ``shoal`` roles, started with the commands docs/runtime.md gives for
each layout: found through explicit endpoints with multicast scouting off, by multicast
scouting alone (which stays inside the namespaces), or through a ``shoal hub`` (a Zenoh router)
whose clients they all are. The lockstep run must complete and give the same states, every
body at every tick bit for bit, as the same seed on one host (the in-process engine, whose
states equal a loopback bus run's: tests/test_study_engines.py).

The states do not depend on the radio, so the supporters are Pingers (tests/integration/
inbox_probe.py: each broadcasts every 20 ticks, at its own offset, and records what the router
hands it), one on
host 2 and two on host 3: each frame goes from its sender's host to the router's (host 1) and
from there to the receivers' hosts. Every agent must have received what it receives in the
one-host run, frames from the other agent host among them, and the router must have decided
as many deliveries.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import inbox_probe
import pyarrow as pa
import pytest
from launcher_support import small_scenario
from netns_lab import Lab, permitted
from runtime_world_support import HERE

from shoal.analyzer.runlog import load_run
from shoal.analyzer.study.inprocess import InProcessRun
from shoal.scenarios import load

pytestmark = pytest.mark.integration
WHY_NOT = permitted()
SECONDS = 3.0  # 300 ticks
# a fast lockstep run's frames may reach the router a few ticks after their world/state across
# hosts: decided 20 ticks after their last bit, they count exactly (docs/router.md, Determinism)
CHANNEL = '[channel]\nmodel = "acoustic"\nsettle_ticks = 20\n'
PINGER = "inbox_probe:Staggered"
HOSTS_OF = {1: 2, 2: 3, 3: 3}  # the Pingers' hosts
SIM = "hosts"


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


def run_on_four_hosts(tmp_path, scenario, sim: str, how: str) -> str:
    """Run the four-host layout ``how``; the router's output."""
    probes = {"PYTHONPATH": str(HERE), "SHOAL_TEST_SENSE_LOG": str(tmp_path)}
    with Lab(4) as lab:
        world_ep = f"tcp/{lab.address(0)}:7447"
        if how == "endpoints":  # docs/runtime.md: the world listens on every interface
            net_world = ["--listen", "tcp/0.0.0.0:7447"]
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
        router = lab.start(1, shoal("router", str(scenario), "--sim", sim, *net),
                           logs["router"])
        analyzer = lab.start(1, shoal("analyzer", str(scenario), "--sim", sim, "--run-dir",
                                      str(tmp_path / "run"), *net), logs["analyzer"])
        # a loaded machine with a cold numba cache may take minutes to build the world
        slow = ["--join-timeout", "300"]
        hosts = [lab.start(2, shoal("agent", "explorer", "--id", "0", "--sim", sim, *slow,
                                    *net), logs["explorer"])]
        hosts.append(lab.start(2, shoal("agent", "supporter", "--id", "1", "--sim", sim,
                                        "--behaviour", PINGER, *slow, *net),
                               logs["supporter1"], env=probes))
        hosts.append(lab.start(3, shoal("agent", "supporter", "--id", "2", "--count", "2",
                                        "--sim", sim, "--behaviour", PINGER, *slow, *net),
                               logs["supporters"], env=probes))
        deadline = time.monotonic() + 180
        # the analyzer logs from tick 0 only if it subscribed before the clock starts, and the
        # router decides the first frames only if it is up (": channel ") by then
        for name, marker in (("analyzer", ": ready"), ("router", ": channel ")):
            while marker not in logs[name].read_text():
                assert time.monotonic() < deadline, logs[name].read_text()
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
        assert wait(router, 60, "the router", logs["router"]) == 0, logs["router"].read_text()
        for host, name in zip(hosts, ("explorer", "supporter1", "supporters"), strict=True):
            assert wait(host, 60, name, logs[name]) == 0, logs[name].read_text()
        if how == "hub":
            assert hub.poll() is None  # it serves until stopped
            hub.terminate()
            assert wait(hub, 10, "the hub", tmp_path / "hub.log") == 0
            assert "hub listening on" in (tmp_path / "hub.log").read_text()
        assert lab.namespaces_left()
    assert not lab.namespaces_left()
    return logs["router"].read_text()


def layout_scenario(folder: Path) -> Path:
    """The scenario every layout runs (one sim name: each layout has its own namespaces)."""
    return small_scenario(folder / "hosts.toml", SIM, duration=SECONDS, extra=CHANNEL,
                          supporter=PINGER)


@pytest.fixture(scope="module")
def one_host(tmp_path_factory) -> tuple[dict[int, list], float, pa.Table]:
    """Each Pinger's deliveries in the one-host run, the router's count of them, its states:
    one in-process run of the scenario all three layouts must equal."""
    scenario = layout_scenario(tmp_path_factory.mktemp("one-host"))
    inbox_probe._HOSTED.clear()
    InProcessRun(load(scenario), scenario.parent / "local").run()
    state, metrics = load_run(scenario.parent / "local")
    delivered = metrics.column("delivery.delivered").to_pylist()[-1]
    return {agent.info.id: agent.received for agent in inbox_probe._HOSTED}, delivered, state


@pytest.mark.skipif(WHY_NOT is not None, reason=f"network namespaces: {WHY_NOT}")
@pytest.mark.parametrize("how", ["endpoints", "multicast", "hub"])
def test_a_lockstep_run_across_four_hosts_equals_one_host(tmp_path, how, one_host):
    router_out = run_on_four_hosts(tmp_path, layout_scenario(tmp_path), SIM, how)
    state_hosts, metrics_hosts = load_run(tmp_path / "run")
    received_local, delivered_local, state_local = one_host
    assert state_hosts.num_rows == state_local.num_rows == (int(SECONDS / 0.01) + 1) * 4
    assert digest(state_hosts) == digest(state_local)

    received = {i: json.loads((tmp_path / f"rx-{i}.json").read_text()) for i in HOSTS_OF}
    crossed = {i: sum(HOSTS_OF[src] != HOSTS_OF[i] for src, _ in got)
               for i, got in received.items()}
    print(f"{how}: deliveries per agent {({i: len(g) for i, g in received.items()})}, "
          f"from the other agent host {crossed}; router: {router_out.strip()[-200:]}")
    into = {host: sum(n for i, n in crossed.items() if HOSTS_OF[i] == host) for host in (2, 3)}
    assert all(into.values()), crossed  # both ways between hosts 2 and 3, via host 1
    for i in HOSTS_OF:  # what the one-host run delivered, in the order it arrived
        assert received[i] == received_local[i], (i, received[i], received_local[i])
    delivered = metrics_hosts.column("delivery.delivered").to_pylist()[-1]
    assert delivered == delivered_local >= sum(len(g) for g in received.values())  # + explorer
    assert f"after {int(delivered)} deliveries" in router_out


def test_the_hub_refuses_another_mode_and_says_why():
    import subprocess as sp

    done = sp.run(shoal("hub", "--zenoh-mode", "peer"), capture_output=True, text=True,
                  timeout=60)
    assert done.returncode == 2 and "the hub is a Zenoh router" in done.stderr
