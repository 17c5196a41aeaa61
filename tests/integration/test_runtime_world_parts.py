"""The world process's pure parts without Zenoh: ingress, roster, gate, pacer, ctl, params."""

from __future__ import annotations

import dataclasses
import threading

import msgpack
import numpy as np
import pytest

from shoal.world.runtime.clock import LockstepGate, RealtimePacer
from shoal.world.runtime.ctl import CtlDesk
from shoal.world.runtime.ctlclient import build_request, format_status, parse_value
from shoal.world.runtime.ingress import ActInbox, Rejections
from shoal.world.runtime.params import ParamError, replace_path, scalar_leaves
from shoal.world.runtime.roster import Roster

KEY = "shoal/t/act/"


def act(i: int, tick: int, **fields) -> bytes:
    return msgpack.packb({"v": 1, "id": i, "tick": tick, **fields})


class Inbox:
    def __init__(self, n: int = 4, live=lambda i: True, apply_late: bool = False) -> None:
        self.replies: list[tuple[int, dict]] = []
        self.arrivals: list[tuple[int, int]] = []
        self.rej = Rejections(n, lambda i, m: self.replies.append((i, m)))
        mask = np.array([1 if live(i) else 0 for i in range(n)], dtype=np.uint8)
        self.inbox = ActInbox(n, self.rej, mask,
                              lambda ids, t: self.arrivals.extend((i, t) for i in ids),
                              apply_late=apply_late)
        self.inbox.open_tick(7)


def test_inbox_takes_the_latest_valid_act_of_the_current_tick():
    b = Inbox()
    b.inbox.receive(KEY + "1", act(1, 7, thrust=[0.5, 0.0, 0.0]))
    b.inbox.receive(KEY + "1", act(1, 7, thrust=[0.25, 0.0, 0.0]))
    b.inbox.receive(KEY + "2", act(2, 7, fins=[0.1, -0.1], emit=True))
    actions = b.inbox.take(8)
    assert actions.present.tolist() == [False, True, True, False]
    assert actions.thrust[1].tolist() == [0.25, 0.0, 0.0]
    assert actions.fins[2].tolist() == [0.1, -0.1] and actions.emit_set[2] and actions.emit[2]
    assert b.arrivals == [(1, 7), (1, 7), (2, 7)] and not b.replies
    assert not b.inbox.take(9).present.any()  # taken: the buffer is empty again


def test_realtime_applies_an_act_for_an_older_tick_that_arrives_in_the_cycle():
    """SPEC §5.3: in realtime a slow agent's act for an older sense is its act for this cycle
    (the latest arrival wins); in lockstep the same act is late and dropped (§6)."""
    for apply_late in (True, False):
        b = Inbox(apply_late=apply_late)
        b.inbox.receive(KEY + "1", act(1, 5, thrust=[0.5, 0.0, 0.0]))
        b.inbox.receive(KEY + "2", act(2, 7, thrust=[0.1, 0.0, 0.0]))
        b.inbox.receive(KEY + "2", act(2, 6, thrust=[0.3, 0.0, 0.0]))
        events = b.rej.take_events()
        actions = b.inbox.take(8)
        if apply_late:
            assert actions.present.tolist() == [False, True, True, False]
            assert b.inbox.late == 0 and not events
            assert actions.thrust[1][0] == 0.5 and actions.thrust[2][0] == 0.3
        else:
            assert actions.present.tolist() == [False, False, True, False]
            assert actions.thrust[2][0] == 0.1 and b.inbox.late == 2
            assert [e["type"] for e in events] == ["late", "late"]
        assert not b.replies


