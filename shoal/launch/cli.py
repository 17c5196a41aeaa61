"""``shoal run``'s command line: flags, their ranges, the hand-over to the launcher's ``main``.

Kept apart from the launcher (:mod:`shoal.launch.launcher`, imported only once the flags are
parsed) so that ``shoal run --help`` imports nothing heavy (no Zenoh, no numpy): every number is
range-checked by :mod:`shoal.argtypes` while the flags are parsed. The settings both sides share
are :mod:`shoal.launch.options`.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from shoal.argtypes import OVERRIDE_SEED, PORT, add_scenario_arguments, count
from shoal.launch.options import RunOptions
from shoal.world.runtime.priority import add_priority_argument

ANALYZER_FLAGS = (("--rerun", False), ("--save", True), ("--web", False), ("--viewer-url", True),
                  ("--grpc-port", True), ("--web-port", True), ("--no-log", False))
"""``shoal run`` flags passed through to ``shoal analyzer`` (flag, takes a value)."""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal run``."""
    from shoal.bus.flags import add_network_arguments

    p = subparsers.add_parser(
        "run", help="launch a scenario: world, router, analyzer and every agent",
        description="Check the scenario, start the world, the router and analyzer (when "
                    "present) and every agent as separate processes, show progress, stop "
                    "cleanly and summarise the run. Each run gets its own folder under "
                    "runs/ (logs, run-state, run log) and its own port: runs never collide.")
    add_scenario_arguments(p, seed=OVERRIDE_SEED, lists=True)
    p.add_argument("--ticks", type=count(1), default=None, metavar="N",
                   help="stop after N ticks (default: the scenario's duration)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="clock mode (default: the scenario's)")
    p.add_argument("--sim", default=None, help="simulation name (default: the scenario's)")
    p.add_argument("--per-process", type=count(1), default=1, metavar="K",
                   help="host up to K consecutive agents of a Python or Rust group per process "
                        "(`shoal agent --count K` or `shoal-host --count K`; a group's own "
                        "`command` always runs one process per agent). Default 1: faster with "
                        "more, but a kill then takes the whole host down; docs/runtime.md")
    p.add_argument("--agents", type=count(1), default=None, metavar="N",
                   help="grow the scenario to N agents at its own density: the largest group "
                        "takes the difference, the terrain and the placements grow by "
                        "sqrt(N / its agents), the join and lockstep timeouts with N; the "
                        "grown file is written to the run folder (docs/runtime.md)")
    p.add_argument("--language", choices=("python", "rust"), default=None,
                   help="run every agent group in this language (rust: the kinds' packaged "
                        "Rust behaviours in shoal-host, `make rust`)")
    p.add_argument("--no-router", action="store_true", help="do not start the router")
    p.add_argument("--no-analyzer", action="store_true", help="do not start the analyzer")
    p.add_argument("--quiet", action="store_true",
                   help="no progress display (start line and summary stay)")
    add_priority_argument(p, "--world-priority")
    p.add_argument("--run-dir", metavar="DIR", default=None,
                   help="the run folder: logs, run-state and run log (default: a new "
                        "runs/<sim>-<UTC time>/)")
    p.add_argument("--runs", metavar="ROOT", default="runs",
                   help="folder for new run folders (default: runs)")
    _add_security_flags(p)
    g = p.add_argument_group("analyzer (passed to shoal analyzer; see docs/analyzer.md)")
    g.add_argument("--rerun", action="store_true",
                   help="stream to a native rerun viewer (needs a display)")
    g.add_argument("--save", metavar="FILE.rrd", help="record the run to an .rrd file")
    g.add_argument("--web", action="store_true", help="serve the rerun web viewer")
    g.add_argument("--viewer-url", metavar="URL", help="stream to a running rerun viewer")
    g.add_argument("--grpc-port", type=PORT, metavar="PORT")
    g.add_argument("--web-port", type=PORT, metavar="PORT")
    g.add_argument("--no-log", action="store_true", help="keep no run log")
    add_network_arguments(p)
    p.set_defaults(func=_run_cli)
    return p


def _add_security_flags(p: argparse.ArgumentParser) -> None:
    s = p.add_argument_group("security (docs/security.md)")
    s.add_argument("--secure", action="store_true",
                   help="give every process its own identity and enforce access control: agent N "
                        "may act only for itself, only the operator may control the world, a "
                        "peer without credentials cannot connect (credentials made by `shoal "
                        "secure` when the folder has none)")
    s.add_argument("--credentials", metavar="DIR", default=None,
                   help="with --secure: the credentials folder (default: credentials/<sim>)")
    s.add_argument("--mtls", action="store_true",
                   help="with --secure: make certificates (TLS links) if the folder has none")


def _run_cli(args: argparse.Namespace) -> int:
    from shoal.bus import net
    from shoal.errors import ShoalError
    from shoal.launch.launcher import main

    try:
        network = net.NetworkOptions.coerce(args)
    except ShoalError as exc:
        print(f"shoal run: {exc}", file=sys.stderr)
        return 2
    passed: list[str] = []
    for flag, takes_value in ANALYZER_FLAGS:
        value = getattr(args, flag[2:].replace("-", "_"))
        if takes_value and value is not None:
            passed += [flag, str(value)]
        elif not takes_value and value:
            passed.append(flag)
    opts = RunOptions(ticks=args.ticks, mode=args.mode, seed=args.seed, sim=args.sim,
                      per_process=args.per_process, agents=args.agents,
                      language=args.language, router=not args.no_router,
                      analyzer=not args.no_analyzer, quiet=args.quiet, network=network,
                      analyzer_args=tuple(passed), run_dir=args.run_dir, runs=args.runs,
                      secure=args.secure, mtls=args.mtls, credentials=args.credentials,
                      world_priority=args.world_priority)
    return main(args.scenario, opts)
