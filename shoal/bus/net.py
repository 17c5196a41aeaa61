"""Zenoh networking shared by every shoal process: flags, session configuration, opening.

Every command takes the same flags as Zenoh's own examples (:mod:`shoal.bus.flags`):

- ``--mode peer|client|router`` (default ``peer``; also ``--zenoh-mode``, the only spelling on
  commands whose ``--mode`` is the clock mode: ``shoal world``, ``shoal run``),
- ``--connect ENDPOINT`` and ``--listen ENDPOINT`` (repeatable, e.g. ``tcp/10.0.0.5:7447``),
- ``--config FILE`` (a Zenoh JSON5 configuration file, loaded first; the flags patch it),
- ``--discover`` (turn LAN multicast scouting on: for several machines with no endpoints),
- ``--sim NAME`` (all keys live under ``shoal/<NAME>/``; default ``$SHOAL_SIM``, else the
  default scenario's name, as ``shoal world`` does with no scenario).

Wiring on one machine (the default, no flags): the **world is the hub**: it listens on
``tcp/127.0.0.1:<port>`` and every other process (agents, router, analyzer, ``shoal ctl``)
connects to that endpoint and listens on an ephemeral loopback port of its own, so that gossip
(on by default in peer mode) lets the peers connect to one another directly. Multicast scouting is
off. ``<port>`` is the one a running ``shoal run`` of the same ``--sim`` recorded in its run-state
file (see ``shoal.runstate``), else ``DEFAULT_PORT`` (7447). ``shoal run`` uses 7447 when it is
free and any free port otherwise, and passes ``--listen``/``--connect`` to its children.

Across machines: ``--discover`` on every process (multicast scouting finds the peers; everyone
listens on all interfaces), or explicit ``--connect tcp/<world host>:7447`` with the world
started with ``--listen tcp/0.0.0.0:7447``. A process whose ``--connect`` names another host
and that has no ``--listen`` listens on an ephemeral port of every interface
(``tcp/0.0.0.0:0``), not of loopback: the peers of other hosts learn that endpoint by gossip
and open their links to it (an agent's ``tx`` reaches a router on another host that way).

Liveness: the session announces a 1000 ms lease with 4 keep-alives per lease, so a hung or cut-off
peer is seen gone after about 0.8 s (a killed process's socket closes at once). Connect retries
start at 100 ms, so a process started before the world reaches it soon after the world is up.

With ``--config FILE``, shoal's defaults apply only where the file left Zenoh's own default in
place; explicit flags always win. The files ``shoal secure`` writes (docs/security.md) set the
credentials, the access control and, for an agent, no listen endpoint; one that carries a TLS
certificate turns shoal's default endpoints into ``tls/`` ones (:func:`link_scheme`).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import zenoh

from shoal.bus.flags import MODES, Role
from shoal.errors import ShoalError

DEFAULT_PORT = 7447
DEFAULT_SIM = "shoal"  # only if the default scenario cannot be read
LOOPBACK = "127.0.0.1"
ANY = "0.0.0.0"
LEASE_MS = 1000
KEEP_ALIVE = 4
RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}

_SIM_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")


class NetworkError(ShoalError):
    """A networking option is invalid or a session cannot be opened; the message says which."""


@dataclass(frozen=True)
class NetworkOptions:
    """The networking flags of one process (what :mod:`shoal.bus.flags` parses)."""

    mode: str | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config: str | None = None
    discover: bool = False
    sim: str = field(default_factory=lambda: default_sim())

    @classmethod
    def coerce(
        cls, source: NetworkOptions | argparse.Namespace | Mapping[str, Any]
    ) -> NetworkOptions:
        """Options from parsed arguments, a mapping of the same fields, or options themselves."""
        if isinstance(source, NetworkOptions):
            return source
        get = source.get if isinstance(source, Mapping) else lambda k, d=None: getattr(source, k, d)
        sim = get("sim") or default_sim()
        mode = get("zenoh_mode")
        if mode is None and isinstance(source, Mapping):
            mode = source.get("mode")
        options = cls(
            mode=mode,
            connect=tuple(get("connect") or ()),
            listen=tuple(get("listen") or ()),
            config=get("config"),
            discover=bool(get("discover", False)),
            sim=str(sim),
        )
        options.check()
        return options

    def check(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise NetworkError(f"--mode: expected one of {', '.join(MODES)}, got {self.mode!r}")
        check_sim_name(self.sim)
        for flag, endpoints in (("--connect", self.connect), ("--listen", self.listen)):
            for endpoint in endpoints:
                if "/" not in endpoint:
                    raise NetworkError(
                        f"{flag}: expected an endpoint like tcp/127.0.0.1:7447, got {endpoint!r}"
                    )

    def to_argv(self) -> list[str]:
        """These options as command-line flags (for starting a child process)."""
        argv: list[str] = ["--sim", self.sim]
        if self.mode:
            argv += ["--zenoh-mode", self.mode]
        for endpoint in self.connect:
            argv += ["--connect", endpoint]
        for endpoint in self.listen:
            argv += ["--listen", endpoint]
        if self.config:
            argv += ["--config", self.config]
        if self.discover:
            argv.append("--discover")
        return argv


def check_sim_name(sim: str) -> str:
    """``sim`` if it is usable as one key chunk (letters, digits, ``_ . -``), else NetworkError."""
    if not _SIM_NAME.match(sim):
        raise NetworkError(
            f"--sim: expected a name of letters, digits, '_', '.' or '-', got {sim!r}"
        )
    return sim


def config_from_args(args: argparse.Namespace, *, role: Role | None = None) -> zenoh.Config:
    """The session configuration for parsed arguments (role as registered, unless given)."""
    return session_config(args, role=role or getattr(args, "net_role", "member"))


def default_config(*, role: Role = "hub") -> zenoh.Config:
    """The configuration with no flags at all (for the world, unless ``role`` says otherwise)."""
    return session_config(NetworkOptions(), role=role)


_default_sim: str | None = None


def default_sim() -> str:
    """``$SHOAL_SIM``, else the default scenario's ``[simulation] name`` (what the world uses)."""
    global _default_sim
    env = os.environ.get("SHOAL_SIM")
    if env:
        return env
    if _default_sim is None:
        try:
            from shoal.scenarios import load

            _default_sim = load(None).simulation.name
        except Exception:  # a broken default scenario must not break networking
            _default_sim = DEFAULT_SIM
    return _default_sim


