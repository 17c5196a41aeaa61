"""The pure parts of the native message loop: its session's configuration, the latest senses."""

from __future__ import annotations

import json

import numpy as np
import pytest
import zenoh

from shoal.world.runtime import native
from shoal.world.runtime.publish import LatestSenses


def world_config() -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("id", '"aa11bb22cc33dd44"')
    config.insert_json5("listen/endpoints", '["tcp/0.0.0.0:7447", "tcp/127.0.0.1:0"]')
    config.insert_json5("transport/auth/usrpwd/user", '"world"')
    config.insert_json5("transport/auth/usrpwd/password", '"s3cret"')
    config.insert_json5("access_control", json.dumps({
        "enabled": True, "default_permission": "deny", "rules": [], "subjects": [],
        "policies": []}))
    return config


def test_the_link_is_a_client_of_the_world_with_the_world_credentials():
    tree = json.loads(native.client_config(world_config(),
                                           ["tcp/0.0.0.0:7447", "tcp/127.0.0.1:40001"]))
    assert tree["mode"] == "client"
    assert "id" not in tree  # the world's pinned id is its own session's
    assert tree["connect"]["endpoints"] == ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:40001"]
    assert tree["listen"]["endpoints"] == []
    assert tree["scouting"]["multicast"]["enabled"] is False
    assert tree["access_control"]["enabled"] is False  # its one link is the world's own
    usrpwd = tree["transport"]["auth"]["usrpwd"]
    assert (usrpwd["user"], usrpwd["password"]) == ("world", "s3cret")
    zenoh.Config.from_json5(json.dumps(tree))  # and zenoh reads it


def test_a_tls_endpoint_keeps_its_scheme():
    assert native._loopback("tls/0.0.0.0:7447") == "tls/127.0.0.1:7447"
    assert native._loopback("tcp/10.0.0.5:7447") == "tcp/10.0.0.5:7447"


def test_the_loop_choice_is_checked(monkeypatch):
    monkeypatch.setenv(native.ENV, "fast")
    with pytest.raises(native.NativeLoopError, match="SHOAL_WORLD_LOOP='fast'"):
        native.choice()
    monkeypatch.setenv(native.ENV, "Python")
    assert native.choice() == "python"


def test_latest_senses_from_bytes_and_from_packed_buffers():
    latest = LatestSenses(4)
    assert list(latest) == [None] * 4
    latest.record([0, 2], [b"a0", b"a2"])
    buffer = np.frombuffer(b"b1b2xx", np.uint8)
    latest.record_packed(np.array([1, 2]), buffer, np.array([0, 2, 4]))
    assert list(latest) == [b"a0", b"b1", b"b2", None]
    latest.record_packed(np.array([2]), np.frombuffer(b"c2", np.uint8), np.array([0, 2]))
    assert [latest[1], latest[2]] == [b"b1", b"c2"]  # agent 1 keeps the older buffer's
    latest.record_packed(np.array([1]), np.frombuffer(b"d1", np.uint8), np.array([0, 2]))
    assert len(latest._buffers) == 2  # the first buffer is no one's latest any more
    assert list(latest) == [b"a0", b"d1", b"c2", None]
