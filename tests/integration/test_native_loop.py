"""The world's two message loops, Python and native (``_native``), give the same run.

Each test runs the same world once per path (``SHOAL_WORLD_LOOP=python`` and ``=native``),
with real agent processes: the same
``world/state`` bytes tick for tick and the same senses per agent (lockstep determinism across
the paths), and the same answers to bad acts (error replies, ``rejected``/``clip``/``late``
events and the status counters) through the native intake as through the Python one.
"""

from __future__ import annotations

import os
import time

import msgpack
import pytest
from test_runtime_world import Run

pytestmark = pytest.mark.integration

LOOPS = ("python", "native")


def native_built() -> None:
    """Skip when the extension is not built (fail under CI, which builds it with make rust)."""
    from shoal.world.runtime import native

    module, why = native.load()
    if module is None:
        if os.environ.get("CI"):
            pytest.fail(f"CI builds the native message loop before the tests: it is {why}")
        pytest.skip(f"the native message loop is {why}")


def world_log(run: Run) -> str:
    return (run.tmp / "world.log").read_text()


@pytest.fixture
def runs(tmp_path):
    made: list[Run] = []

    def make(loop: str, *args, **kwargs) -> Run:
        folder = tmp_path / f"{loop}{len(made)}"
        folder.mkdir()
        run = Run(folder, *args, world_env={"SHOAL_WORLD_LOOP": loop}, **kwargs)
        made.append(run)
        return run

    yield make
    for run in made:
        run.close()


def test_both_loops_publish_the_same_states_and_senses(runs):
    native_built()
    ticks = 300
    seen = {}
    for loop in LOOPS:
        run = runs(loop, ticks, [[0], [1, 2, 3, 4], [5, 6, 7, 8, 9, 10]])
        assert run.wait_world(90) == 0, world_log(run)
        assert f"message loop {'in Python' if loop == 'python' else 'native'}" in world_log(run)
        w = run.watcher
        assert w.wait_for(lambda w: len(w.states) == ticks + 1, 5)
        with w.lock:
            assert [s["tick"] for s in w.states] == list(range(ticks + 1))
            timeouts = [e for e in w.events if e["type"] in ("lockstep_timeout", "rejected")]
            seen[loop] = (w.state_hash.hexdigest(), run.sense_ticks())
        assert not timeouts, timeouts
    for loop in LOOPS[1:]:
        assert seen[loop][0] == seen["python"][0]  # world/state, byte for byte, every tick
        assert seen[loop][1] == seen["python"][1]  # every agent sensed the same ticks


BAD_ACTS = {  # agent id -> payload on act/<id> (one each: one error reply per agent per cycle)
    1: b"\x00\xffnot msgpack at all",
    2: msgpack.packb([1, 2, 3]),
    3: msgpack.packb({"v": 1, "id": 5, "tick": 0}),  # act/3 carrying id 5
    4: "nan",  # thrust NaN, for the tick being collected (filled in below)
    5: "string",  # thrust "full ahead"
    6: msgpack.packb({"v": 1, "id": 6, "tick": 0, "fins": [1.0] * 100_000}),  # oversized
    7: msgpack.packb({"v": "one", "id": 7, "tick": 0}),
    8: msgpack.packb({"v": 1, "id": 8, "tick": 10**12}),  # far in the future
    9: "clip",  # thrust 3.0: applied clipped, and said so
    10: b"\x93" * 2000,
}
NO_ID = ("act/999", "act/abc", "act/-1", "act/00x", "act/07")


def _payload(agent_id: int, what: bytes | str, tick: int) -> bytes:
    if isinstance(what, bytes):
        return what
    thrust = {"nan": [float("nan"), 0.0, 0.0], "string": "full ahead", "clip": [3.0, 0.0, 0.0]}
    return msgpack.packb({"v": 1, "id": agent_id, "tick": tick, "thrust": thrust[what]})


def _answers(run: Run) -> tuple:
    """Bad acts put at a paused tick; what the world answered: replies, events, counters."""
    w = run.watcher
    s, p = w.session, w.prefix
    assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 20, 60)
    assert w.ctl({"cmd": "pause"})["ok"]
    paused_at = -1
    while (tick_now := w.ctl({"cmd": "status"})["status"]["tick"]) != paused_at:
        paused_at = tick_now
        time.sleep(0.2)
    before = w.ctl({"cmd": "status"})["status"]
    for agent_id, what in BAD_ACTS.items():
        s.put(f"{p}/act/{agent_id}", _payload(agent_id, what, paused_at))
    for key in NO_ID:
        s.put(f"{p}/{key}", msgpack.packb({"v": 1, "id": 999, "tick": 0}))
    s.put(f"{p}/act/0", msgpack.packb({"v": 1, "id": 0, "tick": 1}))  # late: an event only
    assert w.wait_for(lambda w: len(w.errors) >= len(BAD_ACTS), 10), dict(w.errors)
    time.sleep(0.5)  # the rejections without a reply are counted by now too
    after = w.ctl({"cmd": "status"})["status"]
    assert w.ctl({"cmd": "resume"})["ok"]
    assert w.wait_for(lambda w: w.clocks[-1]["tick"] >= paused_at + 3, 20)
    assert w.ctl({"cmd": "stop"})["ok"]
    assert run.wait_world(20) == 0
    time.sleep(0.3)
    def same(reason: str) -> str:  # the tick the world paused at differs between the runs
        return reason.replace(f"world's tick {paused_at}", "world's tick T")

    with w.lock:
        replies = {i: sorted(same(e["reason"]) for e in errors) for i, errors in w.errors.items()}
        events = sorted((e["type"], e.get("key", ""), same(e.get("reason", "")), e.get("id", -1))
                        for e in w.events if e["type"] in ("rejected", "clip", "late"))
    counters = {name: after[name] - before[name] for name in ("rejected", "late_acts")}
    return replies, events, counters


