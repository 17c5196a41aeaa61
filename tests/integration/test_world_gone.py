"""Every process exits on its own when the world is gone (issue 17, finding 8).

A hand-started world, router, analyzer and two SDK agent hosts (no launcher: nothing but the
world's liveliness token tells them the run is over). One host is SIGSTOPped for longer than the
lease and resumed: it must not take the world for gone (it once printed "the world is gone"
while the world ran). Then the world is SIGKILLed: router, analyzer and agents must all exit
within two leases (2 s with shoal's 1 s lease).
"""

from __future__ import annotations

import os
import signal
import time

import pytest
from hostile_support import sdk_agents, wait_logs, wait_world
from runtime_world_support import HERE, Watcher, free_port, start, stop

from shoal.bus.net import LEASE_MS

pytestmark = pytest.mark.integration

SIM = "gone"


def test_a_sigkilled_hand_started_world_ends_every_role_within_two_leases(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {"PYTHONPATH": str(HERE)}
    os.environ.pop("SHOAL_LAUNCHER_PID", None)
    world = start(["-m", "shoal.cli", "world", "--listen", endpoint, "--sim", SIM, "--ticks",
                   str(10**9), "--mode", "realtime"], tmp_path / "world.log")
    procs = {}
    watcher = None
    try:
        time.sleep(0.3)
        watcher = Watcher(SIM, endpoint)
        wait_world(watcher, world)
        procs["router"] = start(["-m", "shoal.cli", "router", "--sim", SIM, "--connect",
                                 endpoint], tmp_path / "router.log")
        procs["analyzer"] = start(["-m", "shoal.cli", "analyze", "--sim", SIM, "--connect",
                                   endpoint, "--no-log"], tmp_path / "analyzer.log")
        procs["explorer"] = start(sdk_agents(endpoint, SIM, "explorer", 0, 1),
                                  tmp_path / "a0.log", env)
        procs["supporters"] = start(sdk_agents(endpoint, SIM, "supporter", 1, 10),
                                    tmp_path / "a1.log", env)
        wait_logs(tmp_path, {"analyzer": "ready", "router": "channel"})
        w = watcher
        assert w.wait_for(lambda w: sum(e["type"] == "join" for e in w.events) >= 11, 60)

        # a host stopped for longer than the lease, then resumed: the world is still there
        procs["explorer"].send_signal(signal.SIGSTOP)
        time.sleep(2.5 * LEASE_MS / 1000)
        procs["explorer"].send_signal(signal.SIGCONT)
        time.sleep(3.0)
        assert all(p.poll() is None for p in procs.values()), "a process exited early"
        assert "the world is gone" not in (tmp_path / "a0.log").read_text()

        world.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        world.wait()
        exited: dict[str, float] = {}
        while len(exited) < len(procs) and time.monotonic() - killed < 10:
            for name, proc in procs.items():
                if name not in exited and proc.poll() is not None:
                    exited[name] = time.monotonic() - killed
            time.sleep(0.01)
    finally:
        for proc in [*procs.values(), world]:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGCONT)
            stop(proc)
        if watcher is not None:
            watcher.close()
    print("seconds from the world's SIGKILL to each exit:",
          {name: round(t, 2) for name, t in exited.items()})
    assert sorted(exited) == sorted(procs), exited
    assert all(t <= 2 * LEASE_MS / 1000 for t in exited.values()), exited
    assert {name: procs[name].returncode for name in procs} == dict.fromkeys(procs, 0)
    for name in ("a0", "a1"):
        assert "the world is gone; stopping" in (tmp_path / f"{name}.log").read_text()
    assert "the world is gone" in (tmp_path / "router.log").read_text()
