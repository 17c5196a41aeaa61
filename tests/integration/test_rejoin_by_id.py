"""A world restarted on the same endpoints: the waiting agents join their slots again by id.

protocol/SPEC.md §5.1, "When an agent's own slot was not brought back". A lockstep world on
loopback is SIGSTOPped: it falls silent, its token goes when the lease runs out, and the agent
hosts (Python, and Python or Rust for agents 2 and 3) keep their slots and wait for it (the
world is *lost*). The hung world is then killed and a new one started with the same scenario
on the same endpoint. Its token appears, so the hosts take it for the old world back; but it
never saw their joins, so no sense comes, and after ``REJOIN_AFTER`` (2 s) each host joins
each of its slots again by id (``world/join {id}``). The test proves that fallback: the new
world sees a ``join`` of every slot, every host says it joined its slots again by id, every
agent acts on every tick of the new world from its first, and every host ends cleanly when
the new world stops.
"""

from __future__ import annotations

import os
import signal
import time

import pytest
from hostile_support import sdk_agents, wait_world
from launcher_support import small_scenario
from outage_support import ActWatcher, consecutive_after, events_of, hung_host, tick
from runtime_world_support import HERE, free_port, start, stop

from shoal.bus.net import LEASE_MS
from shoal.bus.worldwatch import LOST_WINDOW

pytestmark = pytest.mark.integration
LEASE = LEASE_MS / 1000
LOST = "keeping the slots"
REJOINED = "again by id"


def wait_text(path, needle: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while needle not in path.read_text():
        assert time.monotonic() < deadline, f"no {needle!r} in {path}:\n{path.read_text()}"
        time.sleep(0.05)


@pytest.mark.parametrize("language", ["python", "rust"])
def test_agents_join_a_restarted_world_again_by_id(tmp_path, language):
    sim = f"rejoin-{language}"
    scenario = small_scenario(tmp_path / "rejoin.toml", sim, duration=3600.0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {"PYTHONPATH": str(HERE), "SHOAL_TEST_SENSE_LOG": str(tmp_path)}
    os.environ.pop("SHOAL_LAUNCHER_PID", None)
    world_argv = ["-m", "shoal.cli", "world", str(scenario), "--sim", sim, "--listen",
                  endpoint, "--wait-go"]
    procs = {"old world": start(world_argv, tmp_path / "world1.log")}
    watchers: list[ActWatcher] = []
    logs = {name: tmp_path / f"{name}.log" for name in ("a0", "a1", "hosted")}
    try:
        time.sleep(0.3)
        watchers.append(ActWatcher(sim, endpoint))
        wait_world(watchers[0], procs["old world"], timeout=180)
        procs["a0"] = start(sdk_agents(endpoint, sim, "explorer", 0, 1), logs["a0"], env)
        procs["a1"] = start(sdk_agents(endpoint, sim, "supporter", 1, 1), logs["a1"], env)
        procs["hosted"] = hung_host(language, endpoint, sim, logs["hosted"], env)
        assert watchers[0].ctl({"cmd": "start"}, timeout=10)["ok"]
        assert watchers[0].wait_for(lambda w: tick(w) >= 50, 180), \
            (tmp_path / "world1.log").read_text()

        procs["old world"].send_signal(signal.SIGSTOP)  # silent: its token goes by the lease
        for log in logs.values():
            wait_text(log, LOST, 30 * LEASE)
        lost_at = time.monotonic()
        procs["old world"].kill()  # never comes back: a new world takes its endpoint
        procs["old world"].wait(30)
        watchers.pop().close()
        procs["new world"] = start(world_argv, tmp_path / "world2.log")
        watchers.append(ActWatcher(sim, endpoint))
        wait_world(watchers[0], procs["new world"], timeout=LOST_WINDOW)
        assert time.monotonic() - lost_at < LOST_WINDOW, "the new world came up too late"
        assert watchers[0].ctl({"cmd": "start"}, timeout=10)["ok"]
        watcher = watchers[0]
        assert watcher.wait_for(lambda w: len(events_of(w, "join", {0, 1, 2, 3})) == 4, 60), \
            "\n".join(log.read_text() for log in logs.values())
        assert watcher.wait_for(lambda w: tick(w) >= 200, 120)
        assert watcher.ctl({"cmd": "stop"})["ok"]
        assert procs["new world"].wait(60) == 0
        for name in logs:
            assert procs[name].wait(30) == 0, logs[name].read_text()
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGCONT)
            stop(proc)
        for w in watchers:
            w.close()
    joined = {e["id"] for e in events_of(watcher, "join", {0, 1, 2, 3})}
    assert joined == {0, 1, 2, 3}
    text = {name: log.read_text() for name, log in logs.items()}
    for name, ids in (("a0", [0]), ("a1", [1]), ("hosted", [2, 3])):
        assert "the world is back" in text[name], text[name]
        for agent in ids:
            assert f"joined slot {agent} {REJOINED}" in text[name], text[name]
    for agent in range(4):  # every tick of the new world, from the first one after its join
        acted = consecutive_after(watcher.acted(agent), -1)
        assert acted[0] <= 1 and len(acted) >= 150, (agent, acted[:5])
