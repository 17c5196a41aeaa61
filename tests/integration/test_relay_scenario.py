"""The packaged ``relay`` scenario: readings cross the acoustic channel hop by hop to the gateway.

Real processes (``shoal run relay``); a test peer listens to the gateway's ``eval/0`` reports.
"""

from __future__ import annotations

import json
import re

import msgpack
import pytest
import zenoh
from launcher_support import LauncherProcess

pytestmark = pytest.mark.integration


def test_the_far_nodes_readings_reach_the_gateway_through_relays(tmp_path):
    run = LauncherProcess(["relay", "--ticks", "3000", "--no-analyzer"], tmp_path)
    state = run.wait_run_state("relay", timeout=300)
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([state["endpoint"]]))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    zenoh.init_log_from_env_or("error")
    session = zenoh.open(conf)
    reports: list[dict] = []
    sub = session.declare_subscriber(
        "shoal/relay/eval/0", lambda s: reports.append(msgpack.unpackb(s.payload.to_bytes())))
    try:
        code = run.wait(600)
    finally:
        sub.undeclare()
        session.close()
    out = "\n".join(run.lines)
    assert code == 0, out + run.stderr
    delivered = int(re.search(r"messages: (\d+) delivered", out).group(1))
    assert delivered > 0
    assert reports, "the gateway sent no eval reports"
    last = reports[-1]["params"]
    # a frame carries a few tens of metres: reports from the far half of the 128 m line can
    # only have come through relays (the channel's losses vary with the frames' timing)
    assert last["origins"] >= 6, last
    assert last["max_hops"] >= 3, last
