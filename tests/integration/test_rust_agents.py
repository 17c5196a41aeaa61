"""The Rust agents (agents/rust) against real worlds: conformance, mixed swarms, kills.

Each test runs the prebuilt binaries (``make rust``); without them it is skipped naming the
build command (under CI, where ``make test`` builds them first, it fails instead).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import pytest
from launcher_support import (
    REPO,
    EventWatcher,
    LauncherProcess,
    env_for,
    free_port,
    small_scenario,
)
from rust_support import rust_binary
from test_protocol_conform import PINGS, run_pair

from shoal import rust

pytestmark = pytest.mark.integration

PYTHON_SUPPORTERS = """
[[agents]]
kind = "supporter"
behaviour = "shoal.agents.supporter:Supporter"
count = {count}
placement = {{ kind = "random_box", min = [22.0, 22.0, -14.0], max = [42.0, 42.0, -6.0] }}
params = {{ range = 8.0, tolerance = 1.0, variant = "sphere" }}
"""


def mixed(tmp_path, sim, *, rust_supporters=5, python_supporters=5, extra=""):
    """The launcher tests' small scenario with a Rust Explorer, then Rust, then Python
    Supporters (ids 0; 1..R; R+1..R+P)."""
    path = small_scenario(tmp_path / f"{sim}.toml", sim, supporters=rust_supporters,
                          supporter="RUST", extra=PYTHON_SUPPORTERS.format(
                              count=python_supporters) + extra)
    text = path.read_text()
    for python in ('"shoal.agents.explorer:Explorer"', '"RUST"'):
        text = text.replace(f"behaviour = {python}", 'language = "rust"', 1)
    path.write_text(text)
    return path


def run_watched(tmp_path, sim, path, watcher_cls, *args):
    """``shoal run`` of ``path`` (no analyzer, no router) with a watcher; it must exit 0."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    run = LauncherProcess([str(path), "--listen", endpoint, "--no-analyzer", "--no-router",
                           *args], tmp_path)
    watcher = watcher_cls(sim, endpoint)
    try:
        code = run.wait(240)
        time.sleep(0.3)
    finally:
        watcher.close()
    out = "\n".join(run.lines)
    assert code == 0, out + run.stderr
    return run, out, watcher


@pytest.mark.parametrize("binary", ["shoal-supporter", "shoal-explorer"])
def test_the_rust_agents_conform_against_hostile_peers(tmp_path, binary):
    code, out = run_pair(tmp_path, "none", ticks=10, agent_argv=[
        str(rust_binary(binary)), "--sim", "conformtest",
        "--connect", "ENDPOINT", "--quiet"], hostile=True)
    assert code == 0, out
    assert "PASS  act: one arrives for every sense tick — 10/10 ticks answered" in out
    assert "PASS  error/<id>: the agent keeps acting after an error message" in out
    assert "PASS  hostile: forged and malformed messages are dropped" in out
    assert "FAIL" not in out


def test_a_pinging_rust_agent_gets_its_echoes_after_its_pings(tmp_path):
    """The SDK's example pinger (built by ``cargo test``) commands its sonar through conform."""
    pinger = rust.RELEASE / "examples" / "pinger"
    if not pinger.exists():
        missing = (f"the Rust SDK's example pinger is not built ({pinger}); `cargo test "
                   "--release --manifest-path agents/rust/Cargo.toml` builds it")
        if os.environ.get("CI"):
            pytest.fail(missing)
        pytest.skip(missing)
    code, out = run_pair(tmp_path, "none", ticks=10, agent_argv=[
        str(pinger), "--sim", "conformtest", "--connect", "ENDPOINT", "--quiet"])
    assert code == 0, out
    assert PINGS in out, out
    assert "FAIL" not in out and "WARN" not in out


@pytest.mark.parametrize("language", ["rust", "python"])
def test_an_error_message_is_reported_once_by_the_agent(tmp_path, language):
    """The checker puts one ``error/<id>``; the agent prints its reason once (the Rust SDK's
    default ``on_error`` printed it a second time)."""
    argv = ([str(rust_binary("shoal-supporter"))] if language == "rust"
            else [sys.executable, "-m", "shoal.cli", "agent", "supporter"])
    log: list[str] = []
    code, out = run_pair(tmp_path, "none", ticks=6, agent_argv=[
        *argv, "--sim", "conformtest", "--connect", "ENDPOINT"], agent_log=log)
    assert code == 0, out
    assert "PASS  error/<id>: the agent keeps acting after an error message" in out
    reported = [line for line in log[0].splitlines()
                if "the world rejected a message: conformance check" in line]
    assert reported == ["agent 0: the world rejected a message: conformance check: agents must "
                        "survive error messages"], log[0]