def hub_endpoint(sim: str) -> str:
    """The loopback endpoint of ``sim``'s world on this machine (run-state, else the default)."""
    from shoal.runstate import read_run_state

    state = read_run_state(sim)
    if state is not None:
        return state.endpoint
    return f"tcp/{LOOPBACK}:{DEFAULT_PORT}"


def port_free(port: int, host: str = LOOPBACK) -> bool:
    """Whether a TCP listener could bind ``host:port`` now (as Zenoh does, with SO_REUSEADDR)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError:
            return False
    return True


def report_bound_ports(config: zenoh.Config) -> None:
    """Let a session that listens on port 0 tell which port it got (see :func:`bound_endpoints`).

    The kernel picks the port when Zenoh binds it, so two runs started at once never race for
    one; the session's own admin space (read-only) is the only place the bound port shows.
    """
    try:
        listen = json.loads(config.get_json("listen/endpoints")) or []
    except (zenoh.ZError, ValueError):
        return
    if isinstance(listen, dict):  # per-mode form {peer: [...], router: [...]}
        listen = [e for v in listen.values() for e in (v or [])]
    if any(str(e).split("#")[0].endswith(":0") for e in listen):
        _set(config, "adminspace/enabled", True)


def bound_endpoints(session: zenoh.Session, config: zenoh.Config) -> list[str]:
    """The endpoints ``session`` (opened with ``config``) listens on, with the bound ports.

    Read from the session's admin space when :func:`report_bound_ports` enabled it (an endpoint
    with port 0); otherwise the configured endpoints are the bound ones.
    """
    try:
        listen = json.loads(config.get_json("listen/endpoints")) or []
        admin = json.loads(config.get_json("adminspace/enabled"))
    except (zenoh.ZError, ValueError):
        return []
    if isinstance(listen, dict):
        listen = [e for v in listen.values() for e in (v or [])]
    if admin:
        try:
            for reply in session.get(f"@/{session.info.zid()}/*", timeout=2.0):
                if reply.ok is not None:
                    info = json.loads(reply.ok.payload.to_bytes())
                    if isinstance(info, dict) and info.get("locators"):
                        return [str(x) for x in info["locators"]]
        except (zenoh.ZError, ValueError):
            pass
    return [str(e) for e in listen]


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port the kernel says is free now (bind port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def _default_json(key: str) -> Any:
    return json.loads(zenoh.Config().get_json(key))


def _untouched(config: zenoh.Config, key: str) -> bool:
    """True when ``config`` still holds Zenoh's default at ``key`` (so shoal's may replace it)."""
    try:
        return json.loads(config.get_json(key)) == _default_json(key)
    except (zenoh.ZError, ValueError):
        return True


def _set(config: zenoh.Config, key: str, value: Any) -> None:
    config.insert_json5(key, json.dumps(value))


def session_config(
    source: NetworkOptions | argparse.Namespace | Mapping[str, Any], *, role: Role = "member"
) -> zenoh.Config:
    """The Zenoh configuration for a process of ``role`` with the given networking options.

    ``role="hub"`` is the world: with no ``--listen`` it listens on the sim's loopback endpoint.
    ``role="member"`` is everyone else: with no ``--connect`` it connects to that endpoint.
    """
    options = NetworkOptions.coerce(source)
    if options.config:
        try:
            config = zenoh.Config.from_file(options.config)
        except (zenoh.ZError, OSError, ValueError) as exc:
            raise NetworkError(f"--config {options.config}: {exc}") from exc
        from_file = True
    else:
        config = zenoh.Config()
        from_file = False

    def default(key: str, value: Any) -> None:
        if not from_file or _untouched(config, key):
            _set(config, key, value)

    if options.mode:
        _set(config, "mode", options.mode)
    mode = json.loads(config.get_json("mode")) or "peer"

    if options.discover:
        _set(config, "scouting/multicast/enabled", True)
    else:
        default("scouting/multicast/enabled", False)
    default("transport/link/tx/lease", LEASE_MS)
    default("transport/link/tx/keep_alive", KEEP_ALIVE)
    default("connect/retry", RETRY)

    scheme = link_scheme(config)
    reached = options.discover or reaches_other_hosts(options.connect)
    base = f"{scheme}/{ANY if reached else LOOPBACK}"
    if options.listen:
        _set(config, "listen/endpoints", list(options.listen))
    elif mode == "client":
        default("listen/endpoints", [])
    elif role == "hub" and not options.connect:
        port = DEFAULT_PORT if options.discover else _hub_port(options.sim)
        default("listen/endpoints", [f"{base}:{port}"])
    else:
        default("listen/endpoints", [f"{base}:0"])

    if options.connect:
        _set(config, "connect/endpoints", list(options.connect))
    elif role == "member" and not options.discover:
        hub = hub_endpoint(options.sim)
        default("connect/endpoints", [f"{scheme}/{hub.partition('/')[2]}"])
    return config


def reaches_other_hosts(endpoints: Iterable[str]) -> bool:
    """Whether any of ``endpoints`` names a host other than this one's loopback.

    A process that connects across hosts must also be reachable from them: peers learn each
    other's listening endpoints by gossip and open the links between themselves (Zenoh peers
    do not forward for one another), so a loopback-only listener would cut it off from every
    peer on another host but the one it dialled.
    """
    for endpoint in endpoints:
        address = endpoint.partition("/")[2].split("#")[0].rsplit(":", 1)[0].strip("[]")
        if address not in ("localhost", "::1") and not address.startswith("127."):
            return True
    return False


def link_scheme(config: zenoh.Config) -> str:
    """``tls`` when ``config`` has a TLS root certificate (``shoal secure --mtls``), else ``tcp``.

    Shoal's default endpoints follow it, so a process given a certificate listens and connects
    with TLS only: a plain TCP listener beside it would let a peer without one in.
    """
    try:
        ca = json.loads(config.get_json("transport/link/tls/root_ca_certificate"))
    except (zenoh.ZError, ValueError):
        return "tcp"
    return "tls" if ca else "tcp"


def _hub_port(sim: str) -> int:
    endpoint = hub_endpoint(sim)
    return int(endpoint.rsplit(":", 1)[1])


_log_ready = False


def open_session(
    source: NetworkOptions | argparse.Namespace | Mapping[str, Any] | zenoh.Config,
    *,
    role: Role = "member",
) -> zenoh.Session:
    """Open a Zenoh session (initialising Zenoh's log once, at ``error`` unless RUST_LOG says)."""
    global _log_ready
    if not _log_ready:
        zenoh.init_log_from_env_or("error")
        _log_ready = True
    config = source if isinstance(source, zenoh.Config) else session_config(source, role=role)
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        raise NetworkError(f"cannot open a Zenoh session: {exc}") from exc


def undeclare_all(entities: Iterable[Any]) -> None:
    """Undeclare Zenoh entities (publishers, subscribers, queryables, tokens) on the way out.

    Each may already be gone with its session, or its session closing: that is no error when
    shutting down, and one failure must not leave the others declared.
    """
    for entity in entities:
        try:
            entity.undeclare()
        except Exception:  # noqa: BLE001, S110 - already gone with the session
            pass


def wait_until_reachable(session: zenoh.Session, key: str, timeout: float,
                         stop: Any = None, payload: bytes | None = None) -> bool:
    """Query ``key`` until some queryable answers (True), ``timeout`` passes or ``stop`` is set.

    ``payload`` is the query's body: a queryable that checks its requests (``world/ctl``) needs
    a valid one, or each probe is counted as a rejected message.

    Zenoh sends a session's declarations in order on each link, so once a query to the world
    (e.g. its ``world/ctl``) has been answered, the subscribers this session declared before it
    are known to the world: samples it puts from then on reach them. Without that round trip,
    "declared" only means "will be routed once the link is up".
    """
    import time

    deadline = time.monotonic() + timeout
    while True:
        for reply in session.get(key, payload=payload, timeout=min(1.0, max(timeout, 0.05))):
            if reply.ok is not None:
                return True
        if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
            return False
        time.sleep(0.05)
