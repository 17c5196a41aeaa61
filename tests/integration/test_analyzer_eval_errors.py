"""The analyzer answers a refused ``eval/<id>`` on ``error/<id>``, as the world answers acts."""

from __future__ import annotations

import time

import msgpack
import pytest
from test_analyzer_support import Run

from shoal.bus.net import NetworkOptions, open_session

pytestmark = pytest.mark.integration


def test_a_malformed_eval_is_answered_on_error_with_the_field(tmp_path):
    run = Run(tmp_path, "an_eval")
    session = None
    try:
        run.world(100000)
        # on a fresh clone the world compiles its kernels first (minutes on a busy machine):
        # the 30 s below are for the analyzer's answers, not for that
        run.wait_line("world", "waiting for joins", timeout=600)
        run.analyzer("--no-log")
        session = open_session(NetworkOptions(sim=run.sim, connect=(run.endpoint,)))
        answers: list[dict] = []
        sub = session.declare_subscriber(
            "shoal/an_eval/error/*",
            lambda sample: answers.append(msgpack.unpackb(sample.payload.to_bytes())))
        bad = {"v": 1, "id": 5, "tick": 0, "params": {"range": float("nan")}}
        wrong_id = {"v": 1, "id": 6, "tick": 0, "params": {"range": 1.0}}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len({a["id"] for a in answers}) < 2:
            session.put("shoal/an_eval/eval/5", msgpack.packb(bad))
            session.put("shoal/an_eval/eval/7", msgpack.packb(wrong_id))
            time.sleep(0.3)
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
        run.stop()
    by_id = {a["id"]: a for a in answers}
    assert by_id[5]["reason"].startswith("eval.params.range: expected a finite number")
    assert by_id[5]["key"] == "shoal/an_eval/eval/5"
    assert by_id[7]["reason"] == "eval.id: 6 does not match the key's id 7"