def test_inbox_rules_of_spec_section_6():
    b = Inbox(live=lambda i: i != 3)
    b.inbox.receive(KEY + "1", act(1, 6))  # late: event, no error
    b.inbox.receive(KEY + "1", act(1, 9))  # future: error
    b.rej.take_events()
    b.inbox.receive(KEY + "2", act(5, 7))  # id mismatch
    b.rej.take_events()
    b.inbox.receive(KEY + "3", act(3, 7))  # not alive: event only
    b.inbox.receive(KEY + "9", act(9, 7))  # unknown id: event only
    b.inbox.receive(KEY + "007", act(7, 7))  # not a valid id
    events = b.rej.take_events()
    b.inbox.receive(KEY + "0", act(0, 7, thrust=[2.0, 0.0, 0.0]))  # clipped, applied
    clip_events = b.rej.take_events()
    reasons = {i: m["reason"] for i, m in b.replies}
    assert set(reasons) == {0, 1, 2}
    assert "ahead of the world's tick" in reasons[1]
    assert "does not match the key's id 2" in reasons[2]
    assert "clipped" in reasons[0]
    assert b.inbox.take(8).thrust[0].tolist() == [1.0, 0.0, 0.0]
    assert [e["type"] for e in events] == ["rejected"] * 3
    assert events[0]["id"] == 3 and "not alive" in events[0]["reason"]
    assert "id" not in events[1] and "id" not in events[2]
    assert clip_events[0]["type"] == "clip" and b.inbox.late == 1


def test_error_replies_are_limited_per_agent_per_cycle_but_all_counted():
    b = Inbox()
    for _ in range(50):
        b.inbox.receive(KEY + "1", b"\xc1garbage")
    assert len(b.replies) == 1 and b.rej.total == 50
    events = b.rej.take_events()
    assert sum(e.get("count", 1) for e in events) == 50
    b.inbox.receive(KEY + "1", b"\xc1garbage")  # a new cycle: one more reply
    assert len(b.replies) == 2


def test_nonfinite_and_wrong_types_never_reach_the_buffer():
    b = Inbox()
    for fields in ({"thrust": [float("nan"), 0.0, 0.0]}, {"thrust": [float("inf")] * 3},
                   {"fins": "left"}, {"thrust": [1.0] * 200}, {"emit": 1}, {"dock": 99}):
        b.inbox.receive(KEY + "1", act(1, 7, **fields))
        b.rej.take_events()
    assert len(b.replies) == 6
    assert not b.inbox.take(8).present.any()


def test_gate_waits_for_the_live_and_stops_waiting_for_the_dead():
    gate = LockstepGate()
    gate.arm(3, [0, 1, 2])
    gate.arrived([0], 3)
    gate.arrived([1], 2)  # another tick: does not count
    gate.gone(2)
    assert gate.wait(0.01) == [1] and gate.timeouts == 1
    gate.arm(4, [0, 1])
    threading.Timer(0.05, lambda: gate.arrived([0, 1], 4)).start()
    assert gate.wait(5.0) == []
    gate.arm(5, [])
    assert gate.wait(5.0) == []


def test_pacer_counts_a_miss_when_the_work_overruns_the_cycle():
    now = [0.0]
    slept: list[float] = []
    pacer = RealtimePacer(0.01, clock=lambda: now[0], sleep=lambda s: slept.append(s))
    now[0] = 0.004
    assert pacer.wait_next() == 0.0 and slept == [pytest.approx(0.006)]
    now[0] = 0.025  # the second cycle should have ended at 0.02
    assert pacer.wait_next() == pytest.approx(0.005)
    assert pacer.deadline_misses == 1 and pacer.cycles == 2 and pacer.miss_fraction == 0.5
    assert pacer.late_starts == 0 and pacer.last_work == pytest.approx(0.021)


def test_pacer_tells_a_late_start_from_work_that_overran():
    """A sleep that oversleeps by more than the cycle's slack makes a miss whose own work fit
    in the cycle: counted as a late start, with how late and how long the work was."""
    now = [0.0]

    def oversleep(seconds: float) -> None:
        now[0] += seconds + 0.012  # the process is run 12 ms after it asked to be woken

    pacer = RealtimePacer(0.01, clock=lambda: now[0], sleep=oversleep)
    now[0] = 0.002
    assert pacer.wait_next() == 0.0  # cycle 1 was due at 0.010, starts at 0.022
    now[0] += 0.001  # one millisecond of work
    assert pacer.wait_next() == pytest.approx(0.003)  # ended at 0.023, cycle 2 due at 0.020
    assert pacer.deadline_misses == 1 and pacer.late_starts == 1
    assert pacer.last_late_start == pytest.approx(0.012)
    assert pacer.last_work == pytest.approx(0.001)
    assert pacer.worst_work == pytest.approx(0.002)


