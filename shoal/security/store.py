"""The credentials folder of one sim: per-process Zenoh configs, passwords or certificates.

Layout (``credentials/<sim>/`` unless ``--out`` says otherwise; the folder is 0700 and every
file 0600, since each holds a secret)::

    manifest.json          sim, agent count, auth ("usrpwd" or "mtls"), hosts, agent hosts
                           (the slot groups of --per-process processes), creation time
    config/<name>.json5    the Zenoh config of the process <name> (pass it as --config)
    users.txt              usrpwd: every identity's name:password (the services' dictionary)
    zids.json              usrpwd: the Zenoh ids pinned for the services (see service_zids)
    ca.pem, ca.key         mtls: the CA (its key only signs; keep it off the run hosts if you can)
    certs/<name>.pem|.key  mtls: each identity's certificate and key

A config holds only what identity needs: a service's holds the dictionary's path (or the CA and
its certificate) and the access-control rules (:mod:`.acl`); an agent's its own user name and
password (or certificate) and no listen endpoint, so nothing can connect to an agent. Paths in
the configs are absolute (Zenoh reads them relative to the process's working directory): a
moved folder needs ``shoal secure`` again. Passwords come from :mod:`secrets` (the operating
system's random source): they are keys, not simulation draws, so they must not follow a seed.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import secrets
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from shoal.errors import ShoalError
from shoal.security import acl, pki
from shoal.security.identities import (
    SERVICES,
    Identity,
    all_identities,
    host_name,
    parse_name,
)

DEFAULT_ROOT = Path("credentials")
MANIFEST = "manifest.json"
USERS = "users.txt"
ZIDS = "zids.json"
AUTHS = ("usrpwd", "mtls")
FORMAT = 1


class CredentialsError(ShoalError):
    """A credentials folder is missing, incomplete or does not fit the run (the message says)."""


def default_folder(sim: str) -> Path:
    """``credentials/<sim>``: where ``shoal secure`` and ``shoal run --secure`` look by default."""
    return DEFAULT_ROOT / sim


@dataclass(frozen=True)
class Credentials:
    """A credentials folder that has been read and checked."""

    folder: Path
    sim: str
    agents: int
    auth: str
    hosts: tuple[str, ...]
    groups: tuple[tuple[int, ...], ...] = ()
    """The slots of each agent process that carries several (identity ``agents-A-B``)."""
    generations: tuple[tuple[str, int], ...] = ()
    """mTLS: identities whose certificate was re-issued, and how often (see :meth:`cert_name`)."""

    def cert_name(self, name: str) -> str:
        """The common name of identity ``name``'s current certificate.

        ``name``, then ``name.2``, ``name.3`` .. after each ``--rotate``. The access control
        lists only the current one, so a re-issued certificate revokes the one before it, with
        the same CA: the old one still passes the TLS handshake, but matches no subject.
        """
        generation = dict(self.generations).get(name, 1)
        return name if generation <= 1 else f"{name}.{generation}"

    @property
    def mtls(self) -> bool:
        return self.auth == "mtls"

    @property
    def scheme(self) -> str:
        """The link protocol of every endpoint: ``tls`` with certificates, else ``tcp``."""
        return "tls" if self.mtls else "tcp"

    def config(self, name: str) -> Path:
        """The Zenoh config file of identity ``name`` (CredentialsError if it has none)."""
        who = parse_or_fail(name, self.agents, self.folder)
        if len(who.ids) > 1 and who.ids not in self.groups:
            raise CredentialsError(f"{self.folder}: no identity {name} (a process carrying "
                                   f"slots {who.ids[0]}..{who.ids[-1]}): `shoal secure "
                                   "SCENARIO --per-process K` makes the agent hosts' identities")
        path = self.folder / "config" / f"{name}.json5"
        if not path.is_file():
            raise CredentialsError(f"{path}: missing (run `shoal secure` again)")
        return path

    def identities(self) -> list[Identity]:
        return all_identities(self.agents, self.groups)

    def agent_config(self, agent_id: int) -> Path:
        return self.config(f"agent-{agent_id}")


def parse_or_fail(name: str, agents: int, folder: Path) -> Identity:
    try:
        return parse_name(name, agents)
    except ValueError as exc:
        raise CredentialsError(f"{folder}: {exc}") from None


# -- writing ----------------------------------------------------------------------------------
def _write_secret(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` readable by its owner only (0600), replacing what was there."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(data.encode() if isinstance(data, str) else data)
    os.replace(tmp, path)


def _password() -> str:
    return secrets.token_urlsafe(24)


def _tls_section(folder: Path, who: Identity) -> dict[str, Any]:
    cert, key = folder / "certs" / f"{who.name}.pem", folder / "certs" / f"{who.name}.key"
    tls: dict[str, Any] = {"root_ca_certificate": str(folder / "ca.pem"), "enable_mtls": True,
                           "verify_name_on_connect": True,
                           "connect_certificate": str(cert), "connect_private_key": str(key)}
    if who.listens:
        tls |= {"listen_certificate": str(cert), "listen_private_key": str(key)}
    return tls


def process_config(creds: Credentials, who: Identity, passwords: dict[str, str],
                   rules: dict[str, Any] | None) -> dict[str, Any]:
    """The Zenoh config of one process (JSON, which Zenoh reads as JSON5)."""
    folder = creds.folder
    config: dict[str, Any] = {"mode": "peer"}
    if creds.mtls:
        config["transport"] = {"link": {"tls": _tls_section(folder, who)}}
    else:
        usrpwd: dict[str, Any] = {"user": who.name, "password": passwords[who.name]}
        if who.listens:
            usrpwd["dictionary_file"] = str(folder / USERS)
        config["transport"] = {"auth": {"usrpwd": usrpwd}}
    if not who.listens:
        config["listen"] = {"endpoints": []}  # nothing may connect to an agent or the operator
    if who.listens and rules is not None:
        config["access_control"] = rules
    return config


def _write_configs(creds: Credentials, passwords: dict[str, str]) -> None:
    people = creds.identities()
    zids = None if creds.mtls else service_zids(creds.folder)
    names = {who.name: creds.cert_name(who.name) for who in people} if creds.mtls else None
    rules = acl.access_control(creds.sim, people, mtls=creds.mtls, service_zids=zids,
                               common_names=names)
    for who in people:
        config = process_config(creds, who, passwords, rules)
        if zids and who.name in zids:
            config["id"] = zids[who.name]
        text = json.dumps(config, indent=1)
        _write_secret(creds.folder / "config" / f"{who.name}.json5", text + "\n")


def service_zids(folder: Path) -> dict[str, str]:
    """The Zenoh ids pinned for the services of a usrpwd folder (made on first use).

    With passwords, a service sees no user name on a link it opened itself (to the world, or
    between router and analyzer); the access control knows those peers by these ids instead.
    """
    path = folder / ZIDS
    if path.is_file():
        zids = json.loads(_read(path))
        if set(zids) == set(SERVICES):
            return {k: str(v) for k, v in zids.items()}
    zids = {name: "1" + secrets.token_hex(15) for name in SERVICES}  # a zid is never 0
    _write_secret(path, json.dumps(zids, indent=1) + "\n")
    return zids


def _write_users(folder: Path, passwords: dict[str, str]) -> None:
    _write_secret(folder / USERS, "".join(f"{n}:{p}\n" for n, p in passwords.items()))


def _issue(creds: Credentials, ca: pki.Pem, names: Iterable[str], days: int) -> None:
    """Certificates for ``names``: only the services' name hosts (only they are dialled)."""
    for name in names:
        who = parse_or_fail(name, creds.agents, creds.folder)
        pem = pki.issue(ca, creds.cert_name(name), creds.hosts if who.listens else (), days)
        _write_secret(creds.folder / "certs" / f"{name}.pem", pem.cert)
        _write_secret(creds.folder / "certs" / f"{name}.key", pem.key)


