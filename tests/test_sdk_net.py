"""Units for shoal.bus.net and shoal.bus.flags: flags -> Zenoh configuration (no sessions)."""

import argparse
import json

import pytest

from shoal.bus.flags import add_network_arguments
from shoal.bus.net import (
    DEFAULT_PORT,
    NetworkError,
    NetworkOptions,
    session_config,
)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_network_arguments(parser)
    return parser.parse_args(list(argv))


def get(config, key):
    return json.loads(config.get_json(key))


@pytest.fixture(autouse=True)
def _no_run_state(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.delenv("SHOAL_SIM", raising=False)


def test_default_hub_listens_on_loopback_with_multicast_off():
    config = session_config(parse(), role="hub")
    assert get(config, "listen/endpoints") == [f"tcp/127.0.0.1:{DEFAULT_PORT}"]
    assert get(config, "connect/endpoints") == []
    assert get(config, "scouting/multicast/enabled") is False
    assert get(config, "transport/link/tx/lease") == 1000
    assert get(config, "transport/link/tx/keep_alive") == 4


def test_default_member_connects_to_the_hub_and_listens_ephemeral():
    config = session_config(parse())
    assert get(config, "connect/endpoints") == [f"tcp/127.0.0.1:{DEFAULT_PORT}"]
    assert get(config, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert get(config, "connect/retry")["period_init_ms"] == 100


def test_member_follows_the_run_state_endpoint():
    import os

    from shoal.runstate import RunState, remove_run_state, write_run_state

    state = RunState(sim="s1", launcher=os.getpid(), endpoint="tcp/127.0.0.1:12345")
    write_run_state(state)
    try:
        assert get(session_config(parse("--sim", "s1")), "connect/endpoints") == [
            "tcp/127.0.0.1:12345"
        ]
        assert get(session_config(parse("--sim", "s1"), role="hub"), "listen/endpoints") == [
            "tcp/127.0.0.1:12345"
        ]
    finally:
        remove_run_state(state)


def test_discover_turns_multicast_on_and_listens_on_all_interfaces():
    config = session_config(parse("--discover"))
    assert get(config, "scouting/multicast/enabled") is True
    assert get(config, "connect/endpoints") == []
    assert get(config, "listen/endpoints") == ["tcp/0.0.0.0:0"]


def test_a_member_that_connects_to_another_host_listens_on_every_interface():
    """Loopback would hide it from the other hosts' peers (docs/deploy.md); loopback stays
    loopback, whatever its spelling."""
    for remote in ("tcp/10.0.0.5:7447", "tcp/world.lab:7447", "tcp/[fd00::5]:7447"):
        config = session_config(parse("--connect", remote))
        assert get(config, "listen/endpoints") == ["tcp/0.0.0.0:0"], remote
    for local in ("tcp/127.0.0.1:7447", "tcp/localhost:7447", "tcp/[::1]:7447",
                  "tcp/127.0.0.2:7447"):
        assert get(session_config(parse("--connect", local)), "listen/endpoints") == [
            "tcp/127.0.0.1:0"], local
    world = session_config(parse("--connect", "tcp/10.0.0.5:7447"), role="hub")
    assert get(world, "listen/endpoints") == ["tcp/0.0.0.0:0"]
    given = session_config(parse("--connect", "tcp/10.0.0.5:7447", "--listen", "tcp/10.0.0.6:9"))
    assert get(given, "listen/endpoints") == ["tcp/10.0.0.6:9"]


def test_explicit_flags_win():
    args = parse("--mode", "client", "--connect", "tcp/10.0.0.1:7447", "--connect", "tcp/b:1")
    config = session_config(args)
    assert get(config, "mode") == "client"
    assert get(config, "connect/endpoints") == ["tcp/10.0.0.1:7447", "tcp/b:1"]
    assert get(config, "listen/endpoints") == []


def test_config_file_is_loaded_first_and_flags_patch_it(tmp_path):
    path = tmp_path / "z.json5"
    path.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:9999"] }, '
                    "transport: { link: { tx: { lease: 3000 } } } }")
    config = session_config(parse("--config", str(path)))
    assert get(config, "listen/endpoints") == ["tcp/127.0.0.1:9999"]
    assert get(config, "transport/link/tx/lease") == 3000
    assert get(config, "scouting/multicast/enabled") is False  # shoal's default still applies
    config = session_config(parse("--config", str(path), "--listen", "tcp/127.0.0.1:5"))
    assert get(config, "listen/endpoints") == ["tcp/127.0.0.1:5"]


def test_bad_inputs_are_named():
    with pytest.raises(NetworkError, match="--sim"):
        NetworkOptions.coerce({"sim": "a/b"})
    with pytest.raises(NetworkError, match="--connect"):
        NetworkOptions.coerce({"connect": ["localhost"]})
    with pytest.raises(NetworkError, match="--config"):
        session_config({"config": "/nonexistent/z.json5"})


def test_options_round_trip_through_argv():
    options = NetworkOptions.coerce(parse("--sim", "x", "--connect", "tcp/a:1", "--discover"))
    again = NetworkOptions.coerce(parse(*options.to_argv()))
    assert again == options


def test_commands_with_their_own_mode_and_sim_keep_them():
    parser = argparse.ArgumentParser(prog="shoal world")
    parser.add_argument("--mode", choices=("lockstep", "realtime"))
    parser.add_argument("--sim")
    add_network_arguments(parser)
    args = parser.parse_args(["--mode", "realtime", "--zenoh-mode", "client", "--sim", "w"])
    assert args.mode == "realtime"
    assert args.net_role == "hub"
    options = NetworkOptions.coerce(args)
    assert options.mode == "client" and options.sim == "w"


def test_config_from_args_uses_the_registered_role():
    from shoal.bus.net import config_from_args

    hub = argparse.ArgumentParser(prog="shoal world")
    add_network_arguments(hub)
    assert get(config_from_args(hub.parse_args([])), "listen/endpoints") == [
        f"tcp/127.0.0.1:{DEFAULT_PORT}"
    ]
    member = argparse.ArgumentParser(prog="shoal ctl")
    add_network_arguments(member)
    assert get(config_from_args(member.parse_args([])), "connect/endpoints") == [
        f"tcp/127.0.0.1:{DEFAULT_PORT}"
    ]
