"""The world process with real Zenoh peers in separate OS processes (loopback, no multicast).

World + 11 agents in lockstep for 1000 ticks: one sense per agent per tick, the actions sent are
the actions applied, same seed -> same world/state; kill -9 of two agents mid-run; realtime
deadline-miss accounting; ctl commands.
"""

from __future__ import annotations

import json
import os
import signal
import time

import msgpack
import numpy as np
import pytest
from runtime_world_support import HERE, Watcher, free_port, start, stop

from shoal import protocol

pytestmark = pytest.mark.integration

SIM = "rtw"
N = 11
PATIENT = 10.0  # s: the lockstep timeout of runs that two go side by side


def world_args(listen: str, ticks: int, mode: str = "lockstep", extra: list[str] = ()) -> list:
    return ["-m", "shoal.cli", "world", "--listen", listen, "--sim", SIM, "--ticks", str(ticks),
            "--mode", mode, *extra]


def agents_args(connect: str, ids: list[int]) -> list:
    """``shoal agent`` (the SDK) hosting ``ids`` (consecutive, one kind) with KnownThrust."""
    kind = "explorer" if ids[0] == 0 else "supporter"
    assert ids == list(range(ids[0], ids[0] + len(ids))) and (kind == "supporter" or ids == [0])
    return ["-m", "shoal.cli", "agent", kind, "--id", str(ids[0]), "--count", str(len(ids)),
            "--behaviour", "known_thrust:KnownThrust", "--eval-interval", "0", "--quiet",
            "--connect", connect, "--sim", SIM]


class Run:
    """A world, a watcher and agent host processes; everything stopped on exit."""

    def __init__(self, tmp_path, ticks: int, groups: list[list[int]], mode: str = "lockstep",
                 extra: list[str] = (), world_env: dict[str, str] | None = None) -> None:
        port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.tmp = tmp_path
        self.world = start(world_args(self.endpoint, ticks, mode, list(extra)),
                           tmp_path / "world.log", world_env)
        time.sleep(0.3)
        self.watcher = Watcher(SIM, self.endpoint)
        # the world answers ctl once it is up and linked to the watcher: its subscriptions
        # are in place before any agent can join, so no tick is missed
        deadline = time.monotonic() + 60
        while not self.watcher.ctl({"cmd": "status"}, timeout=1.0).get("ok"):
            assert time.monotonic() < deadline, "the world never answered world/ctl"
            assert self.world.poll() is None, "the world exited"
            time.sleep(0.1)
        self.hosts = []
        self.sense_log = tmp_path / "senses"
        self.sense_log.mkdir()
        env = {"PYTHONPATH": str(HERE), "SHOAL_TEST_SENSE_LOG": str(self.sense_log)}
        for k, ids in enumerate(groups):
            self.hosts.append(start(agents_args(self.endpoint, ids), tmp_path / f"agents{k}.log",
                                    env))

    def wait_world(self, timeout: float = 60.0) -> int:
        return self.world.wait(timeout)

    def sense_ticks(self) -> dict[int, list[int]]:
        """Per agent, the ticks of the senses it received (agents that exited normally)."""
        for proc in self.hosts:
            proc.wait(15)
        return {int(f.stem.split("-")[1]): json.loads(f.read_text())
                for f in self.sense_log.glob("agent-*.json")}

    def close(self) -> None:
        for proc in self.hosts:
            stop(proc)
        stop(self.world)
        self.watcher.close()


@pytest.fixture
def run_factory(tmp_path):
    runs = []

    def make(*args, **kwargs) -> Run:
        (tmp_path / f"run{len(runs)}").mkdir()
        run = Run(tmp_path / f"run{len(runs)}", *args, **kwargs)
        runs.append(run)
        return run

    yield make
    for run in runs:
        run.close()


