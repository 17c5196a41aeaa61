"""The networking flags every shoal command takes, and the session configuration they give.

:func:`add_network_arguments` adds them to a command's parser (the flags and their defaults are
described in :mod:`shoal.bus.net`, which turns them into a ``zenoh.Config``);
:func:`shoal.bus.net.config_from_args` is that configuration for the parsed arguments. Adding
the flags imports no Zenoh, so a command's ``--help`` stays quick.
"""

from __future__ import annotations

import argparse
from typing import Literal

MODES = ("peer", "client", "router")
"""Zenoh session modes (``--mode`` / ``--zenoh-mode``)."""
Role = Literal["hub", "member"]


def add_network_arguments(
    parser: argparse.ArgumentParser, *, role: Role | None = None
) -> argparse.ArgumentParser:
    """Add the shared networking flags (``--mode``, ``--connect``, ...) to ``parser``.

    Flags the parser already has are left alone: a command whose ``--mode`` means something else
    (``shoal world --mode lockstep``) gets the Zenoh mode as ``--zenoh-mode`` only, and one that
    defines its own ``--sim`` keeps it. ``--zenoh-mode`` is accepted everywhere. ``role`` is what
    :func:`config_from_args` configures (``"hub"`` for the world); by default it is ``"hub"`` for
    the ``world`` command and ``"member"`` for every other.
    """
    taken = set(parser._option_string_actions)  # argparse has no public "has option"
    group = parser.add_argument_group("networking (Zenoh)")
    mode_flags = ["--zenoh-mode"] if "--mode" in taken else ["--mode", "--zenoh-mode"]
    group.add_argument(
        *mode_flags, dest="zenoh_mode", choices=MODES, default=None,
        help="Zenoh session mode (default peer)",
    )
    group.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT",
        help="endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable)",
    )
    group.add_argument(
        "--listen", action="append", default=[], metavar="ENDPOINT",
        help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)",
    )
    group.add_argument("--config", metavar="FILE", default=None, help="Zenoh JSON5 config file")
    group.add_argument(
        "--discover", action="store_true",
        help="turn LAN multicast scouting on (several machines, no endpoints needed)",
    )
    if "--sim" not in taken:
        group.add_argument(
            "--sim", metavar="NAME", default=None,
            help="simulation name: keys live under shoal/NAME/ "
            "(default $SHOAL_SIM or the default scenario's name)",
        )
    if role is None:
        role = "hub" if parser.prog.split()[-1] == "world" else "member"
    parser.set_defaults(net_role=role)
    return parser
