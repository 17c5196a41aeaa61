"""Units for the SDK's runner path: Action encoding, the per-sense path, behaviour loading."""

import io
import textwrap

import msgpack
import pytest

from shoal.agents.behaviour import Action, AgentInfo, Behaviour, Tx
from shoal.agents.cli import behaviour_for, load_behaviour, parse_params
from shoal.agents.runner import AgentError, AgentHost, AgentSpec
from shoal.agents.slot import Slot
from shoal.protocol import decode, encode
from shoal.protocol.ticks import TickFollower


class FakePublisher:
    """Records payloads (a pure unit: no Zenoh involved)."""

    def __init__(self):
        self.sent = []

    def put(self, data):
        self.sent.append(data)


def info(**params):
    return AgentInfo(id=4, kind="supporter", sim="t", pos=(0.0, 0.0, -5.0), heading=0.0,
                     dt=0.01, tick=0, mode="lockstep", sensors=("pressure",), params=params)


def host_with(behaviour, *, eval_every=0.0, messages=False):
    host = AgentHost(session=None, sim="t",
                     specs=[AgentSpec(kind="supporter", behaviour=lambda: behaviour)])
    behaviour.bind(info())
    slot = Slot(info(), behaviour)
    slot.act_pub = FakePublisher()
    if eval_every:
        slot.eval_pub, slot.eval_every = FakePublisher(), eval_every
    if messages:
        slot.tx_pub = FakePublisher()
    return host, slot


def sense(tick, **sensors):
    return encode("sense", {"id": 4, "tick": tick, "time": tick * 0.01,
                            "sensors": sensors or {"pressure": 5.0}})


class Echo(Behaviour):
    def setup(self, info):
        self.seen = []

    def act(self, reading):
        self.seen.append(reading.tick)
        return Action(thrust=(0.5, -0.25, 2.0), fins=(0.1, 0.0), emit=True)

    def evaluate(self):
        return {"ticks": len(self.seen), "state": "ok"}

    def messages(self):
        return [Tx(data=b"hi", dst=2)]


def test_action_message_is_a_valid_act_with_values_clipped():
    msg = Action(thrust=(0.5, float("nan"), 3.0), fins=(-2.0, 0.25), emit=False, dock=7).message(
        3, 10)
    assert list(msg) == ["v", "id", "tick", "thrust", "fins", "emit", "dock"]
    assert msg["thrust"] == [0.5, 0.0, 1.0] and msg["fins"] == [-1.0, 0.25]
    assert decode("act", msgpack.packb(msg)) == msg


def test_tool_switches_are_sent_only_when_on_and_decode():
    msg = Action(thrust=(0.0, 0.0, 0.5), skim=True, disperse=True).message(2, 5)
    assert list(msg) == ["v", "id", "tick", "thrust", "skim", "disperse"]
    assert decode("act", msgpack.packb(msg)) == msg
    assert "skim" not in Action(skim=False).message(2, 5)
    assert Action(skim=True) != Action() and Action(disperse=True) == Action(disperse=True)


def test_default_action_sends_zero_thrust_only():
    assert Action().message(0, 1) == {"v": 1, "id": 0, "tick": 1, "thrust": [0.0, 0.0, 0.0]}


def test_each_sense_gets_one_act_with_its_tick():
    behaviour = Echo()
    host, slot = host_with(behaviour)
    for tick in (0, 1, 2):
        host.handle_sense(slot, sense(tick))
    acts = [decode("act", d) for d in slot.act_pub.sent]
    assert [a["tick"] for a in acts] == [0, 1, 2]
    assert all(a["id"] == 4 and a["thrust"] == [0.5, -0.25, 1.0] and a["emit"] for a in acts)


def test_a_repeated_or_old_sense_is_not_acted_on_twice():
    behaviour = Echo()
    host, slot = host_with(behaviour)
    for tick in (5, 5, 4, 6):
        host.handle_sense(slot, sense(tick))
    assert behaviour.seen == [5, 6]
    assert len(slot.act_pub.sent) == 2