def reference_run(ticks: int) -> dict[str, np.ndarray]:
    """The default scenario stepped in-process with the actions the test agents send."""
    from known_thrust import thrust_for

    from shoal.scenarios import load
    from shoal.world.actions import ActionFields, Actions
    from shoal.world.runtime.engine import ModelEngine

    engine = ModelEngine(load(None))
    for t in range(ticks):
        fields = {i: ActionFields(thrust=tuple(thrust_for(t, i))) for i in range(N)}
        engine.step(Actions.from_fields(N, fields))
    return engine.state_arrays()


def test_lockstep_1000_ticks_one_sense_per_tick_and_exact_actions(run_factory):
    ticks = 1000
    # a lockstep timeout only when an agent is starved of CPU for 10 s, not 1 s: this is about
    # every act arriving (and is asserted below), not about how fast on a loaded machine
    patient = ["--lockstep-timeout", str(PATIENT), "--state-digest"]
    run = run_factory(ticks, [[0], [1, 2, 3, 4], [5, 6, 7, 8, 9, 10]], extra=patient)
    # the same seed again, its agents in other hosts, side by side on its own endpoint (the
    # two never link: no multicast, nobody connects to both): checked below
    again = run_factory(ticks, [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]], extra=patient)
    assert run.wait_world(90) == 0
    got = run.sense_ticks()
    assert sorted(got) == list(range(N))
    for agent_id, seen in got.items():
        # every stepped tick exactly once; the final tick's sense (published, never stepped)
        # may race the SDK's own stop on the world's stop event
        assert seen[:ticks] == list(range(ticks)) and seen[ticks:] in ([], [ticks]), agent_id
    w = run.watcher
    assert w.wait_for(lambda w: any(e["type"] == "stop" for e in w.events), 5)
    with w.lock:
        final = w.states[-1]
        clocks = list(w.clocks)
    assert final["tick"] == ticks
    assert clocks[-1]["running"] is False
    assert not [e for e in w.events if e["type"] in ("rejected", "lockstep_timeout")]
    assert sorted(e["id"] for e in w.events if e["type"] == "join") == list(range(N))
    # the world applied exactly the actions sent: an in-process run of the same model with
    # the same actions and seed ends in the same state, bit for bit
    reference = reference_run(ticks)
    for name, dtype, shape in (("pos", "<f8", (N, 3)), ("vel", "<f8", (N, 3)),
                               ("heading", "<f8", (N,)), ("battery", "<f8", (N,))):
        got_array = np.frombuffer(final[name], dtype).reshape(shape)
        np.testing.assert_array_equal(got_array, reference[name], err_msg=name)
    # and a second run with the same seed publishes the same world/state, tick for tick
    digest = w.state_hash.hexdigest()
    count = len(w.states)
    assert count == ticks + 1
    assert again.wait_world(90) == 0
    again.watcher.wait_for(lambda w: len(w.states) == count, 5)
    assert [s["tick"] for s in again.watcher.states] == list(range(ticks + 1))
    assert again.watcher.state_hash.hexdigest() == digest
    # and each world's own digest of what it put (--state-digest) is the one received
    for each in (run, again):
        assert f"world/state sha256 {digest}" in (each.tmp / "world.log").read_text()


def test_kill_two_agents_mid_run_marks_them_dead_within_one_cycle(run_factory):
    ticks = 1000
    run = run_factory(ticks, [[0], [1, 2], [5, 6, 7, 8, 9, 10], [3], [4]])
    w = run.watcher
    assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 300, 60)
    killed_at = w.last_tick()
    for proc in run.hosts[3:]:
        os.kill(proc.pid, signal.SIGKILL)
    assert run.wait_world(90) == 0
    deaths = [e for e in w.events if e["type"] == "death"]
    assert sorted(e["id"] for e in deaths) == [3, 4]
    for e in deaths:
        # the world's own detection: the tick it saw the token go vs the tick it marked death
        assert e["cycles_to_mark"] <= 1
        assert e["at_tick"] - e["detected_tick"] <= 1
        assert e["at_tick"] >= killed_at
    with w.lock:
        final = w.states[-1]
    assert final["tick"] == ticks
    alive = np.frombuffer(final["alive"], "u1")
    assert alive.tolist() == [0 if i in (3, 4) else 1 for i in range(N)]
    got = run.sense_ticks()
    for i in (0, 1, 2, 5, 6, 7, 8, 9, 10):
        assert got[i][:ticks] == list(range(ticks)), i
    # no timeout was needed: the gate stopped waiting for the dead at once
    assert not [e for e in w.events if e["type"] == "lockstep_timeout"]


