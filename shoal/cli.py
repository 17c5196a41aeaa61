"""The ``shoal`` command line: one entry point, a subcommand per component.

Each subcommand lives in its component's module, which exposes ``add_parser(subparsers)``
returning the subparser with ``func`` set (``func(args) -> int`` is the exit code). Argument
parsing stays here at the edge; the components' ``main`` functions take plain arguments.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# The module behind each subcommand (``module`` exposes ``add_parser``; ``module:function``
# names another registration function), in the order ``--help`` lists them. A command imports
# only its own module (the router's scipy alone costs most of a second), so that a launch with
# one process per agent stays quick; ``shoal --help`` imports none of them (see HELP).
COMMANDS: dict[str, str] = {
    "run": "shoal.launch.cli",
    "check": "shoal.preflight",
    "scenarios": "shoal.preflight:add_scenarios_parser",
    "world": "shoal.world.runtime.cli",
    "agent": "shoal.agents.cli",
    "router": "shoal.router.process",
    "analyze": "shoal.analyzer.process",
    "analyzer": "shoal.analyzer.process",
    "view": "shoal.analyzer.process",
    "ctl": "shoal.world.runtime.ctlclient",
    "kill": "shoal.kill",
    "hub": "shoal.bus.hub",
    "secure": "shoal.security.cli",
    "conform": "shoal.protocol.conform",
    "sweep": "shoal.analyzer.study.cli",
    "plot": "shoal.analyzer.study.cli",
    "table": "shoal.analyzer.study.cli",
    "evolve": "shoal.analyzer.study.cli",
}

HELP: dict[str, str] = {
    "run": "launch a scenario: world, router, analyzer and every agent",
    "check": "validate a scenario and summarise it (a dry run: nothing is started)",
    "scenarios": "list the packaged scenarios",
    "world": "run the world process for a scenario",
    "agent": "run a Python agent (or a host of several) against a running world",
    "router": "run the channel-model router for a scenario",
    "analyze": "compute live metrics, log the run, show rerun",
    "analyzer": "compute live metrics, log the run, show rerun",
    "view": "show a running simulation in rerun",
    "ctl": "pause, resume, step, stop or inspect a running world",
    "kill": "kill a running agent's process (fault injection)",
    "hub": "run a Zenoh router (WAN links, one access point for access control)",
    "secure": "write per-process credentials and access control for a scenario",
    "conform": "check a running agent of any language against protocol/SPEC.md",
    "sweep": "run a study: a scenario over a grid of values, with repeats",
    "plot": "plot a study's summary against one of its axes",
    "table": "print a study's summaries as a Markdown table",
    "evolve": "evolve scenario parameters between runs (Optuna NSGA-II)",
}
"""One line per command for ``shoal --help`` (each command's own parser has the full text)."""


def _register(name: str, subparsers: argparse._SubParsersAction) -> None:
    module, _, function = COMMANDS[name].partition(":")
    getattr(importlib.import_module(module), function or "add_parser")(subparsers)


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
    words = [] if argv is None else argv
    first = next((word for word in words if not word.startswith("-")), None)
    if first in COMMANDS:
        _register(first, subparsers)
    else:  # top-level help or an unknown command: names and one line each, nothing imported
        for name, text in HELP.items():
            subparsers.add_parser(name, help=text, add_help=False)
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
