"""The ``shoal`` command line: one entry point, a subcommand per component.

Each subcommand lives in its component's module, which exposes ``add_parser(subparsers)``
returning the subparser with ``func`` set (``func(args) -> int`` is the exit code). Argument
parsing stays here at the edge; the components' ``main`` functions take plain arguments.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that contribute subcommands, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "shoal.protocol.conform",
    "shoal.world.process",
    "shoal.world.runtime_ctlclient",
    "shoal.router.process",
    "shoal.agents.cli",
    "shoal.launcher",
    "shoal.kill",
    "shoal.analyzer.process",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shoal",
        description=(
            "shoal: simulate self-organising swarms of underwater robots and sensor nodes "
            "over Eclipse Zenoh. Run `shoal COMMAND --help` for each command."
        ),
    )
    from shoal import __version__

    parser.add_argument("--version", action="version", version=f"shoal {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
