"""The router with the real world process: lockstep runs with the same seed deliver the same
frames, and in realtime a frame is delivered only once the world's clock reached its arrival.

Processes: ``shoal world`` (lockstep, a fixed number of ticks), ``shoal router``, and one agent
host (``test_router_support.py agents``) whose 11 agents take turns to broadcast an acoustic
frame every 25 ticks (frames do not overlap) and record every rx. The channel is harsh (Rician
fading, a high detection threshold, shadowing) so deliveries are a mix, not all-or-nothing.
"""

from __future__ import annotations

import json
import subprocess
import time

import msgpack
import pytest
import zenoh
from test_router_support import PYTHON, ROOT, free_port, start_router, stop_process, zenoh_config

pytestmark = pytest.mark.integration

TICKS = 300
CHANNEL = """[channel]
model = "acoustic"
[channel.acoustic]
sound_speed = 1500.0
rician_k = 0.5
threshold_db = 66.0
source_level_db = 170.0
shadowing_db = 15.0
"""


def scenario(tmp, sim: str) -> str:
    text = (ROOT / "scenarios" / "explorer_supporters.toml").read_text()
    text = text.replace('[channel]\nmodel = "acoustic"\n', CHANNEL)
    text = text.replace('name = "explorer_supporters"', f'name = "{sim}"')
    path = tmp / f"{sim}.toml"
    path.write_text(text)
    return str(path)


def world_up(endpoint: str, sim: str, world) -> None:
    session = zenoh.open(zenoh_config(endpoint))
    try:
        deadline = time.monotonic() + 60
        while True:
            for r in session.get(f"shoal/{sim}/world/ctl", timeout=1.0,
                                 payload=msgpack.packb({"v": 1, "cmd": "status"})):
                if r.ok is not None and msgpack.unpackb(r.ok.payload.to_bytes()).get("ok"):
                    return
            assert world.poll() is None, "the world exited"
            assert time.monotonic() < deadline, "the world never answered world/ctl"
            time.sleep(0.1)
    finally:
        session.close()


def run(tmp, sim: str, seed: int, mode: str = "lockstep") -> list:
    tmp.mkdir()
    path = scenario(tmp, sim)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    world = subprocess.Popen(
        [PYTHON, "-m", "shoal.cli", "world", path, "--listen", endpoint, "--sim", sim,
         "--ticks", str(TICKS), "--mode", mode, "--seed", str(seed), "--quiet"],
        stdout=open(tmp / "world.log", "w"), stderr=subprocess.STDOUT, cwd=str(ROOT),
    )  # fmt: skip
    router = agents = None
    try:
        world_up(endpoint, sim, world)
        router, _ = start_router(tmp, path, sim, endpoint)
        out = tmp / "rx.json"
        agents = subprocess.Popen(
            [PYTHON, str(ROOT / "tests" / "integration" / "test_router_support.py"), "agents",
             "--connect", endpoint, "--sim", sim, "--out", str(out),
             "--kinds", "explorer", *["supporter"] * 10],
            stdout=open(tmp / "agents.log", "w"), stderr=subprocess.STDOUT, cwd=str(ROOT),
        )  # fmt: skip
        assert world.wait(120) == 0, (tmp / "world.log").read_text()
        time.sleep(0.5)  # the last rx of the final ticks
        stop_process(agents)
        received = json.loads(out.read_text())
    finally:
        for proc in (agents, router, world):
            if proc is not None:
                stop_process(proc)
    # frames decided well before the world stopped (the last ones may still be in flight)
    return sorted(tuple(r) for r in received if r[4] < (TICKS - 30) * 0.01)


def test_realtime_delivery_waits_for_the_simulated_clock(tmp_path):
    received = run(tmp_path / "rt", "rwrt", 42, mode="realtime")
    assert len(received) > 20
    for _dst, _src, _frame, _data, time_rx, time_sent, *_, seen in received:
        # 40 bits of payload + 32 of overhead at 1 kbit/s, plus the time of flight
        assert time_rx >= time_sent + 0.072
        # the rx came only once the world's clock had reached its arrival (one tick of slack
        # for sense and rx racing each other to the agent)
        assert seen >= time_rx - 0.0101


def test_two_lockstep_runs_with_the_same_seed_deliver_the_same_frames(tmp_path):
    first = [r[:-1] for r in run(tmp_path / "a", "rwa", 42)]  # without the agents' clock
    second = [r[:-1] for r in run(tmp_path / "b", "rwb", 42)]
    assert len(first) > 20
    assert first == second
    # a harsh channel: not every broadcast reaches every agent
    sent = 10 * ((TICKS - 30) // 25)
    assert len(first) < sent
