"""The router process with real Zenoh peers in separate OS processes (loopback, no multicast).

A world-like publisher (``test_router_support.py``, its own process) serves ``world/terrain``
and publishes ``world/state``/``world/clock`` tick by tick as the test says; the real
``shoal router`` process carries frames that this test process puts on ``tx/<id>``, and the
test listens on ``rx/*``, ``error/*`` and ``router/events``.
"""

from __future__ import annotations

import threading
import time

import msgpack
import numpy as np
import pytest
import zenoh
from test_router_support import StubWorld, start_router, stop_process, write_scenario, zenoh_config

from shoal import protocol
from shoal.protocol import keys

pytestmark = pytest.mark.integration


class Bus:
    """This test's own Zenoh peer: puts tx, collects rx, errors and router events."""

    def __init__(self, sim: str, endpoint: str) -> None:
        zenoh.init_log_from_env_or("error")
        self.sim = sim
        self.session = zenoh.open(zenoh_config(endpoint))
        self.lock = threading.Lock()
        self.rx: list[dict] = []
        self.errors: list[dict] = []
        self.events: list[dict] = []
        self.world_events: list[dict] = []
        self.subs = [
            self.session.declare_subscriber(keys.rx_wildcard(sim), self._collect(self.rx, "rx")),
            self.session.declare_subscriber(keys.error_wildcard(sim),
                                            self._collect(self.errors, "error")),
            self.session.declare_subscriber(f"shoal/{sim}/router/events",
                                            self._collect(self.events, "events")),
            self.session.declare_subscriber(f"shoal/{sim}/world/events",
                                            self._collect(self.world_events, "events")),
        ]  # fmt: skip

    def _collect(self, into: list, kind: str):
        def callback(sample):
            msg = protocol.decode(kind, sample.payload.to_bytes())
            with self.lock:
                into.append(msg)

        return callback

    def put(self, src: int, payload: bytes, key_id: int | None = None) -> None:
        key = keys.tx(self.sim, src if key_id is None else key_id)
        self.session.put(key, payload, encoding=protocol.ENCODING)

    def send(self, src: int, frame: int, medium: str, dst: int, data: bytes,
             tick: int | None = None) -> None:
        msg = {"v": 1, "id": src, "frame": frame, "medium": medium, "dst": dst, "data": data}
        if tick is not None:
            msg["tick"] = tick
        self.put(src, msgpack.packb(msg, use_bin_type=True))

    def stats(self) -> dict | None:
        for reply in self.session.get(f"shoal/{self.sim}/router/stats", timeout=2.0):
            if reply.ok is not None:
                return msgpack.unpackb(reply.ok.payload.to_bytes())
        return None

    def wait_for(self, what, count: int, timeout: float = 20.0) -> list:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if len(what) >= count:
                    return list(what)
            time.sleep(0.02)
        with self.lock:
            return list(what)

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()


class Setup:
    """Stub world + router + bus for one scenario; waits until the router tracks the ticks."""

    def __init__(self, tmp, sim, heights, spacing, pos, channel, seed=7):
        self.world = StubWorld(tmp, sim, heights, spacing, pos)
        scenario = write_scenario(tmp / f"{sim}.toml", sim, len(pos), channel, seed=seed)
        self.bus = Bus(sim, self.world.endpoint)
        self.router, self.log = start_router(tmp, scenario, sim, self.world.endpoint)
        deadline = time.monotonic() + 30
        while True:  # routes in place both ways: the router answers and follows the clock
            self.world.step()
            stats = self.bus.stats()
            if stats is not None and stats["tick"] == self.world.tick:
                break
            assert time.monotonic() < deadline, self.log.read_text()
            time.sleep(0.1)

    def wait_router(self, field: str, count: int) -> None:
        """Wait until the router has counted ``count`` accepted or rejected frames."""
        deadline = time.monotonic() + 20
        while self.bus.stats()[field] < count:
            assert time.monotonic() < deadline, f"router {field} stayed below {count}"
            time.sleep(0.02)

    def step_and_settle(self, k: int) -> None:
        """Step ``k`` ticks and wait until the router has handled them."""
        self.world.step(k)
        deadline = time.monotonic() + 20
        while self.bus.stats()["tick"] != self.world.tick:
            assert time.monotonic() < deadline
            time.sleep(0.02)

    def close(self):
        code = stop_process(self.router)
        self.bus.close()
        self.world.close()
        return code


@pytest.fixture
def setups():
    made = []
    yield lambda *a, **k: made.append(Setup(*a, **k)) or made[-1]
    for s in made:
        s.close()


def ridge_heights():
    x = np.arange(201.0)
    return np.tile(np.where(np.abs(x - 100.0) < 3.0, -5.0, -30.0), (101, 1))


RIDGE_CHANNEL = """
[channel]
model = "acoustic+optical"
[channel.acoustic]
sound_speed = 1500.0
shadowing_db = 20.0
[channel.optical]
water_type = "clear_ocean"
"""


