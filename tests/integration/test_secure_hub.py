"""Access control at the hub: every role a client of a ``shoal hub`` that holds the rules.

The hub layout (docs/runtime.md): a ``shoal hub`` on loopback, and the world and three agent
processes (agent 0; agents 1..3 in one process, identity ``agents-1-3``; agent 4) its clients,
each with its config from ``shoal secure SCENARIO --per-process 3``. The world sees only the
hub's link, so the hub alone can tell who is who: it checks every client's password and
enforces the rules for all of them. The same attempts as tests/integration/test_secure_bus.py
(agent 3's credentials try to actuate agent 4, to read its senses and to stop the world; a
peer with no credentials tries to reach the world) must all fail, and all succeed through a
hub started without the rules.
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest
from launcher_support import SHOAL, env_for
from runtime_world_support import free_port, start, stop
from test_secure_bus import Peer, attempts_at, scenario, wait_until

pytestmark = pytest.mark.integration


def through_hub(tmp_path: Path, sim: str, creds: Path | None) -> dict[str, bool]:
    """Start the hub layout (secured when ``creds``), make the attempts, stop everything."""
    path = scenario(tmp_path, sim)
    hub_ep = f"tcp/127.0.0.1:{free_port()}"
    if creds is not None:
        made = subprocess.run([*SHOAL, "secure", str(path), "--per-process", "3", "--out",
                               str(creds)], capture_output=True, text=True,
                              env=env_for(tmp_path), timeout=120)
        assert made.returncode == 0 and "agents-1-3" in made.stdout, made.stderr

    def config(who: str) -> list[str]:
        return ["--config", str(creds / "config" / f"{who}.json5")] if creds else []

    client = ["--zenoh-mode", "client", "--connect", hub_ep, "--sim", sim]
    procs = {"hub": start(["-m", "shoal.cli", "hub", "--listen", hub_ep, *config("hub")],
                          tmp_path / "hub.log")}
    try:
        assert wait_until(lambda: "hub listening on" in (tmp_path / "hub.log").read_text(),
                          60), (tmp_path / "hub.log").read_text()
        procs["world"] = start(["-m", "shoal.cli", "world", str(path), *client,
                                *config("world")], tmp_path / "world.log")
        for name, kind, first, count, who in (("a0", "explorer", 0, 1, "agent-0"),
                                              ("a1", "supporter", 1, 3, "agents-1-3"),
                                              ("a4", "supporter", 4, 1, "agent-4")):
            procs[name] = start(["-m", "shoal.cli", "agent", kind, "--id", str(first),
                                 "--count", str(count), "--join-timeout", "300", *client,
                                 *config(who)], tmp_path / f"{name}.log")
        done = attempts_at(hub_ep, sim, creds, "agent-3",
                           lambda: procs["world"].poll() is not None, mode="client")
        if creds is not None:  # the operator's credentials still stop it, through the hub
            operator = Peer(sim, hub_ep, creds / "config/operator.json5", "client")
            try:
                assert (operator.ctl("stop") or {}).get("ok"), "the operator's stop failed"
            finally:
                operator.close()
        assert procs["world"].wait(60) == 0, (tmp_path / "world.log").read_text()
        for name in ("a0", "a1", "a4"):
            assert procs[name].wait(60) == 0, (tmp_path / f"{name}.log").read_text()
        assert procs["hub"].poll() is None  # it serves until stopped
        return done
    finally:
        for proc in procs.values():
            stop(proc)
        time.sleep(0.1)


def test_the_hub_stops_agent_3_from_acting_for_4_reading_4_or_stopping_the_world(tmp_path):
    done = through_hub(tmp_path, "sechub", tmp_path / "creds")
    assert done == {"actuate agent 4": False, "read sense/4": False,
                    "reach the world without credentials": False, "stop the world": False}


def test_a_hub_without_the_rules_lets_anyone_do_all_of_it(tmp_path):
    done = through_hub(tmp_path, "plainhub", None)
    assert done == {"actuate agent 4": True, "read sense/4": True,
                    "reach the world without credentials": True, "stop the world": True}
