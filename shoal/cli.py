"""The ``shoal`` command line: one entry point, a subcommand per component.

Each subcommand lives in its component's module, which exposes ``add_parser(subparsers)``
returning the subparser with ``func`` set (``func(args) -> int`` is the exit code). Argument
parsing stays here at the edge; the components' ``main`` functions take plain arguments.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# The module behind each subcommand, in the order ``--help`` lists them. A command imports only
# its own module (the router's scipy alone costs most of a second), so that a launch with one
# process per agent stays quick; ``--help`` imports them all.
COMMANDS: dict[str, str] = {
    "run": "shoal.launcher",
    "world": "shoal.world.process",
    "agent": "shoal.agents.cli",
    "router": "shoal.router.process",
    "analyze": "shoal.analyzer.process",
    "analyzer": "shoal.analyzer.process",
    "view": "shoal.analyzer.process",
    "ctl": "shoal.world.runtime_ctlclient",
    "kill": "shoal.kill",
    "conform": "shoal.protocol.conform",
    "sweep": "shoal.analyzer.study.cli",
    "plot": "shoal.analyzer.study.cli",
    "evolve": "shoal.analyzer.study.cli",
}


def _modules_for(argv: list[str]) -> list[str]:
    """The command modules needed to parse ``argv``: one for a known command, else all."""
    first = next((word for word in argv if not word.startswith("-")), None)
    if first in COMMANDS and "--version" not in argv:
        return [COMMANDS[first]]
    return list(dict.fromkeys(COMMANDS.values()))


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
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
    for name in _modules_for([] if argv is None else argv):
        importlib.import_module(name).add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(words)
    args = parser.parse_args(words)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
