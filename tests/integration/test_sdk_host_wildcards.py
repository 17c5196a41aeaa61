"""A host of many agents takes ``error/*`` and ``rx/*`` on one subscriber each: still per agent.

``dispatch="channel"`` (what a host of a large swarm uses) declares one wildcard subscriber for
senses, errors and router messages instead of one per agent (every declared subscription costs
each incoming sample a match). These tests check, with a real world and a real host process,
that each error and each message still reaches exactly the agent its key names, and that
messages for agents the host does not hold are ignored.
"""

from __future__ import annotations

import json
import time

import pytest
from runtime_world_support import HERE, Watcher, free_port, start, stop, wait_world_answers

from shoal import protocol

pytestmark = pytest.mark.integration

SIM = "wild"


def rx_message(dst: int, src: int, text: str) -> bytes:
    return protocol.encode("rx", {
        "v": 1, "id": dst, "src": src, "frame": 1, "medium": "acoustic",
        "data": text.encode(), "time_sent": 0.0, "time": 0.1, "snr_db": 20.0,
        "level_db": 120.0, "corrupted": False})


def test_channel_host_routes_errors_and_messages_to_their_own_agents(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    world = start(["-m", "shoal.cli", "world", "--listen", endpoint, "--sim", SIM,
                   "--ticks", "100000"], tmp_path / "world.log")
    watcher = Watcher(SIM, endpoint)
    hosts = []
    try:
        wait_world_answers(watcher, world, 60)
        logs = tmp_path / "rx"
        logs.mkdir()
        env = {"PYTHONPATH": str(HERE), "SHOAL_TEST_SENSE_LOG": str(logs)}
        common = ["--behaviour", "inbox_probe:InboxProbe", "--eval-interval", "0",
                  "--connect", endpoint, "--sim", SIM]
        hosts.append(start(["-m", "shoal.cli", "agent", "explorer", "--id", "0", *common],
                           tmp_path / "explorer.log", env))
        hosts.append(start(["-m", "shoal.cli", "agent", "supporter", "--id", "1", "--count",
                            "10", "--dispatch", "channel", *common],
                           tmp_path / "supporters.log", env))
        assert watcher.wait_for(lambda w: bool(w.clocks) and w.clocks[-1]["tick"] >= 20,
                                timeout=60), \
            "the world never ticked with all 11 agents"
        put = watcher.session.put
        put(f"shoal/{SIM}/act/3", b"\xc1 not msgpack")
        put(f"shoal/{SIM}/rx/5", rx_message(5, 2, "to five"))
        put(f"shoal/{SIM}/rx/7", rx_message(7, 1, "to seven"))
        put(f"shoal/{SIM}/rx/0", rx_message(0, 9, "to the explorer"))
        put(f"shoal/{SIM}/rx/42", rx_message(42, 1, "to nobody"))
        assert watcher.wait_for(lambda w: 3 in w.errors, timeout=10)
        time.sleep(1.0)  # messages are handed over before the next act
        for proc in hosts:
            proc.terminate()
            assert proc.wait(15) == 0
        received = {int(f.stem.split("-")[1]): json.loads(f.read_text())
                    for f in logs.glob("rx-*.json")}
        assert sorted(received) == list(range(11))
        assert received[5] == [[2, "to five"]]
        assert received[7] == [[1, "to seven"]]
        assert received[0] == [[9, "to the explorer"]]
        assert all(received[i] == [] for i in range(11) if i not in (0, 5, 7))
        log = (tmp_path / "supporters.log").read_text()
        assert "agent 3: the world rejected a message" in log
        assert "agent 4:" not in log and "agent 2:" not in log
    finally:
        for proc in hosts:
            stop(proc)
        stop(world)
        watcher.close()
