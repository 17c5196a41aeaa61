"""The analyzer's core against forged and buggy messages: dropped, counted, nothing believed."""

import sys
from pathlib import Path

import msgpack
import numpy as np

from shoal.analyzer.context import MAX_PARAMS, Setup
from shoal.analyzer.core import AnalyzerCore

sys.path.insert(0, str(Path(__file__).parent / "integration"))
from hostile_support import FORGED_TICK, state_payload  # noqa: E402

N = 4


def core() -> AnalyzerCore:
    setup = Setup(sim="t", agent_kinds=("supporter",) * N, agent_params=({},) * N)
    return AnalyzerCore(setup)


def test_forged_states_are_refused_and_real_ticks_go_on():
    c = core()
    assert c.state(state_payload(0, N)) is not None
    refused = [state_payload(FORGED_TICK, N), state_payload(1, 200_000),
               state_payload(1, N, np.full((N, 3), np.nan)), b"\x81\xa1v\x01"]
    for data in refused:
        assert c.state(data) is None
    assert c.bad == {"state": len(refused)} and c.last_tick == 0
    assert c.state(state_payload(1, N)).frame.tick == 1  # the real stream goes on


def test_evals_of_unknown_ids_store_nothing_and_bad_ones_say_why():
    c = core()
    c.state(state_payload(5, N))
    for i in range(1000):
        reason = c.eval(msgpack.packb({"v": 1, "id": N + i, "tick": 5, "params": {"x": 1.0}}),
                        N + i)
        assert reason is not None
        assert c.eval(msgpack.packb({"v": 1, "id": N + i, "tick": 5, "params": {}})) is not None
    assert c.ctx.evals == {} and c.ctx.params == {}
    reason = c.eval(msgpack.packb({"v": 1, "id": 3, "tick": 5, "params": {}}), 2)
    assert reason.startswith("eval.id: 3 does not match the key's id 2")
    reason = c.eval(msgpack.packb({"v": 1, "id": 2, "tick": FORGED_TICK, "params": {}}), 2)
    assert reason.startswith("eval.tick")


def test_invented_parameter_names_are_capped():
    c = core()
    c.state(state_payload(5, N))
    for i in range(MAX_PARAMS + 100):
        assert c.eval(msgpack.packb(
            {"v": 1, "id": 1, "tick": 5, "params": {f"name{i}": 1.0}}), 1) is None
    assert len(c.ctx.params) == MAX_PARAMS and c.ctx.params_dropped == 100


def test_events_and_links_must_name_agents_of_the_scenario():
    c = core()
    c.state(state_payload(5, N))
    bad_event = msgpack.packb({"v": 1, "tick": 5, "time": 0.0,
                               "events": [{"type": "death", "id": 999}]})
    assert c.events(bad_event) is None and c.ctx.deaths == []
    far = msgpack.packb({"v": 1, "tick": FORGED_TICK, "time": 0.0, "events": []})
    assert c.events(far) is None
    src = np.array([0, 77], "<i4").tobytes()
    links = msgpack.packb({"v": 1, "tick": 5, "time": 0.0, "src": src, "dst": src,
                           "snr_db": np.zeros(2).tobytes(), "delivered": b"\1\1"})
    assert c.links(links) is None
    assert c.bad == {"events": 2, "links": 1}


def test_an_eval_on_a_key_with_no_valid_id_is_refused_and_counted():
    """``eval/abc`` (or ``eval/-1``, ``eval/007``) carrying agent 3's valid eval was taken as
    agent 3's: the key's id was None, which the core reads as "no key to check" (found by
    bench/fuzz.py)."""
    from types import SimpleNamespace

    from shoal.analyzer.peer import AnalyzerProcess

    c = core()
    c.state(state_payload(5, N))
    puts = []
    peer = SimpleNamespace(core=c, sim="t", _answered={},
                           session=SimpleNamespace(put=lambda *a, **k: puts.append(a)))
    good = msgpack.packb({"v": 1, "id": 3, "tick": 5, "params": {"x": 1.0}})
    for tail in ("abc", "-1", "007", "\u0663"):
        AnalyzerProcess._eval(peer, f"shoal/t/eval/{tail}", good)
    assert c.ctx.evals == {} and c.bad == {"eval": 4} and puts == []  # nobody to answer
    AnalyzerProcess._eval(peer, "shoal/t/eval/3", good)
    assert 3 in c.ctx.evals and c.bad == {"eval": 4}


def test_evals_and_events_ahead_of_the_latest_state_are_taken():
    """The world's events of tick t and an agent's eval of t often arrive before the state of
    t has been taken: they were refused (``events.tick: 1460 is not near the world's tick
    1458``), which dropped real deaths from the run log and most evals of a busy run (found by
    bench/fuzz.py)."""
    c = core()
    c.state(state_payload(1458, N))
    events = msgpack.packb({"v": 1, "tick": 1460, "time": 14.6,
                            "events": [{"type": "death", "id": 2, "reason": "token"}]})
    assert c.events(events) is not None
    assert c.eval(msgpack.packb({"v": 1, "id": 1, "tick": 1530, "params": {"x": 1.0}}), 1) is None
    assert c.rejected == 0 and 1 in c.ctx.evals
    assert c.eval(msgpack.packb({"v": 1, "id": 1, "tick": FORGED_TICK, "params": {}}), 1)
    assert c.events(msgpack.packb({"v": 1, "tick": FORGED_TICK, "time": 1.0, "events": []})) \
        is None
    assert c.rejected == 2
