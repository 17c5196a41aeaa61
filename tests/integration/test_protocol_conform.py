"""The conformance checker against real agent processes: a conforming one and broken ones."""

import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

AGENT = textwrap.dedent('''
    """A tiny agent speaking the SPEC directly (zenoh + msgpack), with optional defects."""
    import json, math, sys, threading, time
    import msgpack, zenoh

    endpoint, sim, defect = sys.argv[1], sys.argv[2], sys.argv[3]
    zenoh.init_log_from_env_or("error")
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    reply = None
    for _ in range(100):
        req = {"v": 1, "kind": "supporter", "lang": "python"}
        replies = list(session.get(f"shoal/{sim}/world/join", payload=msgpack.packb(req),
                                   timeout=2.0))
        if replies and replies[0].ok:
            reply = msgpack.unpackb(replies[0].ok.payload.to_bytes())
            break
        time.sleep(0.1)
    assert reply and reply["ok"], reply
    me = reply["id"]
    act_id = me + 1 if defect == "wrong_key" else me
    pub = session.declare_publisher(f"shoal/{sim}/act/{act_id}",
                                    congestion_control=zenoh.CongestionControl.BLOCK)
    done = threading.Event()
    clock = {"tick": reply["tick"]}  # the world's tick (SPEC: senses at most 1 past it)
    last = {"tick": -1}

    def finite(x):
        if isinstance(x, float):
            return math.isfinite(x)
        if isinstance(x, list):
            return all(finite(y) for y in x)
        return True

    def on_clock(sample):
        msg = msgpack.unpackb(sample.payload.to_bytes())
        if isinstance(msg, dict) and type(msg.get("tick")) is int \
                and clock["tick"] < msg["tick"] <= clock["tick"] + 8:
            clock["tick"] = msg["tick"]

    def believable(msg):
        return (isinstance(msg, dict) and msg.get("v") == 1 and msg.get("id") == me
                and type(msg.get("tick")) is int and last["tick"] < msg["tick"] <= clock["tick"] + 1
                and (msg["tick"] == last["tick"] + 1 or clock["tick"] >= last["tick"] + 2)
                and isinstance(msg.get("time"), float) and math.isfinite(msg["time"])
                and isinstance(msg.get("sensors"), dict)
                and all(finite(v) for v in msg["sensors"].values()))

    def on_sense(sample):
        try:
            msg = msgpack.unpackb(sample.payload.to_bytes())
        except Exception:
            return
        if defect != "trusting" and not believable(msg):
            return
        last["tick"] = msg["tick"]
        signal = msg["sensors"].get("signal_dir") or [[1.0, 0.0, 0.0]]
        act = {"v": 1, "id": me, "tick": msg["tick"], "thrust": list(signal[0]),
               "fins": [0.0, 0.0], "emit": False, "dock": -1}
        if defect == "nan":
            act["thrust"] = [math.nan, 0.0, 0.0]
        elif defect == "wrong_tick":
            act["tick"] = msg["tick"] + 1
        elif defect == "float_tick":
            act["tick"] = float(msg["tick"])
        pub.put(msgpack.packb(act))

    def on_error(sample):
        msgpack.unpackb(sample.payload.to_bytes())

    sub = session.declare_subscriber(f"shoal/{sim}/sense/{me}", on_sense)
    clk = session.declare_subscriber(f"shoal/{sim}/world/clock",
                                     zenoh.handlers.Callback(on_clock, indirect=False))
    err = session.declare_subscriber(f"shoal/{sim}/error/{me}", on_error)
    token = session.liveliness().declare_token(f"shoal/{sim}/alive/{me}")
    time.sleep(float(sys.argv[4]))
''')


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_pair(tmp_path, defect, ticks=8, agent_argv=None, hostile=False, agent_log=None,
             agent_env=None):
    """Run ``shoal conform`` against an agent; the checker's exit code and output.

    ``agent_log``, a list, gets the agent's own stdout and stderr appended; ``agent_env`` is
    the agent's environment (default: this one's).
    """
    script = tmp_path / "agent.py"
    script.write_text(AGENT)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    if agent_argv is None:
        agent_argv = [sys.executable, str(script), endpoint, "conformtest", defect, "30"]
    else:
        agent_argv = [a.replace("ENDPOINT", endpoint) for a in agent_argv]
    checker = subprocess.Popen(
        [sys.executable, "-m", "shoal.cli", "conform", "--sim", "conformtest", "--listen",
         endpoint, "--ticks", str(ticks), "--timeout", "15", "--tick-timeout", "1.5",
         *(["--hostile"] if hostile else [])],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    agent = subprocess.Popen(agent_argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=agent_env)
    try:
        out, err = checker.communicate(timeout=90)
    finally:
        agent.kill()
        agent_out, agent_err = agent.communicate()
        if agent_log is not None:
            agent_log.append(agent_out + agent_err)
        if checker.poll() is None:
            checker.kill()
    return checker.returncode, out + err


def test_a_conforming_agent_passes(tmp_path):
    code, out = run_pair(tmp_path, "none", hostile=True)
    assert code == 0, out
    assert "conforms: " in out and "FAIL" not in out
    assert "PASS  act: one arrives for every sense tick — 8/8 ticks answered" in out
    assert "PASS  token: alive/0 is declared after the join" in out
    assert "PASS  error/<id>: the agent keeps acting after an error message" in out


@pytest.mark.parametrize("kind", ["supporter", "explorer"])
def test_the_python_sdk_agents_conform(tmp_path, kind):
    code, out = run_pair(tmp_path, "none", ticks=10, agent_argv=[
        sys.executable, "-m", "shoal.cli", "agent", kind, "--sim", "conformtest",
        "--connect", "ENDPOINT", "--quiet"], hostile=True)
    assert code == 0, out
    assert "PASS  act: one arrives for every sense tick — 10/10 ticks answered" in out
    assert "PASS  hostile: forged and malformed messages are dropped" in out
    assert "FAIL" not in out


PINGS = ("PASS  sonar: acts with sonar_ping decode; each echo came on the sense after a ping, "
         "'no reading' (max_range) on the others — commanded from tick 0; 4 pings at ticks "
         "0, 3, 6, 9; 6 senses without a reading")
"""What the checker says of tests/sonar_pinger.py (and the Rust example pinger) over 10 ticks."""


def test_a_pinging_python_agent_gets_its_echoes_after_its_pings(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    code, out = run_pair(tmp_path, "none", ticks=10, agent_argv=[
        sys.executable, "-m", "shoal.cli", "agent", "supporter", "--behaviour",
        "sonar_pinger:Pinger", "--sim", "conformtest", "--connect", "ENDPOINT", "--quiet"],
        agent_env=env)
    assert code == 0, out
    assert PINGS in out, out
    assert "PASS  act: thrust, fins and sonar_steer within [-1, 1]" in out
    assert "FAIL" not in out and "WARN" not in out


def test_an_agent_that_never_pings_skips_the_sonar_check(tmp_path):
    code, out = run_pair(tmp_path, "none", ticks=4)
    assert code == 0, out
    assert "SKIP  sonar: acts with sonar_ping decode" in out
    assert "the agent never sent sonar_ping (optional: its sonar stays always on)" in out


@pytest.mark.parametrize(("defect", "failing"), [
    ("nan", "FAIL  act: every payload decodes per SPEC (act) — 4 of 4: act.thrust[0]"),
    ("wrong_tick", "FAIL  act: tick is the tick of the sense it answers"),
    ("float_tick", "FAIL  act: every payload decodes per SPEC (act) — 4 of 4: act.tick"),
    ("wrong_key", "FAIL  act: put on act/0, the assigned id"),
    ("trusting", "FAIL  hostile: forged and malformed messages are dropped"),
])
def test_a_broken_agent_fails_with_the_reason(tmp_path, defect, failing):
    code, out = run_pair(tmp_path, defect, ticks=4, hostile=defect == "trusting")
    assert code == 1, out
    assert "DOES NOT CONFORM" in out
    assert failing in out