def test_the_rust_host_conforms_with_shared_subscriptions_against_hostile_peers(tmp_path):
    code, out = run_pair(tmp_path, "none", ticks=10, agent_argv=[
        str(rust_binary()), "supporter", "--subscriptions", "shared", "--sim", "conformtest",
        "--connect", "ENDPOINT", "--quiet"], hostile=True)
    assert code == 0, out
    assert "PASS  act: one arrives for every sense tick — 10/10 ticks answered" in out
    assert "PASS  hostile: forged and malformed messages are dropped" in out
    assert "FAIL" not in out


def test_shoal_run_without_the_binaries_fails_at_once_naming_cargo(tmp_path, monkeypatch):
    monkeypatch.setattr(rust, "RELEASE", tmp_path / "no-build")
    monkeypatch.setenv("PATH", str(tmp_path))
    from shoal.launch.launcher import main

    started = time.monotonic()
    code = main(str(mixed(tmp_path, "rmissing")))
    assert code == 2
    assert time.monotonic() - started < 10
    assert not (tmp_path / "shoal-rmissing").exists()  # nothing was started


def test_run_without_binaries_message(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(rust, "RELEASE", tmp_path / "no-build")
    monkeypatch.setenv("PATH", str(tmp_path))
    from shoal.launch.launcher import main

    assert main(str(mixed(tmp_path, "rmsg"))) == 2
    err = capsys.readouterr().err
    assert "cargo build --release --manifest-path agents/rust/Cargo.toml" in err
    assert "shoal-host" in err


def test_a_mixed_swarm_runs_in_lockstep_and_every_agent_acts_every_tick(tmp_path):
    """A Rust Explorer, five Rust and five Python Supporters from `shoal run`."""
    rust_binary()
    ticks = 300
    run, out, acts = run_watched(tmp_path, "rmixed", mixed(tmp_path, "rmixed"), ActWatcher,
                                 "--ticks", str(ticks))
    assert "11 agents in 11 processes" in out
    summary = run.wait_for_line("stopped at tick", 5)
    assert f"stopped at tick {ticks}" in summary
    assert re.search(r"\b0 lockstep timeouts", summary), summary  # the world never stepped
    # without an act: every alive agent's act for every tick arrived; none died:
    assert "alive 11/11" in out
    seen = acts.by_tick()
    answered = [t for t in range(ticks) if seen.get(t) == set(range(11))]
    # the watcher connects while the agents join; every tick from its first on is complete
    first = min(seen)
    assert answered == list(range(first, ticks)), {t: seen.get(t) for t in range(ticks)
                                                    if seen.get(t) != set(range(11))}
    assert ticks - first >= ticks // 2


class ActWatcher(EventWatcher):
    """Records which agent acted for which tick (``act/*``)."""

    def __init__(self, sim: str, endpoint: str) -> None:
        super().__init__(sim, endpoint)
        import msgpack

        self.acts: list[tuple[int, int]] = []

        def on_act(sample) -> None:
            msg = msgpack.unpackb(sample.payload.to_bytes())
            self.acts.append((msg["tick"], msg["id"]))

        self.act_sub = self.session.declare_subscriber(f"shoal/{sim}/act/*", on_act)

    def by_tick(self) -> dict[int, set[int]]:
        out: dict[int, set[int]] = {}
        for tick, ident in list(self.acts):
            out.setdefault(tick, set()).add(ident)
        return out

    def close(self) -> None:
        self.act_sub.undeclare()
        super().close()


def test_sigkill_of_a_rust_agent_and_of_a_host_are_deaths_within_one_cycle(tmp_path):
    """Agent 0 is a lone Rust Explorer; Supporters 1..3 share one shoal-host process."""
    rust_binary()
    faults = "\n[[faults]]\nat = 1.0\nkill = [0]\n\n[[faults]]\nat = 2.0\nkill = [3]\n"
    path = mixed(tmp_path, "rkill", rust_supporters=3, python_supporters=1, extra=faults)
    _, out, watcher = run_watched(tmp_path, "rkill", path, EventWatcher, "--ticks", "300",
                                  "--per-process", "3")
    assert "5 agents in 3 processes" in out
    deaths = {e["id"]: e for e in watcher.events if e.get("type") == "death"}
    assert set(deaths) == {0, 1, 2, 3}, deaths
    assert deaths[0]["msg_tick"] == 100  # killed at tick 100, dead before its senses
    for ident in (1, 2, 3):  # the host of 1..3 was killed for agent 3: all three are gone
        assert deaths[ident]["msg_tick"] == 200, deaths[ident]
        assert deaths[ident]["reason"] == "token"


def test_shoal_host_help_lists_the_launcher_flags():
    out = subprocess.run([str(rust_binary()), "--help"], capture_output=True, text=True,
                         timeout=30, env=env_for(REPO), cwd=REPO).stdout
    for flag in ("--id", "--count", "--behaviour", "--params", "--eval-interval",
                 "--join-timeout", "--mode", "--connect", "--listen", "--config", "--discover",
                 "--sim"):
        assert flag in out, flag


def test_bad_params_exit_2_with_the_reason():
    done = subprocess.run([str(rust_binary("shoal-supporter")), "--params", "[1, 2]"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert "--params: expected a JSON object" in done.stderr
