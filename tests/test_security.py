"""`shoal secure`'s folder, rules and certificates, without a network (the bus tests are in
tests/integration/test_secure_bus.py)."""

from __future__ import annotations

import json
import stat
import subprocess
import sys

import pytest
import zenoh

from shoal.security import acl, pki, store
from shoal.security.identities import all_identities, parse_name


def rules_of(section: dict, subject: str) -> list[dict]:
    ids = {r for p in section["policies"] if subject in p["subjects"] for r in p["rules"]}
    return [r for r in section["rules"] if r["id"] in ids]


def allowed(section: dict, subject: str, message: str, flow: str) -> set[str]:
    return {k for r in rules_of(section, subject) if r["permission"] == "allow"
            and message in r["messages"] and flow in r["flows"] for k in r["key_exprs"]}


def test_agent_3_may_put_declare_and_read_only_its_own_keys():
    section = acl.access_control("s", all_identities(5), mtls=False)
    assert section["default_permission"] == "deny"
    assert allowed(section, "agent-3", "put", "ingress") == {
        "shoal/s/act/3", "shoal/s/tx/3", "shoal/s/eval/3"}
    assert allowed(section, "agent-3", "liveliness_token", "ingress") == {"shoal/s/alive/3"}
    reads = allowed(section, "agent-3", "declare_subscriber", "ingress")
    assert {"shoal/s/sense/3", "shoal/s/rx/3", "shoal/s/error/3"} <= reads
    assert not any("/4" in k or k.endswith("*") for k in reads)
    assert "shoal/s/world/ctl" not in allowed(section, "agent-3", "query", "ingress")


def test_only_the_operator_the_analyzer_and_the_hub_may_query_world_ctl():
    section = acl.access_control("s", all_identities(2), mtls=True)
    denied = {p["id"]: p["subjects"] for p in section["policies"]}["no-ctl"]
    assert set(denied) == {"world", "router"}  # the hub carries checked queries of its clients
    subjects = {s["id"]: s for s in section["subjects"]}
    assert subjects["agent-1"] == {"id": "agent-1", "cert_common_names": ["agent-1"]}


def test_a_folder_holds_one_config_per_process_readable_by_zenoh_and_by_its_owner_only(
        tmp_path):
    creds = store.create(tmp_path / "c", "s", 3)
    for who in all_identities(3):
        path = creds.config(who.name)
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        zenoh.Config.from_file(str(path))  # Zenoh accepts it as it is
        config = json.loads(path.read_text())
        assert ("access_control" in config) == who.listens
        assert (config.get("listen") == {"endpoints": []}) == (not who.listens)
    agent = json.loads(creds.config("agent-2").read_text())
    users = store.read_users(creds.folder)
    assert agent["transport"]["auth"]["usrpwd"] == {"user": "agent-2",
                                                    "password": users["agent-2"]}
    assert stat.S_IMODE(creds.folder.stat().st_mode) == 0o700


def test_rotation_changes_only_the_named_password(tmp_path):
    creds = store.create(tmp_path / "c", "s", 2)
    before = store.read_users(creds.folder)
    assert store.rotate(creds, ["agent-1"]) == ["agent-1"]
    after = store.read_users(creds.folder)
    assert after["agent-1"] != before["agent-1"]
    assert {k: v for k, v in after.items() if k != "agent-1"} == \
        {k: v for k, v in before.items() if k != "agent-1"}
    with pytest.raises(store.CredentialsError, match="no identity 'agent-7'"):
        store.rotate(creds, ["agent-7"])


def test_mtls_certificates_name_their_identity_and_the_hosts(tmp_path):
    pytest.importorskip("cryptography", reason="a venv made before shoal depended on it: "
                        "make venv (or pip install cryptography)")
    creds = store.create(tmp_path / "c", "s", 1, mtls=True, hosts=["10.0.0.5", "sea.lab"])
    from cryptography import x509

    cert = x509.load_pem_x509_certificate((creds.folder / "certs/world.pem").read_bytes())
    agent = x509.load_pem_x509_certificate((creds.folder / "certs/agent-0.pem").read_bytes())
    with pytest.raises(x509.ExtensionNotFound):  # an agent never listens: it names no host
        agent.extensions.get_extension_for_class(x509.SubjectAlternativeName)
    assert pki.common_name(cert.public_bytes(pki._encoding())) == "world"
    names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {str(n.value) for n in names} == {"localhost", "127.0.0.1", "10.0.0.5", "sea.lab"}
    tls = json.loads(creds.config("agent-0").read_text())["transport"]["link"]["tls"]
    assert tls["enable_mtls"] and "listen_certificate" not in tls
    with pytest.raises(pki.PkiError, match="not a host name"):
        store.create(tmp_path / "d", "s", 1, mtls=True, hosts=["tcp/x:1"])