def create(folder: Path, sim: str, agents: int, *, mtls: bool = False,
           hosts: Sequence[str] = (), days: int = 365, force: bool = False,
           groups: Iterable[Sequence[int]] = ()) -> Credentials:
    """Write a new credentials folder for ``sim`` with ``agents`` agent slots.

    ``groups``: the slots of each agent process that carries several (``--per-process``); each
    gets an identity ``agents-A-B`` of its own. An existing folder is replaced only with
    ``force`` (every credential in it is then new: that is the rotation of everything,
    docs/security.md).
    """
    folder = Path(folder).expanduser().resolve()
    if (folder / MANIFEST).exists() and not force:
        raise CredentialsError(f"{folder}: credentials exist already; --force replaces them "
                               "all (the running services keep the old ones until restarted)")
    if folder.exists() and not folder.is_dir():
        raise CredentialsError(f"{folder}: exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    folder.chmod(0o700)
    (folder / ZIDS).unlink(missing_ok=True)  # new session ids too: nothing of the old set stays
    creds = Credentials(folder, sim, agents, "mtls" if mtls else "usrpwd",
                        tuple(dict.fromkeys([*pki.DEFAULT_HOSTS, *hosts])),
                        _groups(groups, agents, folder))
    names = [who.name for who in creds.identities()]
    passwords: dict[str, str] = {}
    if mtls:
        ca = pki.make_ca(sim, days)
        _write_secret(folder / "ca.pem", ca.cert)
        _write_secret(folder / "ca.key", ca.key)
        _issue(creds, ca, names, days)
        (folder / USERS).unlink(missing_ok=True)
    else:
        passwords = {name: _password() for name in names}
        _write_users(folder, passwords)
    _write_configs(creds, passwords)
    _write_manifest(creds, days)
    return creds


def _write_manifest(creds: Credentials, days: int) -> None:
    manifest = {"format": FORMAT, "sim": creds.sim, "agents": creds.agents, "auth": creds.auth,
                "hosts": list(creds.hosts), "groups": [list(g) for g in creds.groups],
                "generations": dict(creds.generations),
                "days": days, "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")}
    _write_secret(creds.folder / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def _groups(groups: Iterable[Sequence[int]], agents: int,
            folder: Path) -> tuple[tuple[int, ...], ...]:
    """The agent hosts of several consecutive slots, checked, in order, without repeats."""
    out: list[tuple[int, ...]] = []
    for group in groups:
        ids = tuple(int(i) for i in group)
        if len(ids) < 2:
            continue
        if ids != tuple(range(ids[0], ids[0] + len(ids))) or not 0 <= ids[0] < ids[-1] < agents:
            raise CredentialsError(f"{folder}: agent host {list(ids)}: expected consecutive "
                                   f"slots of 0..{agents - 1}")
        if ids not in out:
            out.append(ids)
    return tuple(out)


def add_groups(creds: Credentials, groups: Iterable[Sequence[int]]) -> Credentials:
    """``creds`` with identities for the agent hosts of ``groups`` it lacks.

    The folder's services must then be restarted, as after a rotation: they read the rules at
    start.
    """
    wanted = _groups(groups, creds.agents, creds.folder)
    new = [g for g in wanted if g not in creds.groups]
    if not new:
        return creds
    creds = replace(creds, groups=(*creds.groups, *new))
    names = [host_name(g) for g in new]
    days = int(json.loads(_read(creds.folder / MANIFEST)).get("days", 365))
    if creds.mtls:
        ca = pki.Pem((creds.folder / "ca.pem").read_bytes(), _read(creds.folder / "ca.key"))
        _issue(creds, ca, names, days)
        passwords: dict[str, str] = {}
    else:
        passwords = read_users(creds.folder) | {name: _password() for name in names}
        _write_users(creds.folder, passwords)
    _write_configs(creds, passwords)
    _write_manifest(creds, days)
    return creds


def rotate(creds: Credentials, names: Sequence[str], *, days: int = 365) -> list[str]:
    """New password (or certificate) for each identity of ``names``; the configs rewritten.

    With passwords the old one stops working once the services restart (they read the
    dictionary at start). With certificates the new one has a new common name
    (:meth:`Credentials.cert_name`) and the rules list only that one, so the old certificate,
    still signed by the CA, can do nothing once the services restart (Zenoh checks no
    revocation list; this allow-list is the revocation).
    """
    who = [parse_or_fail(name, creds.agents, creds.folder).name for name in names]
    if creds.mtls:
        counts = dict(creds.generations)
        for name in who:
            counts[name] = counts.get(name, 1) + 1
        creds = replace(creds, generations=tuple(sorted(counts.items())))
        ca = pki.Pem((creds.folder / "ca.pem").read_bytes(), _read(creds.folder / "ca.key"))
        _issue(creds, ca, who, days)
        passwords: dict[str, str] = {}
    else:
        passwords = read_users(creds.folder)
        passwords |= {name: _password() for name in who}
        _write_users(creds.folder, passwords)
    _write_configs(creds, passwords)
    _write_manifest(creds, days)
    return who


# -- reading ----------------------------------------------------------------------------------
def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise CredentialsError(f"{path}: {exc.strerror or exc} (run `shoal secure` again)") \
            from None


def read_users(folder: Path) -> dict[str, str]:
    """The dictionary ``name:password`` of a usrpwd folder."""
    users: dict[str, str] = {}
    for number, line in enumerate(_read(folder / USERS).decode().splitlines(), 1):
        name, sep, password = line.strip().partition(":")
        if not sep or not name or not password:
            raise CredentialsError(f"{folder / USERS}:{number}: expected name:password")
        users[name] = password
    return users


def load(folder: Path | str) -> Credentials:
    """Read and check a credentials folder (CredentialsError naming what is wrong)."""
    folder = Path(folder).expanduser().resolve()
    if not folder.is_dir():
        raise CredentialsError(f"{folder}: no credentials folder (make one with "
                               "`shoal secure SCENARIO`)")
    try:
        manifest = json.loads(_read(folder / MANIFEST))
        creds = Credentials(folder, str(manifest["sim"]), int(manifest["agents"]),
                            str(manifest["auth"]), tuple(manifest.get("hosts", ())),
                            _groups(manifest.get("groups", ()), int(manifest["agents"]),
                                    folder),
                            tuple(sorted((str(k), int(v)) for k, v in
                                         dict(manifest.get("generations", {})).items())))
    except (ValueError, KeyError, TypeError) as exc:
        raise CredentialsError(f"{folder / MANIFEST}: not a shoal credentials manifest "
                               f"({exc})") from None
    if creds.auth not in AUTHS:
        raise CredentialsError(f"{folder / MANIFEST}: auth {creds.auth!r}: expected one of "
                               f"{', '.join(AUTHS)}")
    needed = [folder / "config" / f"{w.name}.json5" for w in creds.identities()]
    needed.append(folder / USERS) if not creds.mtls else needed.append(folder / "ca.pem")
    missing = [p for p in needed if not p.is_file()]
    if missing:
        raise CredentialsError(f"{missing[0]}: missing ({len(missing)} files missing in all; "
                               "run `shoal secure --force` to make the folder again)")
    return creds


def for_run(folder: Path | str | None, sim: str, agents: int, *, mtls: bool = False,
            groups: Iterable[Sequence[int]] = ()) -> Credentials:
    """The credentials ``shoal run --secure`` uses: the folder's, made first if it has none.

    A folder made for another sim or another number of agents is refused, naming both, so
    that a run never starts with rules that leave a slot out. ``groups`` are the run's agent
    processes of several slots: those the folder has no identity for are added to it.
    """
    path = Path(folder) if folder is not None else default_folder(sim)
    if not (path / MANIFEST).exists():
        return create(path, sim, agents, mtls=mtls, groups=groups)
    creds = load(path)
    if creds.sim != sim or creds.agents != agents:
        raise CredentialsError(
            f"{creds.folder}: made for sim {creds.sim!r} with {creds.agents} agents, but this "
            f"run is sim {sim!r} with {agents}; run `shoal secure SCENARIO --force` (or give "
            "--credentials DIR)")
    if mtls and not creds.mtls:
        raise CredentialsError(f"{creds.folder}: holds passwords, not certificates; "
                               "`shoal secure SCENARIO --mtls --force` makes certificates")
    return add_groups(creds, groups)
