"""Bad input on every inbound key of the world: it keeps ticking, answers, and stays finite."""

from __future__ import annotations

import math
import time

import msgpack
import numpy as np
import pytest
from test_runtime_world import N, Run

pytestmark = pytest.mark.integration

NAN = float("nan")
INF = float("inf")
SIGMA = "sensors.noise.pressure.sigma"


def _get(session, key, payload=None, timeout=3.0):
    out = []
    for reply in session.get(key, payload=payload, timeout=timeout):
        if reply.ok:
            out.append(("ok", str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
        else:
            out.append(("err", None, reply.err.payload.to_bytes()))
    return out


def test_bad_input_on_every_inbound_key(tmp_path):
    (tmp_path / "r").mkdir()
    run = Run(tmp_path / "r", 10**9, [[0], list(range(1, N))])
    try:
        w = run.watcher
        s, p = w.session, w.prefix
        assert w.wait_for(lambda w: w.clocks and w.clocks[-1]["tick"] >= 20, 60)

        def tick() -> int:
            return w.last_tick()

        bad_acts = [
            b"\x00\xffnot msgpack at all",
            msgpack.packb([1, 2, 3]),
            msgpack.packb({"v": 1, "id": 5, "tick": tick()}),  # act/3 carrying id 5
            msgpack.packb({"v": 1, "id": 3, "tick": tick(), "thrust": [NAN, 0.0, 0.0]}),
            msgpack.packb({"v": 1, "id": 3, "tick": tick(), "thrust": [INF, 0.0, 0.0]}),
            msgpack.packb({"v": 1, "id": 3, "tick": tick(), "thrust": "full ahead"}),
            msgpack.packb({"v": 1, "id": 3, "tick": tick(), "fins": [1.0] * 100_000}),
            msgpack.packb({"v": "one", "id": 3, "tick": 0}),
            msgpack.packb({"v": 1, "id": 3, "tick": -4}),
            msgpack.packb({"v": 1, "id": 3, "tick": 10**12}),  # far in the future
            b"\x93" * 2_000_000,
        ]
        # an out-of-range value for the tick being collected: paused, so it cannot be late
        assert w.ctl({"cmd": "pause"})["ok"]
        # the pause takes effect at the next cycle boundary: wait until the tick stands still
        paused_at = -1
        while (tick_now := w.ctl({"cmd": "status"})["status"]["tick"]) != paused_at:
            paused_at = tick_now
            time.sleep(0.2)
        s.put(f"{p}/act/3", msgpack.packb({"v": 1, "id": 3, "tick": paused_at,
                                           "thrust": [3.0, 0.0, 0.0]}))
        assert w.wait_for(lambda w: len(w.errors[3]) == 1, 5)
        assert w.ctl({"cmd": "resume"})["ok"]
        # the next replies to agent 3 come in later ticks (one reply per agent per tick)
        assert w.wait_for(lambda w: w.clocks[-1]["tick"] > paused_at + 2, 10)
        for payload in bad_acts:
            s.put(f"{p}/act/3", payload)
            time.sleep(0.03)  # several cycles apart: below the per-cycle reply limit
        s.put(f"{p}/act/3", msgpack.packb({"v": 1, "id": 3, "tick": 1}))  # late: no error
        no_id = ["act/999", "act/abc", "act/-1", "act/00x"]
        for key in no_id:
            s.put(f"{p}/{key}", msgpack.packb({"v": 1, "id": 999, "tick": 0}))
        # a flood on one agent's key: the replies are rate-limited, the world keeps going
        junk = b"\xc1" * 50
        for _ in range(3000):
            s.put(f"{p}/act/7", junk)

        joins = [b"\xc1garbage", msgpack.packb({"v": 1, "kind": "kraken"}),
                 msgpack.packb({"v": 1, "kind": "supporter", "id": 999}),
                 msgpack.packb({"v": 1, "kind": "supporter", "id": 3}),
                 msgpack.packb({"v": 1, "kind": ["supporter"]}), None]
        for payload in joins:
            replies = _get(s, f"{p}/world/join", payload)
            assert len(replies) == 1
            status, _, data = replies[0]
            assert status == "ok"
            msg = msgpack.unpackb(data)
            assert msg["ok"] is False and msg["error"]

        ctls = [b"\xc1", msgpack.packb({"v": 1, "cmd": "explode"}),
                msgpack.packb({"v": 1, "cmd": "set", "param": "cycle", "value": INF}),
                msgpack.packb({"v": 1, "cmd": "set", "param": SIGMA, "value": NAN}),
                msgpack.packb({"v": 1, "cmd": "set", "param": SIGMA, "value": "x"}),
                msgpack.packb({"v": 1, "cmd": "step", "n": -3}),
                msgpack.packb({"v": 1, "cmd": "set", "param": "x" * 5000, "value": 1}), None]
        for payload in ctls:
            replies = _get(s, f"{p}/world/ctl", payload)
            assert len(replies) == 1
            msg = msgpack.unpackb(replies[0][2])
            assert msg["ok"] is False and msg["error"], msg

        for key in ("sense/999", "sense/abc"):
            replies = _get(s, f"{p}/{key}", b"\xc1")
            assert [r[0] for r in replies] == ["err"]
        replies = _get(s, f"{p}/sense/3", b"\xc1junk")
        assert [r[0] for r in replies] == ["ok"]
        assert msgpack.unpackb(replies[0][2])["id"] == 3
        assert len(_get(s, f"{p}/sense/*")) == N

        t_after = tick()
        assert w.wait_for(lambda w: w.clocks[-1]["tick"] >= t_after + 200, 30), "world stalled"
        status = w.ctl({"cmd": "status"})["status"]
        assert w.ctl({"cmd": "stop"})["ok"]
        assert run.wait_world(20) == 0
        time.sleep(0.3)

        with w.lock:
            errors3 = list(w.errors[3])
            errors7 = list(w.errors[7])
            events = list(w.events)
            states = list(w.states)
        reasons = " | ".join(e["reason"] for e in errors3)
        assert len(errors3) == len(bad_acts) + 1, reasons
        for needle in ("MessagePack", "expected a map", "does not match", "finite",
                       "thrust", "version", "tick", "ahead", "exceed"):
            assert needle in reasons, needle
        assert "clipped" in errors3[0]["reason"]  # out of range: applied, clipped, reported
        assert all(e["id"] == 3 and e["key"].endswith("act/3") for e in errors3)
        assert any(e["type"] == "clip" and e["id"] == 3 for e in events)
        assert any(e["type"] == "late" and e["id"] == 3 and e["tick"] == 1 for e in events)
        assert 0 < len(errors7) < 3000  # rate-limited
        without_id = [e for e in events if e["type"] == "rejected" and "id" not in e]
        keys = " ".join(e["key"] for e in without_id)
        for key in no_id + ["world/join", "world/ctl"] + ["sense/999"]:
            assert key in keys, key
        assert status["rejected"] >= len(bad_acts) + len(no_id) + 3000
        for st in states:
            for name in ("pos", "vel", "heading", "battery"):
                assert np.isfinite(np.frombuffer(st[name], "<f8")).all()
        assert not [e for e in events if e["type"] == "death"]
        assert all(math.isfinite(c["time"]) for c in w.clocks)
    finally:
        run.close()