def test_ridge_blocks_optical_and_attenuates_acoustic_until_in_view(tmp_path, setups):
    pos = np.array([[90.0, 50.0, -25.0], [110.0, 50.0, -25.0]])
    s = setups(tmp_path, "rridge", ridge_heights(), 1.0, pos, RIDGE_CHANNEL)
    t = s.world.tick
    s.bus.send(0, 0, "acoustic", 1, b"hello", tick=t)
    s.bus.send(0, 1, "optical", 1, b"hello", tick=t)
    # the frames come on the bus's link, the states on the world's: wait until the router has
    # the frames, or a frame handled after the last state of the 20 waits for a 21st forever
    s.wait_router("accepted", 2)
    s.step_and_settle(20)  # 0.2 s: 20 m takes 13 ms plus 72 bits at 1 kbit/s
    behind = s.bus.wait_for(s.bus.rx, 1)
    assert [(m["medium"], m["frame"]) for m in behind] == [("acoustic", 0)]
    stats = s.bus.stats()
    counts = dict(zip(stats["outcomes"], np.frombuffer(stats["counts"], "<i8"), strict=True))
    assert counts["delivered"] == 1 and counts["no_line_of_sight"] == 1

    # over the ridge's crest (-5 m) the path is clear: light gets through, sound unshadowed
    s.world.command(pos=[[90.0, 50.0, -2.0], [110.0, 50.0, -2.0]])
    s.step_and_settle(1)  # the new positions are in world/state from this tick on
    t = s.world.tick
    s.bus.send(0, 2, "acoustic", 1, b"hello", tick=t)
    s.bus.send(0, 3, "optical", 1, b"hello", tick=t)
    s.wait_router("accepted", 4)
    s.step_and_settle(20)
    rx = s.bus.wait_for(s.bus.rx, 3)
    by_frame = {m["frame"]: m for m in rx}
    assert sorted(by_frame) == [0, 2, 3]
    assert by_frame[3]["medium"] == "optical" and by_frame[3]["snr_db"] > 0
    assert by_frame[2]["snr_db"] - by_frame[0]["snr_db"] == pytest.approx(20.0, abs=1e-6)
    assert by_frame[2]["level_db"] - by_frame[0]["level_db"] == pytest.approx(20.0, abs=1e-6)
    assert all(m["src"] == 0 and m["id"] == 1 and not m["corrupted"] for m in rx)


def test_frame_at_3km_arrives_2s_of_simulated_time_later(tmp_path, setups):
    heights = np.full((33, 33), -100.0)  # 4 km x 4 km, flat
    pos = np.array([[200.0, 200.0, -50.0], [3200.0, 200.0, -50.0]])
    channel = '[channel]\nmodel = "acoustic"\nsound_speed = 1500.0\nbit_rate = 1000.0\n'
    s = setups(tmp_path, "r3km", heights, 125.0, pos, channel)
    t0 = s.world.tick
    s.bus.send(0, 5, "acoustic", -1, b"ping", tick=t0)
    s.wait_router("accepted", 1)  # in before the states of the steps below
    sent = t0 * 0.01
    duration = (32 + 32) / 1000.0
    s.step_and_settle(int(round((2.0 + duration) / 0.01)) - 2)  # the clock is short of arrival
    time.sleep(0.3)
    assert s.bus.rx == []
    s.step_and_settle(5)
    (rx,) = s.bus.wait_for(s.bus.rx, 1)
    assert rx["time_sent"] == pytest.approx(sent)
    assert rx["time"] - rx["time_sent"] - duration == pytest.approx(2.0, abs=1e-9)
    assert rx["data"] == b"ping" and rx["src"] == 0 and rx["id"] == 1
    assert rx["time"] <= s.world.time


