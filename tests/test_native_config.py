"""The pure parts of the native message loop: its front's and the Python session's configurations,
the endpoints it reports, the latest senses."""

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


def test_the_front_keeps_the_world_configuration_and_adds_a_private_listener():
    tree = json.loads(native.front_config(world_config(), "tcp/127.0.0.1:40001"))
    assert tree["id"] == "aa11bb22cc33dd44"  # peers (and their access rules) see the world's id
    assert tree["listen"]["endpoints"] == ["tcp/0.0.0.0:7447", "tcp/127.0.0.1:0",
                                           "tcp/127.0.0.1:40001"]
    assert tree["access_control"]["enabled"] is True  # the front checks every peer's link
    assert tree["transport"]["auth"]["usrpwd"]["user"] == "world"
    zenoh.Config.from_json5(json.dumps(tree))


def test_the_python_session_is_a_client_of_its_front_with_the_world_credentials():
    tree = json.loads(str(native.session_config(world_config(), "tcp/127.0.0.1:40001")))
    assert tree["mode"] == "client"
    assert tree.get("id") != "aa11bb22cc33dd44"  # the pinned id is the front's
    assert tree["connect"]["endpoints"] == ["tcp/127.0.0.1:40001"]
    assert tree["listen"]["endpoints"] == []
    assert tree["scouting"]["multicast"]["enabled"] is False
    assert tree["scouting"]["gossip"]["enabled"] is False
    assert tree["access_control"]["enabled"] is False  # its one link is to its own front
    usrpwd = tree["transport"]["auth"]["usrpwd"]
    assert (usrpwd["user"], usrpwd["password"]) == ("world", "s3cret")


def test_a_world_that_is_a_client_has_two_clients_of_the_hub():
    config = world_config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", '["tls/10.0.0.1:7447"]')
    tree = json.loads(str(native.session_config(config, None)))
    assert tree["mode"] == "client" and tree.get("id") != "aa11bb22cc33dd44"
    assert tree["connect"]["endpoints"] == ["tls/10.0.0.1:7447"]  # the hub, no hop
    assert tree["access_control"]["enabled"] is True  # on a real link: the world's rules
    front = json.loads(native.front_config(config, None))
    assert front["mode"] == "client" and front["connect"]["endpoints"] == ["tls/10.0.0.1:7447"]


def test_a_tls_world_gets_a_tls_private_listener():
    config = world_config()
    config.insert_json5("transport/link/tls/root_ca_certificate", '"/nonexistent/ca.pem"')
    assert native.private_endpoint(config).startswith("tls/127.0.0.1:")
    assert native.private_endpoint(world_config()).startswith("tcp/127.0.0.1:")


class AdminLink:
    """A stand-in for the extension's link: only its admin-space entry."""

    def __init__(self, locators):
        self.locators = locators

    def admin(self):
        return json.dumps({"zid": "aa11bb22cc33dd44", "locators": self.locators})


def test_the_world_reports_the_front_endpoints_without_the_private_one():
    config = world_config()
    config.insert_json5("adminspace/enabled", "true")
    private = "tcp/127.0.0.1:40001"
    link = AdminLink(["tcp/10.0.0.5:7447", "tcp/127.0.0.1:39999", private])
    front = native.Front(link, zenoh.Config(), private, "")
    assert front.endpoints(config) == ["tcp/10.0.0.5:7447", "tcp/127.0.0.1:39999"]
    plain = world_config()  # no admin space: the configured endpoints are the bound ones
    assert front.endpoints(plain) == ["tcp/0.0.0.0:7447", "tcp/127.0.0.1:0"]


def test_the_loop_choice_is_checked(monkeypatch):
    monkeypatch.setenv(native.ENV, "fast")
    with pytest.raises(native.NativeLoopError, match="SHOAL_WORLD_LOOP='fast'"):
        native.choice()
    monkeypatch.setenv(native.ENV, "Python")
    assert native.choice() == "python"
    monkeypatch.delenv(native.ENV)
    assert native.choice() == "auto"  # native when built


def test_auto_keeps_a_tls_world_on_the_python_loop(monkeypatch, tmp_path):
    """``auto`` does not put the native front on TLS links (docs/runtime.md says why)."""
    monkeypatch.setattr(native, "load", lambda: (object(), ""))  # as if built
    monkeypatch.delenv(native.ENV, raising=False)
    config = world_config()
    config.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(tmp_path)))
    front, note = native.open_front(config, "tlsworld", 3)
    assert front is None and "message loop in Python" in note and "TLS" in note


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
    for data in (b"e1", b"f1"):  # the same agents tick after tick: each replaces the last
        latest.record_packed(np.array([1]), np.frombuffer(data, np.uint8), np.array([0, 2]))
    assert list(latest) == [b"a0", b"f1", b"c2", None]