def test_bad_acts_get_the_same_answers_through_both_loops(runs):
    native_built()
    answers = {loop: _answers(runs(loop, 10**9, [[0], list(range(1, 11))])) for loop in LOOPS}
    assert answers["native"] == answers["python"]
    replies, events, counters = answers["native"]
    assert sorted(replies) == sorted(BAD_ACTS)
    reasons = " | ".join(r for i in BAD_ACTS for r in replies[i])
    for needle in ("MessagePack", "expected a map", "does not match", "finite", "thrust",
                   "version", "ahead", "exceed", "clipped"):
        assert needle in reasons, needle
    keys = " ".join(key for _, key, _, _ in events)
    for key in NO_ID:
        assert key in keys, key
    assert ("late", "", "", 0) in events
    assert counters == {"rejected": len(BAD_ACTS) + len(NO_ID), "late_acts": 1}  # clip too


def _tokens(session, key: str) -> set[str]:
    return {str(reply.ok.key_expr) for reply in session.liveliness().get(key, timeout=2.0)
            if reply.ok is not None}


def test_the_front_listens_where_asked_and_carries_every_token(tmp_path):
    """A native world on port 0: its listening line names the bound port, a peer that connects
    there sees the world's token and every agent's, and SIGTERM ends it cleanly; SIGKILL of a
    second one takes its token with it at once."""
    from runtime_world_support import HERE, Watcher, start, stop
    from test_runtime_world import SIM, agents_args, world_args

    native_built()
    env = {"SHOAL_WORLD_LOOP": "native"}
    worlds = []
    try:
        for k in range(2):
            log = tmp_path / f"world{k}.log"
            args = world_args("tcp/127.0.0.1:0", 10**9,
                              extra=["--sim", f"{SIM}{k}", "--join-timeout", "2"])
            worlds.append((start(args, log, env), log))
        endpoints = []
        for proc, log in worlds:
            deadline = time.monotonic() + 60
            while "listening on" not in log.read_text():
                assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
                time.sleep(0.1)
            line = next(x for x in log.read_text().splitlines() if "listening on" in x)
            (endpoint,) = line.split("listening on ")[1].split()
            assert endpoint.startswith("tcp/127.0.0.1:") and not endpoint.endswith(":0"), line
            assert "the world's front session" in log.read_text()
            endpoints.append(endpoint)
        watchers = [Watcher(f"{SIM}{k}", e) for k, e in enumerate(endpoints)]
        hosts = [start([*agents_args(endpoints[0], [0]), "--sim", f"{SIM}0"],
                       tmp_path / "agent0.log", {"PYTHONPATH": str(HERE)})]
        try:
            first, second = watchers
            prefix = [first.prefix, second.prefix]
            deadline = time.monotonic() + 60
            while not (first.clocks and first.clocks[-1]["tick"] > 5):
                assert time.monotonic() < deadline, (tmp_path / "world0.log").read_text()
                time.sleep(0.1)
            world_token = f"{prefix[0]}/world/alive"
            assert _tokens(first.session, world_token) == {world_token}
            assert _tokens(first.session, f"{prefix[0]}/alive/*") == {f"{prefix[0]}/alive/0"}
            assert _tokens(second.session, f"{prefix[1]}/world/alive")
            worlds[1][0].kill()  # SIGKILL: the front's socket closes, its peers see it go
            deadline = time.monotonic() + 3
            while _tokens(second.session, f"{prefix[1]}/world/alive"):
                assert time.monotonic() < deadline, "a killed world's token stayed"
                time.sleep(0.05)
            began = time.monotonic()
            assert stop(worlds[0][0], timeout=15) == 0, (tmp_path / "world0.log").read_text()
            assert time.monotonic() - began < 10  # no hang, no thread left holding the exit
            assert "stopped at tick" in (tmp_path / "world0.log").read_text()
            assert not _tokens(first.session, f"{prefix[0]}/world/alive")
            with first.lock:
                assert first.clocks[-1]["running"] is False  # the final clock left by the front
        finally:
            for proc in hosts:
                stop(proc)
            for watcher in watchers:
                watcher.close()
    finally:
        for proc, _ in worlds:
            stop(proc)