def test_a_reissued_certificate_revokes_the_old_one_with_the_same_ca(tmp_path):
    """The rules name only the current certificate's common name: the old agent-1 certificate
    still passes the handshake (same CA) but matches no subject, so it may do nothing."""
    pytest.importorskip("cryptography", reason="a venv made before shoal depended on it: "
                        "make venv (or pip install cryptography)")
    creds = store.create(tmp_path / "c", "s", 2, mtls=True)
    ca = (creds.folder / "ca.pem").read_bytes()
    store.rotate(creds, ["agent-1"])
    store.rotate(store.load(creds.folder), ["agent-1"])
    creds = store.load(creds.folder)
    assert (creds.folder / "ca.pem").read_bytes() == ca
    assert pki.common_name((creds.folder / "certs/agent-1.pem").read_bytes()) == "agent-1.3"
    world = json.loads(creds.config("world").read_text())["access_control"]
    names = {s["id"]: s["cert_common_names"] for s in world["subjects"] if "cert_common_names" in s}
    assert names["agent-1"] == ["agent-1.3"] and names["agent-0"] == ["agent-0"]
    assert not any("agent-1" in n or "agent-1.2" in n for n in names.values() if n != ["agent-1.3"])


def test_a_run_refuses_a_folder_made_for_another_swarm(tmp_path):
    store.create(tmp_path / "c", "s", 2)
    with pytest.raises(store.CredentialsError, match="made for sim 's' with 2 agents"):
        store.for_run(tmp_path / "c", "s", 3)
    with pytest.raises(store.CredentialsError, match="no credentials folder"):
        store.load(tmp_path / "none")
    (tmp_path / "c" / "config" / "agent-1.json5").unlink()
    with pytest.raises(store.CredentialsError, match="agent-1.json5: missing"):
        store.load(tmp_path / "c")
    assert parse_name("operator", 0).role == "operator"


def shoal(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shoal.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_the_command_names_bad_input(tmp_path):
    bad = shoal("secure", "no_such_scenario", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "no such packaged scenario" in bad.stderr
    made = shoal("secure", "relay", "--out", str(tmp_path / "c"))
    assert made.returncode == 0, made.stderr
    again = shoal("secure", "relay", "--out", str(tmp_path / "c"))
    assert again.returncode == 2 and "--force" in again.stderr
    missing = shoal("secure", "relay", "--out", str(tmp_path / "none"), "--rotate", "agent-0")
    assert missing.returncode == 2 and "no credentials folder" in missing.stderr
    plain = shoal("run", "relay", "--mtls")
    assert plain.returncode == 2 and "--mtls: only with --secure" in plain.stderr


def test_an_agent_host_may_do_what_its_slots_may_and_nothing_of_the_others():
    people = all_identities(6, [(0,), (1, 2, 3), (4, 5)])
    assert [p.name for p in people if len(p.ids) > 1] == ["agents-1-3", "agents-4-5"]
    section = acl.access_control("s", people, mtls=False)
    puts = allowed(section, "agents-1-3", "put", "ingress")
    assert puts == {f"shoal/s/{k}/{i}" for k in ("act", "tx", "eval") for i in (1, 2, 3)}
    reads = allowed(section, "agents-1-3", "declare_subscriber", "ingress")
    assert "shoal/s/sense/2" in reads and not any(k.endswith(("/4", "/5", "/0")) for k in reads)
    assert allowed(section, "agent-3", "put", "ingress") == {
        "shoal/s/act/3", "shoal/s/tx/3", "shoal/s/eval/3"}  # a slot's own identity stays
    assert len({r["id"] for r in section["rules"]}) == len(section["rules"])
    assert parse_name("agents-4-5", 6).ids == (4, 5)
    for bad in ("agents-5-4", "agents-4-6", "agents-3-3"):
        with pytest.raises(ValueError, match="agents-A-B"):
            parse_name(bad, 6)


def test_a_run_with_agent_hosts_adds_their_identities_to_the_folder(tmp_path):
    creds = store.create(tmp_path / "c", "s", 5)
    with pytest.raises(store.CredentialsError, match="--per-process"):
        creds.config("agents-3-4")
    creds = store.for_run(tmp_path / "c", "s", 5, groups=[(0,), (1, 2), (3, 4)])
    assert creds.groups == ((1, 2), (3, 4))
    assert store.load(tmp_path / "c").groups == creds.groups
    host = json.loads(creds.config("agents-3-4").read_text())
    users = store.read_users(creds.folder)
    assert host["transport"]["auth"]["usrpwd"]["password"] == users["agents-3-4"]
    world = json.loads(creds.config("world").read_text())["access_control"]
    assert allowed(world, "agents-3-4", "put", "ingress") >= {"shoal/s/act/4"}
    with pytest.raises(store.CredentialsError, match="consecutive"):
        store.for_run(tmp_path / "c", "s", 5, groups=[(1, 3)])
