"""A host of several agents subscribes to its own agents' keys only, in Python and in Rust.

A host that subscribed ``sense/*`` would receive every agent's senses, other hosts' too: with
four hosts of 2500 agents each one received all 10,000 senses of a cycle, and routing the 7,500
not its own took most of its CPU (docs/runtime.md, Scale). With a real world, a ``shoal-host``
of five Supporters and a Python host of five, a publisher in a separate session sees a matching
subscriber on every held agent's ``error/<id>``, on the ``sense/<id>`` of every agent not in a
bundle and on the Rust host's one ``senses/<bundle>`` (its five agents' senses come there,
SPEC §4.16, so their ``sense/<id>`` has none), and on no key of an id that no agent holds: no
host listens through a wildcard.
"""

from __future__ import annotations

import subprocess
import time

import pytest
import zenoh
from runtime_world_support import (
    Watcher,
    free_port,
    peer_config,
    start,
    stop,
    wait_world_answers,
)
from rust_support import rust_binary

pytestmark = pytest.mark.integration

SIM = "ownkeys"
STREAMS = ("sense", "error", "rx")


def matching(session: zenoh.Session, key: str) -> bool:
    publisher = session.declare_publisher(key)
    try:
        return publisher.matching_status.matching
    finally:
        publisher.undeclare()


def test_multi_agent_hosts_subscribe_only_their_own_agents_keys(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    world = start(["-m", "shoal.cli", "world", "--listen", endpoint, "--sim", SIM,
                   "--ticks", "100000"], tmp_path / "world.log")
    watcher = Watcher(SIM, endpoint)
    probe = zenoh.open(peer_config(connect=endpoint))
    net = ["--connect", endpoint, "--sim", SIM, "--eval-interval", "0"]
    hosts = []
    try:
        wait_world_answers(watcher, world, 180)
        hosts.append(start(["-m", "shoal.cli", "agent", "explorer", "--id", "0", *net],
                           tmp_path / "explorer.log"))
        hosts.append(start(["-m", "shoal.cli", "agent", "supporter", "--id", "6", "--count",
                            "5", *net], tmp_path / "python-host.log"))
        with open(tmp_path / "rust-host.log", "wb") as log:
            hosts.append(subprocess.Popen([str(rust_binary()), "supporter", "--id", "1",
                                           "--count", "5", "--quiet", *net],
                                          stdout=log, stderr=subprocess.STDOUT))
        assert watcher.wait_for(lambda w: bool(w.clocks) and w.clocks[-1]["tick"] >= 5,
                                timeout=120), "the world never ticked with all 11 agents"
        prefix = f"shoal/{SIM}"
        deadline = time.monotonic() + 10
        (bundle,) = watcher.ctl({"cmd": "status"})["status"]["sense_bundles"]
        held = [f"{prefix}/error/{i}" for i in range(11)]
        held += [f"{prefix}/sense/{i}" for i in (0, 6, 7, 8, 9, 10)]
        held.append(f"{prefix}/senses/{bundle}")
        while not all(matching(probe, key) for key in held):
            assert time.monotonic() < deadline, [k for k in held if not matching(probe, k)]
            time.sleep(0.2)
        # the held keys' subscriptions are known here, so a wildcard would be too
        strays = [f"{prefix}/{stream}/{i}" for stream in STREAMS for i in (11, 42, 9999)]
        strays += [f"{prefix}/sense/{i}" for i in range(1, 6)]  # bundled
        strays.append(f"{prefix}/senses/{bundle}x")
        assert [key for key in strays if matching(probe, key)] == []
    finally:
        for proc in hosts:
            stop(proc)
        stop(world)
        watcher.close()
        probe.close()
