"""Partitions across hosts: a cut link is seen through the lease, and healed when it returns.

Hosts are network namespaces on a private bridge (tests/integration/netns_lab.py); ``ip link set
eth0 down`` in a host cuts it off, ``up`` restores it. The test follows the run through an
event tap inside the world's host (tests/integration/event_tap.py). The printed figures (how
long a cut took to be seen, to heal) are what docs/deploy.md reports; the assertions bound
them only by leases, generously, so that a loaded machine does not fail them.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from event_tap import last_clock, wait_line
from launcher_support import small_scenario
from netns_lab import Lab, permitted
from runtime_world_support import HERE

from shoal.analyzer.runlog import load_events, load_run
from shoal.bus.net import LEASE_MS

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(permitted() is not None,
                                 reason=f"network namespaces: {permitted()}")]
LEASE = LEASE_MS / 1000
PROBES = {"PYTHONPATH": str(HERE)}


def shoal(*args: str) -> list[str]:
    return [sys.executable, "-m", "shoal.cli", *args]


def agents(kind: str, first: int, count: int, behaviour: str, sim: str,
           net: list[str]) -> list[str]:
    """``shoal agent`` hosting ``first..first+count-1`` with a test behaviour; it waits long
    for its join (a loaded machine may take a minute to start the world)."""
    return shoal("agent", kind, "--id", str(first), "--count", str(count), "--sim", sim,
                 "--behaviour", behaviour, "--join-timeout", "300", *net)


def wait(proc, timeout: float, what: str, log) -> int:
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired as late:
        raise AssertionError(f"{what} did not finish within {timeout} s:\n"
                             f"{log.read_text()[-3000:]}") from late


def ctl(lab: Lab, host: int, sim: str, net: list[str], cmd: str, log) -> None:
    """``shoal ctl CMD`` from ``host``, retried until the world takes it."""
    for _ in range(60):
        proc = lab.start(host, shoal("ctl", "--sim", sim, "--timeout", "5", *net, cmd), log)
        if wait(proc, 60, f"shoal ctl {cmd}", log) == 0:
            return
        time.sleep(2)
    raise AssertionError(log.read_text())


def link(lab: Lab, host: int, state: str) -> float:
    subprocess.run(["ip", "-n", lab.hosts[host], "link", "set", "eth0", state], check=True)
    return time.monotonic()


def of(records: list[dict], kind: str, ids=None, source=None) -> list[dict]:
    return [r for r in records if r["type"] == kind and (ids is None or r.get("id") in ids)
            and r.get("source") == source]


def test_a_cut_agent_host_is_marked_dead_and_rejoins_when_its_link_returns(tmp_path):
    """Agents 2 and 3 on a host whose link goes down for a few seconds, then comes back.

    The world marks them dead (their tokens' lease expires) and the lockstep run goes on with
    agents 0 and 1; the cut agents keep their slots (the world fell silent before its token
    went: SPEC §5.1); when the link returns the world sees their tokens again, brings the
    slots back (``join``) and they act on every tick until the end.
    """
    sim = "cut-agents"
    scenario = small_scenario(tmp_path / "cut.toml", sim, duration=3600.0)
    probes = {**PROBES, "SHOAL_TEST_SENSE_LOG": str(tmp_path)}
    with Lab(3) as lab:
        ep = f"tcp/{lab.address(0)}:7447"
        # only the world is reached across hosts (no radio here): with every process listening
        # on its host's address (the default with --connect), the cut host's loss note is not
        # printed (docs/deploy.md, "What is known not to be covered")
        net = ["--connect", ep, "--listen", "tcp/127.0.0.1:0"]
        log = {n: tmp_path / f"{n}.log" for n in ("world", "analyzer", "near", "cut", "ctl")}
        tap = tmp_path / "tap.jsonl"
        world = lab.start(0, shoal("world", str(scenario), "--sim", sim, "--wait-go",
                                   "--listen", ep), log["world"])
        analyzer = lab.start(0, shoal("analyzer", str(scenario), "--sim", sim, "--run-dir",
                                      str(tmp_path / "run"), *net), log["analyzer"])
        lab.start(0, [sys.executable, str(HERE / "event_tap.py"), sim, str(tap), *net],
                  tmp_path / "tap.log")
        probe = "known_thrust:KnownThrust"
        near = lab.start(1, agents("explorer", 0, 1, probe, sim, net), log["near"], env=probes)
        near1 = lab.start(1, agents("supporter", 1, 1, probe, sim, net), tmp_path / "near1.log",
                          env=probes)
        cut = lab.start(2, agents("supporter", 2, 2, probe, sim, net), log["cut"], env=probes)
        ctl(lab, 1, sim, net, "start", log["ctl"])
        wait_line(tap, lambda r: last_clock(r) >= 100, 180, "100 ticks")

        down = link(lab, 2, "down")
        records = wait_line(tap, lambda r: len(of(r, "death", {2, 3})) == 2, 30 * LEASE,
                            "the cut agents' deaths")
        to_death = time.monotonic() - down
        time.sleep(3 * LEASE)  # longer than the lease on the cut host too: it sees the world go
        assert cut.poll() is None, "the cut agents stopped: " + log["cut"].read_text()
        up = link(lab, 2, "up")
        records = wait_line(tap, lambda r: len(of(r, "join", {2, 3})) == 4, 60 * LEASE,
                            "the cut agents' return")
        to_join = time.monotonic() - up
        rejoined = max(r["tick"] for r in of(records, "join", {2, 3}))
        wait_line(tap, lambda r: last_clock(r) >= rejoined + 200, 180, "200 ticks after")
        ctl(lab, 0, sim, net, "stop", log["ctl"])
        assert wait(world, 120, "the world", log["world"]) == 0
        assert wait(analyzer, 60, "the analyzer", log["analyzer"]) == 0
        for proc, name in ((near, "near"), (near1, "near1"), (cut, "cut")):
            assert wait(proc, 60, name, tmp_path / f"{name}.log") == 0
    assert not lab.namespaces_left()
    print(f"link down -> marked dead: {to_death:.2f} s; link up -> joined again: {to_join:.2f} s")
    assert to_death <= 10 * LEASE
    events = load_events(tmp_path / "run").to_pylist()
    deaths = [e for e in events if e["type"] == "death"]
    assert sorted(e["id"] for e in deaths) == [2, 3]
    assert all('"reason": "token"' in e["json"] for e in deaths)
    state, _ = load_run(tmp_path / "run")
    rows = state.select(["tick", "alive"]).to_pylist()
    final = max(row["tick"] for row in rows)
    assert [row["alive"] for row in rows if row["tick"] == final] == [True] * 4
    assert "waiting up to" in log["cut"].read_text()
    for agent in (2, 3):
        ticks = json.loads((tmp_path / f"agent-{agent}.json").read_text())
        after = [t for t in ticks if t > rejoined]
        assert after == list(range(after[0], after[0] + len(after))) and len(after) >= 150


def test_a_cut_between_world_and_router_stops_neither_and_the_router_resynchronises(tmp_path):
    """The router's host is cut off for a few seconds in a lockstep run with radio traffic.

    The world does not wait for the router: its clock goes on through the cut. The router
    sees the world's token go after the world fell silent, waits for it, and when the link
    returns takes the next state as it is (the ticks jumped): frames sent after the cut are
    decided again (router ``links`` events on ``world/events``), and the run ends cleanly. Each
    process listens on its host's address so that the peers of other hosts reach it (gossip).
    """
    sim = "cut-router"
    scenario = small_scenario(tmp_path / "router.toml", sim, duration=3600.0,
                              extra='[channel]\nmodel = "acoustic"\n')
    with Lab(3) as lab:
        ep = f"tcp/{lab.address(0)}:7447"
        net = ["--connect", ep]

        def on(host: int) -> list[str]:  # reachable by the peers of other hosts (gossip)
            return [*net, "--listen", f"tcp/{lab.address(host)}:0"]
        log = {n: tmp_path / f"{n}.log" for n in ("world", "router", "analyzer", "agents",
                                                  "explorer", "ctl")}
        tap = tmp_path / "tap.jsonl"
        world = lab.start(0, shoal("world", str(scenario), "--sim", sim, "--wait-go",
                                   "--listen", ep), log["world"])
        analyzer = lab.start(0, shoal("analyzer", str(scenario), "--sim", sim, "--run-dir",
                                      str(tmp_path / "run"), *on(0)), log["analyzer"])
        lab.start(0, [sys.executable, str(HERE / "event_tap.py"), sim, str(tap), *on(0)],
                  tmp_path / "tap.log")
        router = lab.start(1, shoal("router", str(scenario), "--sim", sim, *on(1)), log["router"])
        pinger = "inbox_probe:Pinger"
        lab.start(2, agents("explorer", 0, 1, pinger, sim, on(2)), log["explorer"], env=PROBES)
        lab.start(2, agents("supporter", 1, 3, pinger, sim, on(2)), log["agents"], env=PROBES)
        ctl(lab, 0, sim, net, "start", log["ctl"])
        wait_line(tap, lambda r: len(of(r, "links", source="router")) >= 3, 120,
                  "the router's first deliveries")

        down = link(lab, 1, "down")
        at_cut = last_clock(wait_line(tap, lambda r: True, 0, "the tap"))
        time.sleep(4 * LEASE)  # the router sees the world's token go (it fell silent first)
        during = last_clock(wait_line(tap, lambda r: True, 0, "the tap"))
        assert during > at_cut + 50, "the world's clock stopped while the router was cut off"
        up = link(lab, 1, "up")
        records = wait_line(tap, lambda r: any(e["tick"] > during for e in of(
            r, "links", source="router")), 60 * LEASE, "the router's deliveries after the cut")
        to_resync = time.monotonic() - up
        ctl(lab, 0, sim, net, "stop", log["ctl"])
        assert wait(world, 120, "the world", log["world"]) == 0
        assert wait(router, 60, "the router", log["router"]) == 0
        assert wait(analyzer, 60, "the analyzer", log["analyzer"]) == 0
        assert router.returncode == 0 and time.monotonic() - down > 0
    print(f"router cut for {up - down:.2f} s; link up -> first link decided on a later state: "
          f"{to_resync:.2f} s; world ticks during the cut: {during - at_cut}")
    text = log["router"].read_text()
    assert "resynchronising on its next state" in text
    assert max(e["tick"] for e in of(records, "links", source="router")) > during
