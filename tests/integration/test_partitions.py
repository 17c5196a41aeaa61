"""A hung agent host is marked dead through the lease, and takes its slots back when resumed.

A hand-started lockstep world and SDK agent hosts on loopback; the host of agents 2 and 3
(Python or Rust) is SIGSTOPped for a few seconds, then SIGCONTed. The world must see their
tokens' lease expire and mark them dead (``death``, reason ``token``) while the run goes on
with agents 0 and 1; on SIGCONT the host finds its link closed, reconnects, the world sees the
tokens again and brings the slots back (``join``), and the agents act on every tick from then
on (protocol/SPEC.md §5.1). The figures printed (seconds from SIGSTOP to the death, from
SIGCONT to the join) are what docs/deploy.md reports; the assertions only bound them by leases.
"""

from __future__ import annotations

import json
import os
import signal
import time

import pytest
from hostile_support import sdk_agents, wait_world
from launcher_support import small_scenario
from outage_support import ActWatcher, consecutive_after, events_of, hung_host, tick
from runtime_world_support import HERE, free_port, start, stop

from shoal.bus.net import LEASE_MS

pytestmark = pytest.mark.integration
LEASE = LEASE_MS / 1000


@pytest.mark.parametrize("language", ["python", "rust"])
def test_a_sigstopped_agent_host_is_marked_dead_and_rejoins_on_sigcont(tmp_path, language):
    sim = f"hang-{language}"
    scenario = small_scenario(tmp_path / "hang.toml", sim, duration=3600.0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {"PYTHONPATH": str(HERE), "SHOAL_TEST_SENSE_LOG": str(tmp_path)}
    os.environ.pop("SHOAL_LAUNCHER_PID", None)
    world = start(["-m", "shoal.cli", "world", str(scenario), "--sim", sim, "--listen",
                   endpoint, "--wait-go"], tmp_path / "world.log")
    hosts: dict[str, object] = {}
    watcher = None
    try:
        time.sleep(0.3)
        watcher = ActWatcher(sim, endpoint)
        wait_world(watcher, world, timeout=180)
        hosts["near"] = start(sdk_agents(endpoint, sim, "explorer", 0, 1), tmp_path / "a0.log",
                              env)
        hosts["near1"] = start(sdk_agents(endpoint, sim, "supporter", 1, 1),
                               tmp_path / "a1.log", env)
        hung = hosts["hung"] = hung_host(language, endpoint, sim, tmp_path / "hung.log", env)
        assert watcher.ctl({"cmd": "start"}, timeout=10)["ok"]
        assert watcher.wait_for(lambda w: len(events_of(w, "join", {0, 1, 2, 3})) >= 4, 180), \
            (tmp_path / "world.log").read_text()
        assert watcher.wait_for(lambda w: tick(w) >= 100, 120)

        hung.send_signal(signal.SIGSTOP)
        stopped = time.monotonic()
        assert watcher.wait_for(lambda w: len(events_of(w, "death", {2, 3})) == 2,
                                30 * LEASE), "the hung agents were never marked dead"
        to_death = time.monotonic() - stopped
        ticks_while_dead = watcher.last_tick()
        time.sleep(2 * LEASE)
        assert watcher.last_tick() > ticks_while_dead, "the world stopped with the hung host"
        hung.send_signal(signal.SIGCONT)
        resumed = time.monotonic()
        assert watcher.wait_for(lambda w: len(events_of(w, "join", {2, 3})) == 4, 30 * LEASE), \
            (tmp_path / "hung.log").read_text()
        to_join = time.monotonic() - resumed
        rejoined = max(e["at_tick"] for e in events_of(watcher, "join", {2, 3}))
        assert watcher.wait_for(lambda w: tick(w) >= rejoined + 200, 120)
        assert watcher.ctl({"cmd": "stop"})["ok"]
        assert world.wait(60) == 0
        for name, proc in hosts.items():
            assert proc.wait(30) == 0, (tmp_path / f"{name}.log").read_text()
        final = watcher.states[-1]
    finally:
        for proc in [*hosts.values(), world]:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGCONT)
            stop(proc)
        if watcher is not None:
            watcher.close()
    print(f"{language}: SIGSTOP -> marked dead: {to_death:.2f} s; SIGCONT -> joined again: "
          f"{to_join:.2f} s")
    deaths = events_of(watcher, "death", {2, 3})
    assert all(e["reason"] == "token" for e in deaths)
    assert to_death <= 10 * LEASE  # the lease (0.75-1 s) plus a loaded machine's delays
    assert list(final["alive"]) == [1, 1, 1, 1]
    assert "the world is back" in (tmp_path / "hung.log").read_text()
    for agent in (2, 3):  # they act on every tick again
        assert len(consecutive_after(watcher.acted(agent), rejoined)) >= 150
    for agent in (0, 1):  # the others never missed a tick
        ticks = json.loads((tmp_path / f"agent-{agent}.json").read_text())
        assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))
