"""``shoal hub``: a Zenoh router in this process, for links across networks and one access point.

Peers on one LAN find each other (``--discover``) or connect to the world (``--connect``); past
a router, a NAT or a firewall they need a fixed point that both sides reach. The hub is that
point: a Zenoh session in *router* mode (Zenoh's own router, in-process; no broker of shoal's
own) that listens on ``--listen`` (default ``tcp/0.0.0.0:7447``, ``tls/`` with a certificate in
its ``--config``) and forwards between everyone connected to it. The roles connect to it as
usual: ``--connect tcp/HUB:7447``, as peers (they also talk directly where they can) or with
``--zenoh-mode client`` (everything through the hub). A ``--config`` file gives it Zenoh's
``access_control`` and TLS, in one place: with the ``hub.json5`` that ``shoal secure`` writes,
the hub checks every client's credentials and enforces the rules of docs/security.md for all of
them. It runs until SIGINT or SIGTERM; it holds no simulation state, so it can be started before
or after any run and serves any number of sims.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from typing import Any

from shoal.bus.flags import add_network_arguments

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def main(args: argparse.Namespace) -> int:
    from shoal.bus.net import NetworkError, bound_endpoints, open_session, session_config

    if args.zenoh_mode not in (None, "router"):
        print(f"shoal hub: --zenoh-mode {args.zenoh_mode}: the hub is a Zenoh router (leave the "
              "flag out)", file=sys.stderr)
        return 2
    args.zenoh_mode = "router"
    try:
        if not args.listen:
            args.listen = default_listen(args.config)
        config = session_config(args, role="hub")
        session = open_session(config)
    except NetworkError as exc:
        print(f"shoal hub: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    endpoints = bound_endpoints(session, config)
    print(f"hub listening on {', '.join(endpoints) or '(no endpoint)'}"
          f"{' (multicast scouting on)' if args.discover else ''}", flush=True)
    stop.wait()
    session.close()
    print("hub stopped", flush=True)
    return 0


def default_listen(config_file: str | None) -> list[str]:
    """The hub's endpoints when ``--listen`` gives none.

    Those of its ``--config`` file, else port 7447 of every interface, ``tls/`` when the file
    holds a certificate (``shoal secure --mtls``: a plain TCP listener beside it would let a
    peer without one in).
    """
    import zenoh

    from shoal.bus.net import NetworkError, link_scheme

    if config_file is None:
        return [DEFAULT_LISTEN]
    try:
        config = zenoh.Config.from_file(config_file)
    except (zenoh.ZError, OSError, ValueError) as exc:
        raise NetworkError(f"--config {config_file}: {exc}") from exc
    given = json.loads(config.get_json("listen/endpoints"))
    if given != json.loads(zenoh.Config().get_json("listen/endpoints")):
        return []  # the file's own endpoints stand
    return [DEFAULT_LISTEN.replace("tcp/", f"{link_scheme(config)}/", 1)]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal hub``."""
    p = subparsers.add_parser(
        "hub", help="run a Zenoh router (WAN links, one access point for access control)",
        description="Run a Zenoh router in this process: a fixed point that peers on different "
                    "networks all reach. Start it where every host can reach it, then give "
                    "every shoal command --connect tcp/HUB:7447 (add --zenoh-mode client to "
                    "send everything through it). It listens on tcp/0.0.0.0:7447 unless "
                    "--listen or --config says otherwise, and runs until Ctrl-C or SIGTERM. "
                    "docs/runtime.md shows the three layouts.")
    add_network_arguments(p, role="hub")
    p.set_defaults(func=main)
    return p
