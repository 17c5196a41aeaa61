"""Network flags and the Zenoh session config for the conformance checker.

The same flags as every shoal command (and Zenoh's examples): ``--connect``, ``--listen``,
``--mode``, ``--config FILE`` (Zenoh JSON5), ``--discover``. Without ``--discover``, multicast
scouting is off, so a checker on one machine talks only to the endpoints it is given.
"""

from __future__ import annotations

import argparse
import json
from typing import Any


def add_network_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--connect/--listen/--mode/--config/--discover`` to ``parser``."""
    net = parser.add_argument_group("network")
    net.add_argument("--connect", "-e", action="append", default=[], metavar="ENDPOINT",
                     help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    net.add_argument("--listen", "-l", action="append", default=[], metavar="ENDPOINT",
                     help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    net.add_argument("--mode", "-m", choices=("peer", "client", "router"), default="peer",
                     help="zenoh session mode (default peer)")
    net.add_argument("--config", "-c", metavar="FILE", help="a Zenoh JSON5 config file")
    net.add_argument("--discover", action="store_true",
                     help="turn LAN multicast scouting on (off by default)")


def session_config(args: argparse.Namespace) -> Any:
    """A ``zenoh.Config`` from the parsed network flags (flags override the file)."""
    import zenoh

    conf = zenoh.Config.from_file(args.config) if args.config else zenoh.Config()
    conf.insert_json5("mode", json.dumps(args.mode))
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps(args.connect))
        conf.insert_json5("connect/retry", json.dumps({"period_init_ms": 100,
                                                       "period_max_ms": 1000}))
    if args.listen:
        conf.insert_json5("listen/endpoints", json.dumps(args.listen))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(bool(args.discover)))
    conf.insert_json5("transport/link/tx/lease", "1000")
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    return conf