def test_roster_join_rules_tokens_deaths_and_rejoin():
    deaths: list[int] = []
    r = Roster(["explorer", "supporter", "supporter"], on_death=deaths.append)
    assert r.join("supporter", None).id == 1
    assert r.join("supporter", 1).id == 1  # reserved, no token yet: a retried join is answered
    assert "is a 'explorer'" in r.join("supporter", 0).error
    assert "no kind 'kraken'" in r.join("kraken", None).error
    assert "no slot 9" in r.join("supporter", 9).error
    assert r.join("supporter", None).id == 2
    assert "every 'supporter' slot is taken" in r.join("supporter", None).error
    assert r.live_ids() == []  # joined, but no token yet
    r.token_put(1)
    r.token_put(2)
    assert r.live_ids() == [1, 2]
    assert r.join("supporter", 1).error == "join: slot 1 is taken"  # a live token holds it
    r.tick = 40
    r.token_gone(2)
    assert deaths == [2] and r.live_ids() == [1]
    assert r.take_changes() == ([1, 2], [(2, 40)])
    assert r.join("supporter", 2).id == 2  # a dead slot may be joined again
    assert r.join("explorer", None).id == 0
    assert sorted(r.release_stale(-1.0)) == [0, 2]  # no token: the reservations go
    assert r.join("explorer", None).id == 0


def test_ctl_desk_pause_step_and_set():
    desk = CtlDesk(lambda p, v: None if p == "cycle" else "unknown parameter")
    assert desk.may_run()
    assert desk.handle({"cmd": "step", "n": 2}) == (False, "ctl step: the world is running; "
                                                          "pause it first")
    assert desk.handle({"cmd": "pause"}) == (True, None) and not desk.may_run()
    assert desk.handle({"cmd": "step", "n": 2})[0]
    assert [desk.may_run() for _ in range(3)] == [True, True, False]
    assert desk.handle({"cmd": "set", "param": "cycle", "value": 0.02})[0]
    assert not desk.handle({"cmd": "set", "param": "x", "value": 1})[0]
    assert desk.take_sets() == [("cycle", 0.02)]
    assert not desk.handle({"cmd": "launch"})[0] and not desk.handle([1])[0]
    assert desk.handle({"cmd": "resume"})[0] and desk.may_run()


@dataclasses.dataclass(frozen=True)
class Noise:
    sigma: float = 0.1
    on: bool = True


@dataclasses.dataclass(frozen=True)
class Sensors:
    noise: dict = dataclasses.field(default_factory=lambda: {"pressure": Noise()})
    beams: int = 5


def test_params_replace_by_path_with_checked_values():
    root = Sensors()
    new = replace_path(root, "noise.pressure.sigma", 0.5)
    assert new.noise["pressure"].sigma == 0.5 and root.noise["pressure"].sigma == 0.1
    assert replace_path(root, "beams", 7.0).beams == 7
    for path, value in (("noise.pressure.sigma", float("nan")), ("noise.pressure.sigma", "x"),
                        ("noise.pressure.on", 1), ("beams", 2.5), ("noise.temp.sigma", 1.0),
                        ("noise", 1.0), ("", 1.0), ("a." * 20, 1.0)):
        with pytest.raises(ParamError):
            replace_path(root, path, value)
    assert scalar_leaves(root, "sensors") == {"sensors.noise.pressure.sigma": 0.1,
                                              "sensors.noise.pressure.on": True,
                                              "sensors.beams": 5}


def test_ctl_client_requests_and_status_text():
    assert [parse_value(t) for t in ("true", "3", "0.05", "fast")] == [True, 3, 0.05, "fast"]
    assert build_request("step", ["4"]) == {"v": 1, "cmd": "step", "n": 4}
    assert build_request("set", ["cycle", "0.02"])["value"] == 0.02
    for cmd, args in (("set", ["x"]), ("pause", ["1"]), ("step", ["1", "2"])):
        with pytest.raises(ValueError):
            build_request(cmd, args)
    text = format_status({"tick": 5, "mode": "lockstep", "zeta": 1.5, "params": {"cycle": 0.01}})
    assert text.splitlines()[0].strip() == "tick: 5"
    assert "cycle = 0.01" in text
