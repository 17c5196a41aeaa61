"""Issue 17: one forged or buggy message against a running simulation changes nothing.

World, router, analyzer and SDK agents (known_thrust) run as real processes on loopback; a
hostile peer in the test puts each message of the findings (fake tokens ``alive/07`` and
``alive/٠``, a forged sense tick 2^62 and ``sense/1 = 7``, forged states with tick 2^62,
n = 200000 and NaN positions, a forged clock and ``stop`` event, a join of a never-joined slot
without its token, bad evals, ``ctl set`` of unlisted or out-of-range parameters). Then: the run
keeps stepping to its end, no legitimate agent misses a lockstep tick, nobody dies, slot 10
stays dead, no role's log holds a forged value, every role counted what it dropped, and every
process exits on its own when the world is gone.
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from hostile_support import FORGED_TICK, HostilePeer, sdk_agents, wait_logs, wait_world
from runtime_world_support import HERE, Watcher, free_port, start, stop

from shoal.analyzer import load_run

pytestmark = pytest.mark.integration

SIM = "hostile"
N = 11
TICKS = 2500
BAD_SETS = [("gravity", 1e308), ("sensors.signal.source_level", 1e308),
            ("sensors.signal.angle_sigma", 1e308), ("water.viscosity", 1.0),
            ("features.collision", False)]


def test_forged_and_buggy_messages_change_nothing(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    senses = tmp_path / "senses"
    senses.mkdir()
    env = {"PYTHONPATH": str(HERE), "SHOAL_TEST_SENSE_LOG": str(senses)}
    procs = {"world": start(["-m", "shoal.cli", "world", "--listen", endpoint, "--sim", SIM,
                             "--ticks", str(TICKS), "--join-timeout", "120"],
                            tmp_path / "world.log")}
    watcher = None
    try:
        time.sleep(0.3)
        watcher = Watcher(SIM, endpoint)
        wait_world(watcher, procs["world"])
        procs["router"] = start(["-m", "shoal.cli", "router", "--sim", SIM, "--connect",
                                 endpoint], tmp_path / "router.log")
        procs["analyzer"] = start(["-m", "shoal.cli", "analyze", "--sim", SIM, "--connect",
                                   endpoint, "--run-dir", str(tmp_path / "run")],
                                  tmp_path / "analyzer.log")
        wait_logs(tmp_path, {"analyzer": "ready", "router": "channel"})
        procs["explorer"] = start(sdk_agents(endpoint, SIM, "explorer", 0, 1),
                                  tmp_path / "a0.log", env)
        procs["supporters"] = start(sdk_agents(endpoint, SIM, "supporter", 1, 9),
                                    tmp_path / "a1.log", env)
        doomed = start(sdk_agents(endpoint, SIM, "supporter", 10, 1), tmp_path / "a10.log",
                       env)
        w = watcher
        assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 300, 90), "no ticks"
        doomed.send_signal(signal.SIGKILL)  # slot 10 dies: its body must stay dead
        doomed.wait()
        assert w.wait_for(lambda w: any(e["type"] == "death" for e in w.events), 10)

        hostile = HostilePeer(w.session, SIM, N)
        at = w.last_tick()
        hostile.fake_tokens()
        hostile.forged_senses()
        hostile.forged_states(w.last_tick())
        hostile.stop_event(w.last_tick())
        hostile.evals()
        reply = hostile.join_without_token(10)
        assert reply.get("ok") is True, reply
        foreign = hostile.join({"v": 2, "kind": "supporter"})
        refusals = [w.ctl({"cmd": "set", "param": p, "value": v}) for p, v in BAD_SETS]
        status = w.ctl({"cmd": "status"})["status"]
        stats_tick = _router_tick(w, at + 200)

        assert procs["world"].wait(120) == 0
        exits = {name: proc.wait(30) for name, proc in procs.items()}  # on their own
        assert exits == dict.fromkeys(procs, 0), exits
        with w.lock:
            states, events, errors3 = list(w.states), list(w.events), list(w.errors[3])
    finally:
        for proc in procs.values():
            stop(proc)
        if watcher is not None:
            watcher.close()

    # the watcher shares the hostile peer's session, so it also got the forged states
    states = [s for s in states if s["n"] == N and s["tick"] <= TICKS
              and np.isfinite(np.frombuffer(s["pos"], "<f8")).all()]
    # the run kept stepping to its end; no agent missed a lockstep tick or died
    assert states[-1]["tick"] == TICKS
    types = [e["type"] for e in events]
    timeouts = [e for e in events if e["type"] == "lockstep_timeout"]
    assert not timeouts, timeouts
    assert [(e["type"], e["id"]) for e in events if e["type"] in ("death", "leave")] == [
        ("leave", 10), ("death", 10)]
    seen = {int(f.stem.split("-")[1]): json.loads(f.read_text()) for f in senses.glob("*.json")}
    assert sorted(seen) == list(range(10))  # (agent 10 was SIGKILLed: no log)
    for agent_id, ticks in seen.items():
        assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), agent_id  # no gap
        assert ticks[-1] >= TICKS - 1 and FORGED_TICK not in ticks, agent_id
    # a join without a token does not revive slot 10's body, before or after it expires
    alive10 = [np.frombuffer(s["alive"], "u1")[10] for s in states if s["tick"] > at]
    assert not any(alive10)
    assert status["alive"] == 10
    assert foreign == {"v": 1, "ok": False,
                       "error": "unsupported protocol version 2 (this side speaks 1)"}
    # ctl set: refused with a reason and a set_failed event each, nothing applied
    for (param, _), refusal in zip(BAD_SETS, refusals, strict=True):
        assert refusal["ok"] is False and param in refusal["error"], refusal
        assert any(e["type"] == "set_failed" and e["param"] == param for e in events), param
    assert "set" not in types
    # the router was never frozen: its tick followed the world's
    assert at + 200 <= stats_tick <= TICKS
    router_log = (tmp_path / "router.log").read_text()
    assert "the run is over; stopped" in router_log
    assert "3 bad states, 1 bad clocks dropped" in router_log, router_log
    # the analyzer logged every real tick, no forged one; it answered the bad eval
    state, metrics = load_run(tmp_path / "run")
    ticks = np.array(metrics.column("tick").to_pylist())
    assert ticks.max() == TICKS and len(ticks) == len(set(ticks.tolist()))
    for column in ("x", "y", "z"):
        assert np.isfinite(np.array(state.column(column).to_pylist())).all()
    assert np.array(state.column("tick").to_pylist()).max() == TICKS
    analyzer_log = (tmp_path / "analyzer.log").read_text()
    assert f"stopped after {TICKS - states[0]['tick'] + 1} ticks" in analyzer_log or \
        "rejected" in analyzer_log
    assert any(e["key"].endswith("eval/3") and e["reason"].startswith("eval.tick")
               for e in errors3), errors3
    # the agents counted what they dropped
    printed = (tmp_path / "a1.log").read_text() + (tmp_path / "a0.log").read_text()
    assert "dropped a bad sense message" in printed and "bad messages (" in printed
    assert "the run is over; stopping" in printed


def _router_tick(w: Watcher, at_least: int, timeout: float = 30.0) -> int:
    """The router's tick from its stats queryable once it is ``at_least`` (or the last one)."""
    import msgpack

    tick = -1
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for reply in w.session.get(f"{w.prefix}/router/stats", timeout=2.0):
            if reply.ok is not None:
                tick = msgpack.unpackb(reply.ok.payload.to_bytes())["tick"]
        if tick >= at_least:
            return tick
        time.sleep(0.1)
    return tick
