"""A Rust host's bundled senses (SPEC §4.16) give the very run its per-agent senses give.

The default scenario grown to 99 Supporters, lockstep, with the Explorer in one ``shoal-host``
and the Supporters in another (enough for that host to run its agents in two threads, which it
does only with bundled senses): once with their senses bundled (``--senses bundled``), once one
by one (``--senses per-agent``), and once bundled while a stranger puts forged bundles on the host's
key (one that does not decode, one whose sense names another agent than its entry). Every run's
``world/state`` stream hashes the same; the world's status shows the bundle it granted and the
bundles it sent, and the host counts and drops what was forged.
"""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh
from runtime_world_support import Watcher, free_port, start, stop, wait_world_answers
from rust_support import rust_binary

from shoal.scenarios import default_path

pytestmark = pytest.mark.integration

TICKS = 600
SUPPORTERS = 99


def grown(folder: Path) -> Path:
    """The default scenario with ``SUPPORTERS`` Supporters (as bench/cycle.py grows it)."""
    text, count = re.subn(r"(kind = \"supporter\"\nbehaviour = [^\n]+\ncount = )\d+",
                          rf"\g<1>{SUPPORTERS}", default_path().read_text())
    assert count == 1, "the default scenario's Supporter group moved"
    path = folder / "grown.toml"
    path.write_text(text)
    return path


def forge(session: zenoh.Session, key: str, tick: int) -> None:
    """A bundle that does not decode, then one whose sense is agent 2's under agent 1's entry."""
    session.put(key, b"\x93\x01\x02")
    sense = msgpack.packb({"v": 1, "id": 2, "tick": tick, "time": 0.0, "sensors": {}})
    session.put(key, msgpack.packb({
        "v": 1, "tick": tick, "ids": np.array([1], "<i4").tobytes(),
        "ends": np.array([len(sense)], "<i4").tobytes(), "data": sense}))


def run(tmp_path, name: str, senses: str, forged: bool = False) -> tuple[str, dict, str]:
    """One run: the state stream's hash, the world's status mid-run, the Supporters' log."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = f"bundles-{name}"
    world = start(["-m", "shoal.cli", "world", str(grown(tmp_path)), "--listen", endpoint,
                   "--sim", sim,
                   "--ticks", str(TICKS)], tmp_path / f"{name}-world.log")
    watcher = Watcher(sim, endpoint)
    net = ["--connect", endpoint, "--sim", sim, "--eval-interval", "0", "--quiet"]
    log = tmp_path / f"{name}-supporters.log"
    hosts = []
    try:
        wait_world_answers(watcher, world, 180)
        with open(tmp_path / f"{name}-explorer.log", "wb") as out:
            hosts.append(subprocess.Popen([str(rust_binary()), "explorer", "--id", "0", *net],
                                          stdout=out, stderr=subprocess.STDOUT))
        with open(log, "wb") as out:
            hosts.append(subprocess.Popen([str(rust_binary()), "supporter", "--id", "1",
                                           "--count", str(SUPPORTERS), "--senses", senses, *net],
                                          stdout=out, stderr=subprocess.STDOUT))
        assert watcher.wait_for(lambda w: bool(w.clocks) and w.clocks[-1]["tick"] >= 20,
                                timeout=120), "the world never ticked with all its agents"
        status = watcher.ctl({"cmd": "status"})["status"]
        if forged:
            (bundle,) = status["sense_bundles"]
            forge(watcher.session, f"shoal/{sim}/senses/{bundle}", watcher.last_tick() + 1)
        assert world.wait(120) == 0
        time.sleep(0.5)  # the last states still in flight to the watcher
        with watcher.lock:
            assert watcher.states[-1]["tick"] == TICKS
            digest = watcher.state_hash.hexdigest()
    finally:
        for proc in hosts:
            stop(proc)
        stop(world)
        watcher.close()
    return digest, status, log.read_text()


def test_bundled_senses_give_the_same_run_as_senses_one_by_one(tmp_path):
    rust_binary()
    bundled, status, _ = run(tmp_path, "bundled", "bundled")
    one_by_one, plain_status, _ = run(tmp_path, "plain", "per-agent")
    forged, _, said = run(tmp_path, "forged", "bundled", forged=True)
    assert list(status["sense_bundles"].values()) == [SUPPORTERS]  # the Supporters' host
    assert status["bundles_sent"] >= 20 and status["lockstep_timeouts"] == 0
    assert plain_status["sense_bundles"] == {} and plain_status["bundles_sent"] == 0
    assert bundled == one_by_one == forged
    assert "dropped a bad senses message" in said, said
    assert "sense.id: 2 does not match the key's id 1" in said, said