def test_ctl_pause_step_resume_set_and_stop(run_factory):
    run = run_factory(10**9, [[0], list(range(1, N))])
    w = run.watcher
    assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 50, 60)
    terrain = protocol.decode("terrain", next(iter(w.session.get(
        f"{w.prefix}/world/terrain", timeout=5.0))).ok.payload.to_bytes())
    heights = np.frombuffer(terrain["heights"], "<f8").reshape(terrain["ny"], terrain["nx"])
    assert min(heights.shape) >= 2 and np.isfinite(heights).all()
    assert all(d > 0 for d in terrain["spacing"])
    r = w.ctl({"cmd": "pause"})
    assert r["ok"] and r["status"]["paused"] is True
    time.sleep(0.2)
    t0 = w.ctl({"cmd": "status"})["status"]["tick"]
    time.sleep(0.2)
    assert w.ctl({"cmd": "status"})["status"]["tick"] == t0
    assert w.ctl({"cmd": "step", "n": 5})["ok"]
    assert w.wait_for(lambda w: w.ctl({"cmd": "status"})["status"]["tick"] == t0 + 5, 5)
    time.sleep(0.2)
    assert w.ctl({"cmd": "status"})["status"]["tick"] == t0 + 5
    r = w.ctl({"cmd": "set", "param": "sensors.noise.pressure.sigma", "value": 0.25})
    assert r["ok"], r
    r = w.ctl({"cmd": "set", "param": "no.such.param", "value": 1.0})
    assert not r["ok"] and "unknown parameter" in r["error"]
    r = w.ctl({"cmd": "set", "param": "cycle", "value": "fast"})
    assert not r["ok"] and "cycle" in r["error"]
    assert w.ctl({"cmd": "resume"})["ok"]
    r = w.ctl({"cmd": "step", "n": 2})
    assert not r["ok"] and "pause" in r["error"]
    assert w.wait_for(lambda w: w.clocks[-1]["tick"] > t0 + 50, 30)
    sigma = "sensors.noise.pressure.sigma"
    assert any(e["type"] == "set" and e["param"] == sigma for e in w.events)
    params = w.ctl({"cmd": "status"})["status"]["params"]
    assert params[sigma] == 0.25 and params["cycle"] == 0.01
    assert w.ctl({"cmd": "stop"})["ok"]
    assert run.wait_world(20) == 0
    assert w.wait_for(lambda w: w.clocks[-1]["running"] is False, 5)


def test_realtime_reports_deadline_misses_consistently(run_factory):
    ticks = 150
    run = run_factory(ticks, [[0], list(range(1, N))], mode="realtime")
    assert run.wait_world(60) == 0
    w = run.watcher
    assert w.wait_for(lambda w: any(e["type"] == "stop" for e in w.events), 5)
    stop_event = next(e for e in w.events if e["type"] == "stop")
    misses = [e for e in w.events if e["type"] == "deadline_miss"]
    assert stop_event["deadline_misses"] == len(misses)
    assert stop_event["cycles"] == ticks
    assert [e["misses"] for e in misses] == list(range(1, len(misses) + 1))
    assert all(e["overrun"] > 0 for e in misses)
    assert w.states[-1]["tick"] == ticks


