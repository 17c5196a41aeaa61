"""Identity on the bus, end to end: `shoal run --secure` against the same run without it.

Each run is a real launcher with its world, router, analyzer and five agents (ids 0..4), on
loopback with multicast scouting off. A test peer then tries, as agent 3 (with agent 3's
credentials in a secured run, as anyone in a plain one), to actuate agent 4, to subscribe to
agent 4's senses and to stop the world; a peer with no credentials tries to talk to the world.
Every attempt must fail when secured and succeed when not, so the test shows the difference
the access control makes, not merely that something failed.
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import msgpack
import pytest
from launcher_support import SHOAL, LauncherProcess, env_for, small_scenario

from shoal.bus import net
from shoal.protocol import encode, keys

pytestmark = pytest.mark.integration

CHANNEL = '[channel]\nmodel = "acoustic"\n'
QUIET = 2.0  # s a secured attempt is given to show an effect (a plain one shows it in ms)


def scenario(tmp_path: Path, sim: str) -> Path:
    """The launcher tests' small scenario, realtime at 20 Hz (light on a shared machine)."""
    path = small_scenario(tmp_path / f"{sim}.toml", sim, duration=600.0, supporters=4,
                          extra=CHANNEL)
    text = path.read_text().replace('mode = "lockstep"', 'mode = "realtime"')
    path.write_text(text.replace("cycle = 0.01", "cycle = 0.05"))
    return path


class Peer:
    """A test peer: a Zenoh session on the run's endpoint, with a config file or none."""

    def __init__(self, sim: str, endpoint: str, config: Path | None = None,
                 mode: str | None = None) -> None:
        self.sim = sim
        self.session = net.open_session(net.session_config(
            {"sim": sim, "connect": [endpoint], "config": str(config) if config else None,
             "mode": mode}))
        self.entities: list = []

    def collect(self, key: str) -> list[dict]:
        got: list[dict] = []
        self.entities.append(self.session.declare_subscriber(
            key, lambda s: got.append(msgpack.unpackb(s.payload.to_bytes()))))
        return got

    def ctl(self, cmd: str) -> dict | None:
        payload = encode("ctl_request", {"v": 1, "cmd": cmd})
        for reply in self.session.get(keys.ctl(self.sim), payload=payload, timeout=1.0):
            if reply.ok is not None:
                return msgpack.unpackb(reply.ok.payload.to_bytes())
        return None

    def close(self) -> None:
        for e in self.entities:
            e.undeclare()
        self.session.close()