def test_a_bad_sense_is_dropped_and_counted_never_acted_on():
    behaviour = Echo()
    host, slot = host_with(behaviour)
    host.out = io.StringIO()
    host.clock = TickFollower(1000, start=0)
    bad = [msgpack.packb({"v": 2, "id": 4, "tick": 0, "time": 0.0, "sensors": {}}),
           msgpack.packb(7),  # once an AttributeError that stopped the agent
           b"\xc1 not msgpack",
           msgpack.packb({"v": 1, "id": 5, "tick": 0, "time": 0.0, "sensors": {}}),
           msgpack.packb({"v": 1, "id": 4, "tick": 0, "time": float("nan"), "sensors": {}}),
           sense(2**62),  # far past the world's clock: once made every real sense "old"
           sense(2)]  # the clock says 0: at most SENSE_AHEAD = 1 past it
    for data in bad:
        host.handle_sense(slot, data)
    assert behaviour.seen == [] and slot.act_pub.sent == []
    assert host.dropped == {"sense": len(bad)}
    host.handle_sense(slot, sense(0))
    assert host.clock.check(1) is None  # the world's clock of tick 0 comes after its sense...
    host.handle_sense(slot, sense(2))  # ...so a sense of tick 2 now skips the coming one
    host.handle_sense(slot, sense(1))
    assert behaviour.seen == [0, 1]
    assert host.dropped == {"sense": len(bad) + 1}
    assert host.clock.check(9) is None
    host.handle_sense(slot, sense(8))  # the clock moved on without this agent: it catches up
    assert behaviour.seen == [0, 1, 8]
    printed = host.out.getvalue()
    assert "sense.v: unsupported protocol version 2" in printed
    assert "sense: expected a map" in printed


def test_eval_reports_follow_the_interval_in_simulated_time():
    host, slot = host_with(Echo(), eval_every=0.05)
    for tick in range(12):  # t = 0.00 .. 0.11 s
        host.handle_sense(slot, sense(tick))
    reports = [decode("eval", d) for d in slot.eval_pub.sent]
    assert [r["tick"] for r in reports] == [0, 5, 10]
    assert reports[-1]["params"] == {"ticks": 11, "state": "ok"}


def test_messages_go_out_as_tx_frames():
    host, slot = host_with(Echo(), messages=True)
    host.handle_sense(slot, sense(0))
    host.handle_sense(slot, sense(1))
    frames = [decode("tx", d) for d in slot.tx_pub.sent]
    assert [(f["frame"], f["dst"], f["data"], f["medium"]) for f in frames] == [
        (1, 2, b"hi", "acoustic"), (2, 2, b"hi", "acoustic")]


def test_load_behaviour_names_what_is_wrong(tmp_path, monkeypatch):
    with pytest.raises(AgentError, match="module:Class"):
        load_behaviour("nocolon")
    with pytest.raises(AgentError, match="cannot import no_such_mod"):
        load_behaviour("no_such_mod:X")
    with pytest.raises(AgentError, match="not a class"):
        load_behaviour("shoal.agents.navigation:norm")
    with pytest.raises(AgentError, match="no packaged behaviour"):
        behaviour_for("glider", None)
    assert behaviour_for("supporter", None).__name__ == "Supporter"
    with pytest.raises(AgentError, match="--params"):
        parse_params("[1, 2]")


def test_the_documented_example_behaviour_runs(tmp_path, monkeypatch):
    """docs/runtime.md's Diver, loaded the way `shoal agent --behaviour` loads it."""
    (tmp_path / "mydiver.py").write_text(textwrap.dedent('''
        from shoal.agents import Action, Behaviour
        from shoal.agents.navigation import depth_from_pressure


        class Diver(Behaviour):
            def setup(self, info):
                self.target = float(info.params.get("depth", 20.0))
                self.error = 0.0

            def act(self, reading):
                depth = depth_from_pressure(reading.get("pressure", 0.0))
                self.error = depth - self.target
                up = max(-1.0, min(1.0, 0.3 * self.error))
                return Action(thrust=(0.5, 0.0, up), fins=(0.4, 0.0))

            def evaluate(self):
                return {"depth_error": self.error}
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    diver = load_behaviour("mydiver:Diver")()
    host, slot = host_with(diver)
    host.handle_sense(slot, sense(0, pressure=5.0))
    act = decode("act", slot.act_pub.sent[0])
    assert act["thrust"][2] == -1.0  # 15 m too shallow: full down thrust