def test_bad_input_gets_reasons_and_the_router_keeps_going(tmp_path, setups):
    heights = np.full((9, 9), -100.0)
    pos = np.array([[10.0, 10.0, -50.0], [60.0, 10.0, -50.0]])
    channel = '[channel]\nmodel = "acoustic"\nsound_speed = 1500.0\nmax_frame_bytes = 16\n'
    s = setups(tmp_path, "rbad", heights, 10.0, pos, channel)

    def tx(**kw):
        msg = {"v": 1, "id": 0, "frame": 0, "medium": "acoustic", "dst": 1, "data": b"x"}
        msg.update(kw)
        return msgpack.packb(msg, use_bin_type=True)

    bad = [
        (b"\xc1 not msgpack", "tx:"),
        (tx(data=b"y" * 17), "tx.data"),
        (tx(medium="optical"), "tx.medium"),
        (tx(medium="radio"), "tx.medium"),
        (tx(dst=5), "tx.dst"),
        (tx(dst=0), "tx.dst"),
        (tx(id=1), "tx.id"),
        (tx(data=b"z" * 9000), "tx: 9"),
        (msgpack.packb([1, 2, 3]), "tx: expected a map"),
        (tx(frame=-3), "tx.frame"),
    ]
    for k, (payload, _) in enumerate(bad):
        s.bus.put(0, payload)
        s.wait_router("rejected", k + 1)
        s.step_and_settle(1)  # one error per agent per tick (SPEC §6)
    errors = s.bus.wait_for(s.bus.errors, len(bad))
    assert len(errors) == len(bad)
    for err, (_, reason) in zip(errors, bad, strict=True):
        assert err["id"] == 0 and err["key"].endswith("/tx/0")
        assert err["reason"].startswith(reason), err["reason"]
    s.bus.put(0, b"junk", key_id=None)
    s.bus.session.put(f"shoal/{s.bus.sim}/tx/abc", b"junk")  # no id: an event, no error reply
    s.bus.send(0, 9, "acoustic", 1, b"still here", tick=s.world.tick)
    s.wait_router("accepted", 1)
    s.step_and_settle(20)
    rx = s.bus.wait_for(s.bus.rx, 1)
    assert [m["data"] for m in rx] == [b"still here"]
    assert s.router.poll() is None
    deadline = time.monotonic() + 20
    while True:  # the router's events for this tick may trail its rx
        with s.bus.lock:
            events = [e for m in s.bus.events for e in m["events"]]
        rejected = [e for e in events if e["type"] == "rejected"]
        delivered = any(e["type"] == "links" and e["delivered"] == 1 for e in events)
        if (len(rejected) >= len(bad) + 2 and delivered) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert len(rejected) >= len(bad) + 1
    assert any(e["key"].endswith("/tx/abc") and "id" not in e for e in rejected)
    assert any(e["type"] == "links" and e["delivered"] == 1 for e in events)
    deadline = time.monotonic() + 10
    while True:  # the same counts are visible on world/events, tagged as the router's
        with s.bus.lock:
            on_world = [e for m in s.bus.world_events for e in m["events"]]
        if any(e["type"] == "links" for e in on_world) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert any(e["type"] == "links" and e["source"] == "router" for e in on_world)
    assert any(e["type"] == "rejected" and e["source"] == "router" for e in on_world)


def _run_swarm(tmp_path, sim, seed, order_seed):
    rng = np.random.default_rng(0)
    heights = np.tile(np.where(np.abs(np.arange(65.0) - 32) < 2, -20.0, -60.0), (65, 1))
    pos = np.column_stack([rng.uniform(100, 6300, (8, 2)), rng.uniform(-55, -10, 8)])
    channel = ('[channel]\nmodel = "acoustic"\nsound_speed = 1500.0\nrician_k = 1.0\n'
               'threshold_db = 12.0\nshadowing_db = 10.0\ndeliver_corrupted = true\n'
               'bit_rate = 2000.0\n')
    s = Setup(tmp_path, sim, heights, 100.0, pos, channel, seed=seed)
    try:
        order = np.random.default_rng(order_seed)
        t0 = s.world.tick  # the warm-up took a varying number of ticks: times relative to t0
        frames = [(src, f) for f in range(4) for src in range(8)]
        for f in range(4):
            t = s.world.tick
            batch = [fr for fr in frames if fr[1] == f]
            for i in order.permutation(len(batch)):
                src, frame = batch[i]
                s.bus.send(int(src), frame, "acoustic", -1, bytes([src, frame]) * 8, tick=t)
            s.wait_router("accepted", 8 * (f + 1))
            s.step_and_settle(50)
        s.step_and_settle(600)
        deadline = time.monotonic() + 10
        total = None
        while time.monotonic() < deadline:  # all decisions are in the stats; wait for the rx
            stats = s.bus.stats()
            counts = np.frombuffer(stats["counts"], "<i8").reshape(-1, len(stats["outcomes"]))
            total = int(counts[:, :2].sum())
            if len(s.bus.rx) >= total:
                break
            time.sleep(0.05)
        rx = sorted((m["id"], m["src"], m["frame"], m["data"], round(m["time"] - t0 * 0.01, 9),
                     round(m["time_sent"] - t0 * 0.01, 9), m["snr_db"], m["corrupted"])
                    for m in s.bus.rx)
        return rx, counts.sum(axis=0)
    finally:
        s.close()


def test_same_seed_delivers_exactly_the_same_frames(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "c").mkdir()
    first, counts = _run_swarm(tmp_path / "a", "rdeta", 7, order_seed=1)
    second, _ = _run_swarm(tmp_path / "b", "rdetb", 7, order_seed=2)  # other arrival order
    other, _ = _run_swarm(tmp_path / "c", "rdetc", 8, order_seed=1)
    assert first == second
    assert len(first) > 0 and counts.sum() == 4 * 8 * 7  # every broadcast link decided once
    assert np.count_nonzero(counts) >= 2  # a mix of outcomes, not all delivered
    assert first != other  # the draws do depend on the seed