def wait_until(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return bool(predicate())


def forge_acts_for_4(peer: Peer, stop: threading.Event) -> None:
    """On every clock, an act for agent 4 with thrust 3.0: applied acts come back clipped."""
    sim = peer.sim

    def on_clock(sample) -> None:
        if stop.is_set():
            return
        tick = int(msgpack.unpackb(sample.payload.to_bytes())["tick"])
        for t in (tick, tick + 1):  # the tick the world collects is one of these
            peer.session.put(keys.act(sim, 4), msgpack.packb(
                {"v": 1, "id": 4, "tick": t, "thrust": [3.0, 0.0, 0.0]}))
    peer.entities.append(peer.session.declare_subscriber(keys.clock(sim), on_clock))


def attempts(run: LauncherProcess, sim: str, creds: Path | None,
             who: str = "agent-3") -> dict[str, bool]:
    """What agent 3 (``who``: its identity, or that of a host carrying it) and a peer with no
    credentials managed to do in a running run."""
    endpoint = run.wait_run_state(sim, 120)["endpoint"]
    return attempts_at(endpoint, sim, creds, who, lambda: run.proc.poll() is not None)


def attempts_at(endpoint: str, sim: str, creds: Path | None, who: str, ended,
                mode: str | None = None) -> dict[str, bool]:
    """:func:`attempts` at ``endpoint`` (``mode``: the peers' Zenoh mode); ``ended()`` says
    whether the world has stopped."""
    operator = Peer(sim, endpoint, creds / "config/operator.json5" if creds else None, mode)
    agent3 = Peer(sim, endpoint, creds / f"config/{who}.json5" if creds else None, mode)
    try:  # no credentials in either run
        stranger: Peer | None = Peer(sim, endpoint, None, mode)
    except net.NetworkError:  # a client refused at once (a peer would retry in vain)
        stranger = None
    stop = threading.Event()
    try:
        assert wait_until(lambda: (operator.ctl("status") or {}).get("status", {})
                          .get("tick", 0) > 5, 180), "the run never started ticking"
        errors_4 = operator.collect(keys.error(sim, 4))  # the operator sees everything
        own = agent3.collect(keys.sense(sim, 3))
        theirs = agent3.collect(keys.sense(sim, 4))
        forge_acts_for_4(agent3, stop)
        assert wait_until(lambda: len(own) >= 3, 10), "agent 3's own senses never came"
        wait_until(lambda: theirs and any("clipped" in e.get("reason", "") for e in errors_4),
                   QUIET)
        stop.set()
        done = {
            "actuate agent 4": any("clipped" in e.get("reason", "") for e in errors_4),
            "read sense/4": bool(theirs),
            "reach the world without credentials": stranger is not None
            and stranger.ctl("status") is not None,
        }
        reply = agent3.ctl("stop")
        done["stop the world"] = bool(reply and reply.get("ok")) and wait_until(ended, 30)
        if not done["stop the world"]:
            status = operator.ctl("status")["status"]
            assert status["running"], status  # the world ran on: the stop never reached it
        return done
    finally:
        stop.set()
        for peer in (stranger, agent3, operator):
            if peer is not None:
                peer.close()


def launch(tmp_path: Path, sim: str, *flags: str) -> LauncherProcess:
    return LauncherProcess([str(scenario(tmp_path, sim)), "--quiet", *flags], tmp_path)


def ctl(run: LauncherProcess, sim: str, *args: str) -> subprocess.CompletedProcess:
    """``shoal ctl`` as a user types it (it finds the run's endpoint in the run-state)."""
    return subprocess.run([*SHOAL, "ctl", *args, "--sim", sim, "--timeout", "2"],
                          capture_output=True, text=True, env=env_for(run.run_dir), timeout=60)


def finish(run: LauncherProcess, operator_config: Path, sim: str) -> None:
    """``shoal ctl stop`` without credentials is not answered; with the operator's it stops."""
    refused = ctl(run, sim, "stop")
    assert refused.returncode != 0 and "operator.json5" in refused.stderr, refused.stderr
    assert run.proc.poll() is None
    stopped = ctl(run, sim, "stop", "--config", str(operator_config))
    assert stopped.returncode == 0, stopped.stderr
    assert run.wait(60) == 0, run.stderr


@pytest.mark.parametrize("auth", ["usrpwd", "mtls"])
def test_secured_agent_3_cannot_act_for_4_read_4_or_stop_the_world(tmp_path, auth):
    sim = f"sec{auth}"
    creds = tmp_path / "creds"
    if auth == "mtls":  # made by `shoal secure` first, then reused by the launcher
        pytest.importorskip("cryptography", reason="a venv made before shoal depended on it: "
                            "make venv (or pip install cryptography)")
        made = subprocess.run([*SHOAL, "secure", str(scenario(tmp_path, sim)), "--mtls",
                               "--out", str(creds)], capture_output=True, text=True,
                              env=env_for(tmp_path), timeout=120)
        assert made.returncode == 0, made.stderr
        assert "certificates (mTLS)" in made.stdout
    run = launch(tmp_path, sim, "--secure", "--credentials", str(creds))
    try:
        done = attempts(run, sim, creds)
        assert done == {"actuate agent 4": False, "read sense/4": False,
                        "reach the world without credentials": False,
                        "stop the world": False}
        manifest = json.loads((creds / "manifest.json").read_text())
        assert manifest["auth"] == auth and manifest["agents"] == 5
        state = run.run_state(sim)
        assert state["endpoint"].startswith("tls/" if auth == "mtls" else "tcp/")
        finish(run, creds / "config/operator.json5", sim)
    finally:
        if run.proc.poll() is None:
            run.proc.kill()
            run.proc.wait()


def test_a_host_of_agents_1_to_3_cannot_act_for_4_read_4_or_stop_the_world(tmp_path):
    """``--per-process 3``: agents 1..3 share a process, whose identity ``agents-1-3`` may do
    what those three may (agent 3's senses come), and nothing of agent 4's, in another process."""
    sim = "secper"
    creds = tmp_path / "creds"
    run = launch(tmp_path, sim, "--secure", "--credentials", str(creds), "--per-process", "3")
    try:
        done = attempts(run, sim, creds, who="agents-1-3")
        assert done == {"actuate agent 4": False, "read sense/4": False,
                        "reach the world without credentials": False,
                        "stop the world": False}
        assert json.loads((creds / "manifest.json").read_text())["groups"] == [[1, 2, 3]]
        finish(run, creds / "config/operator.json5", sim)
    finally:
        if run.proc.poll() is None:
            run.proc.kill()
            run.proc.wait()


def test_a_rotated_certificate_is_revoked_without_a_new_ca(tmp_path):
    """Agent 3's certificate re-issued (``shoal secure --mtls --rotate agent-3``): the run goes
    on with the new one (all five join), and a peer holding the old one, which the same CA
    signed, gets none of agent 3's senses, while the new one's holder does."""
    pytest.importorskip("cryptography", reason="a venv made before shoal depended on it: "
                        "make venv (or pip install cryptography)")
    sim = "secrevoke"
    creds, old = tmp_path / "creds", tmp_path / "old"
    path = scenario(tmp_path, sim)
    for args in (["--mtls"], ["--mtls", "--rotate", "agent-3"]):
        if args[-1] == "agent-3":  # keep the first certificate and a config that uses it
            old.mkdir()
            config = (creds / "config/agent-3.json5").read_text()
            for ext in ("pem", "key"):
                first = creds / f"certs/agent-3.{ext}"
                (old / first.name).write_bytes(first.read_bytes())
                config = config.replace(str(first), str(old / first.name))
            (old / "agent-3.json5").write_text(config)
        made = subprocess.run([*SHOAL, "secure", str(path), "--out", str(creds), *args],
                              capture_output=True, text=True, env=env_for(tmp_path), timeout=120)
        assert made.returncode == 0, made.stderr
    run = launch(tmp_path, sim, "--secure", "--credentials", str(creds))
    try:
        endpoint = run.wait_run_state(sim, 120)["endpoint"]
        holders = {"new": Peer(sim, endpoint, creds / "config/agent-3.json5"),
                   "old": Peer(sim, endpoint, old / "agent-3.json5")}
        try:
            senses = {name: peer.collect(keys.sense(sim, 3)) for name, peer in holders.items()}
            assert wait_until(lambda: len(senses["new"]) >= 3, 180), "the new one got nothing"
            time.sleep(QUIET)
            assert senses["old"] == []
        finally:
            for peer in holders.values():
                peer.close()
        finish(run, creds / "config/operator.json5", sim)
    finally:
        if run.proc.poll() is None:
            run.proc.kill()
            run.proc.wait()


def test_the_same_run_without_secure_lets_anyone_do_all_of_it(tmp_path):
    sim = "secplain"
    run = launch(tmp_path, sim)
    try:
        done = attempts(run, sim, None)
        assert done == {"actuate agent 4": True, "read sense/4": True,
                        "reach the world without credentials": True, "stop the world": True}
        assert run.wait(60) == 0, run.stderr  # agent 3's stop ended the run cleanly
    finally:
        if run.proc.poll() is None:
            run.proc.kill()
            run.proc.wait()


@pytest.mark.parametrize(("auth", "per"), [("usrpwd", 1), ("mtls", 1), ("usrpwd", 2)])
def test_rust_agents_join_a_secured_run_with_the_same_config_files(tmp_path, auth, per):
    """A Rust Explorer and two Rust Supporters beside two Python ones, every one with its own
    identity (with ``per`` 2, the Rust host of agents 1-2 and the Python one of 3-4 with theirs,
    agents-1-2 and agents-3-4): the run completes with all five alive (an agent whose
    credentials the world refused would never join, and the start-up would fail naming it)."""
    from rust_support import rust_binary

    rust_binary()
    if auth == "mtls":
        pytest.importorskip("cryptography", reason="a venv made before shoal depended on it: "
                            "make venv (or pip install cryptography)")
    sim = f"secrust{auth}{per}"
    path = small_scenario(tmp_path / f"{sim}.toml", sim, supporters=2, supporter="RUST",
                          extra=CHANNEL + PYTHON_SUPPORTERS)
    text = path.read_text()
    for python in ('"shoal.agents.explorer:Explorer"', '"RUST"'):
        text = text.replace(f"behaviour = {python}", 'language = "rust"', 1)
    path.write_text(text)
    mtls = ["--mtls"] if auth == "mtls" else []
    run = LauncherProcess([str(path), "--secure", *mtls, "--credentials", str(tmp_path / "c"),
                           "--ticks", "100", "--quiet", "--per-process", str(per)], tmp_path)
    assert run.wait(300) == 0, run.stderr
    out = "\n".join(run.lines)
    assert f"secured ({auth}" in out and "alive 5/5" in out, out
    groups = json.loads((tmp_path / "c/manifest.json").read_text())["groups"]
    assert groups == ([] if per == 1 else [[1, 2], [3, 4]])
    assert "stopped at tick 100" in out, out
    # every agent acted on every tick: a host whose senses its identity may not read (a
    # wildcard subscription under --secure) never acts, and each tick waited out the timeout
    assert ", 0 lockstep timeouts" in out, out  # the world's summary


PYTHON_SUPPORTERS = """
[[agents]]
kind = "supporter"
behaviour = "shoal.agents.supporter:Supporter"
count = 2
placement = { kind = "random_box", min = [22.0, 22.0, -14.0], max = [42.0, 42.0, -6.0] }
params = { range = 8.0, tolerance = 1.0 }
"""
