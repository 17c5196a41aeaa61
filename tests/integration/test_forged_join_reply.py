"""A forged join reply (any peer may answer a query) is refused by both SDKs with a clear error.

A fake world answers every ``world/join`` with a reply that fails the SDK's join-reply checks
(another slot than the one asked for, or required fields missing); the real agent, Python or
Rust, must drop each one naming why, never declare its token, and give up at its join timeout
saying that the answers it had were refused.
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from launcher_support import free_port
from rust_support import rust_binary

pytestmark = pytest.mark.integration

SIM = "forgedjoin"

FAKE_WORLD = r'''
import sys, time, msgpack, zenoh
endpoint, sim, forgery = sys.argv[1:4]
config = zenoh.Config()
config.insert_json5("listen/endpoints", f'["{endpoint}"]')
config.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(config)
reply = {"v": 1, "ok": True, "id": 3, "kind": "supporter", "sim": sim, "pos": [0.0, 0.0, -5.0],
         "heading": 0.0, "dt": 0.01, "tick": 0, "mode": "lockstep", "sensors": []}
if forgery == "wrong_id":
    reply["id"] = 4
elif forgery == "missing_fields":
    reply = {"v": 1, "ok": True, "id": 3}
answered = [0]
def on_join(query):
    answered[0] += 1
    query.reply(query.key_expr, msgpack.packb(reply), encoding="application/msgpack")
queryable = session.declare_queryable(f"shoal/{sim}/world/join", on_join)
tokens = []
watch = session.liveliness().declare_subscriber(
    f"shoal/{sim}/alive/**", lambda sample: tokens.append(str(sample.key_expr)))
print("ready", flush=True)
sys.stdin.read()  # until the test closes our stdin
print(f"answered {answered[0]} tokens {tokens}", flush=True)
import os
os._exit(0)  # no teardown: the agent is gone, nothing is left to flush
'''


def agent_argv(language: str, endpoint: str) -> list[str]:
    flags = ["--id", "3", "--sim", SIM, "--connect", endpoint, "--join-timeout", "3"]
    if language == "rust":
        return [str(rust_binary("shoal-supporter")), *flags]
    return [sys.executable, "-m", "shoal.cli", "agent", "supporter", *flags]


def run_against_fake_world(tmp_path, language: str, forgery: str) -> tuple[int, str, str]:
    script = tmp_path / "fake_world.py"
    script.write_text(FAKE_WORLD)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    world = subprocess.Popen([sys.executable, str(script), endpoint, SIM, forgery],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert world.stdout is not None and world.stdout.readline().strip() == "ready"
        started = time.monotonic()
        agent = subprocess.run(agent_argv(language, endpoint), capture_output=True, text=True,
                               timeout=60)
        assert time.monotonic() - started < 30  # gave up at its join timeout, did not hang
        world_out, _ = world.communicate("", timeout=20)
    finally:
        if world.poll() is None:
            world.kill()
            world.wait()
    return agent.returncode, agent.stdout + agent.stderr, world_out


@pytest.mark.parametrize("language", ["python", "rust"])
@pytest.mark.parametrize(("forgery", "reason"), [
    ("wrong_id", "join_reply.id: 4 is not the slot asked for, 3"),
    ("missing_fields", "join_reply.kind: required when ok is true"),
])
def test_a_forged_join_reply_is_refused_with_a_clear_error(tmp_path, language, forgery, reason):
    code, out, world_out = run_against_fake_world(tmp_path, language, forgery)
    assert code != 0, out
    dropped = [line for line in out.splitlines()
               if line.startswith("agents 3: dropped a bad join_reply message")]
    assert dropped and reason in dropped[0], out
    assert "no valid join reply on shoal/forgedjoin/world/join within 3" in out, out
    assert "replies were refused as not the answer to these joins, the last: " in out, out
    assert reason in out.rsplit("the last: ", 1)[1], out
    answered = int(world_out.split()[1])
    assert answered >= 2, world_out  # it asked again after dropping the forgery
    assert world_out.rstrip().endswith("tokens []"), world_out  # never declared alive/3