def test_lockstep_timeout_when_a_live_agent_stays_silent(run_factory):
    run = run_factory(10**9, [list(range(1, N))], extra=["--lockstep-timeout", "0.1"])
    w = run.watcher
    # the test itself takes slot 0: joins, shows its token, never acts
    reply = next(iter(w.session.get(f"{w.prefix}/world/join", timeout=5.0,
                                    payload=msgpack.packb({"v": 1, "kind": "explorer",
                                                           "id": 0}))))
    joined = protocol.decode("join_reply", reply.ok.payload.to_bytes())
    assert joined["ok"] and joined["id"] == 0 and joined["kind"] == "explorer"
    assert joined["sim"] == SIM and joined["mode"] == "lockstep" and joined["dt"] == 0.01
    assert joined["pos"] == [64.0, 64.0, -10.0] and joined["params"] == {"emit": True}
    assert "sonar" in joined["sensors"] and "signal" not in joined["sensors"]
    token = w.session.liveliness().declare_token(f"{w.prefix}/alive/0")
    assert w.wait_for(lambda w: sum(e["type"] == "lockstep_timeout" for e in w.events) >= 3, 30)
    timeouts = [e for e in w.events if e["type"] == "lockstep_timeout"]
    assert all(e["missing"] == [0] and e["count"] == 1 for e in timeouts)
    tick = w.last_tick()
    token.undeclare()  # the silent agent leaves: no more waiting, the world speeds up
    assert w.wait_for(lambda w: any(e["type"] == "death" and e["id"] == 0 for e in w.events), 10)
    assert w.wait_for(lambda w: w.clocks[-1]["tick"] > tick + 200, 30)
    status = w.ctl({"cmd": "status"})["status"]
    assert status["lockstep_timeouts"] == len([e for e in w.events
                                               if e["type"] == "lockstep_timeout"])
    assert w.ctl({"cmd": "stop"})["ok"]
    assert run.wait_world(20) == 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_world_cleanly(run_factory, sig):
    run = run_factory(10**9, [[0], list(range(1, N))])
    w = run.watcher
    assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 100, 60)
    run.world.send_signal(sig)
    assert run.wait_world(20) == 0
    assert w.wait_for(lambda w: w.clocks[-1]["running"] is False, 5)
    assert w.wait_for(lambda w: any(e["type"] == "stop" for e in w.events), 5)
    assert "stopped at tick" in (run.tmp / "world.log").read_text()
    assert sorted(run.sense_ticks()) == list(range(N))  # the agents saw the stop and exited


def _thread_policies(pid: int) -> dict[str, int]:
    """Scheduling policy of each thread of process ``pid``, by thread name (``main`` for pid)."""
    policies = {}
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            name = open(f"/proc/{pid}/task/{task}/comm").read().strip()
            policy = os.sched_getscheduler(int(task))
        except OSError:  # the thread ended while we looked
            continue
        policies["main" if int(task) == pid else f"{name}/{task}"] = policy
    return policies


@pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="Linux scheduling only")
def test_world_and_hosts_run_zenohs_io_threads_as_batch(run_factory):
    from shoal.bus.iothreads import ZENOH_THREAD_PREFIXES

    run = run_factory(10**9, [[0], list(range(1, N))])
    w = run.watcher
    assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 50, 60)
    for who, proc in (("world", run.world), *(("host", p) for p in run.hosts)):
        # a thread Zenoh starts after the links are up is batched at the world's next
        # once-a-second look (shoal.bus.iothreads.batch_new_zenoh_threads)
        deadline = time.monotonic() + 5.0
        while True:
            policies = _thread_policies(proc.pid)
            zenoh = {k: v for k, v in policies.items() if k.startswith(ZENOH_THREAD_PREFIXES)}
            if set(zenoh.values()) == {os.SCHED_BATCH} or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        assert any(k.startswith("tx-") for k in zenoh) and any(k.startswith("rx-") for k in zenoh)
        assert set(zenoh.values()) == {os.SCHED_BATCH}, (who, zenoh)
        assert policies["main"] == os.SCHED_OTHER  # the simulation's own thread is untouched
    assert w.ctl({"cmd": "stop"})["ok"]
    assert run.wait_world(20) == 0
