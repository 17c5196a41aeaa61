"""``shoal run``'s command line: flags, their ranges, the hand-over to :func:`shoal.launcher.main`.

Kept apart from the launcher so that ``shoal run --help`` imports nothing heavy (no Zenoh, no
numpy): every number is range-checked by :mod:`shoal.argtypes` while the flags are parsed.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, replace
from typing import Any

from shoal.argtypes import PORT, SEED, count


@dataclass(frozen=True)
class RunOptions:
    """The launcher's settings (command-line flags).

    ``run_dir``: the run folder (default: a new ``<runs>/<sim>-<UTC time>[-k]``); ``runs``: the
    folder new run folders go in. ``analyzer_args`` are passed to ``shoal analyzer`` as they are
    (a ``--run-dir``/``--runs`` among them is read as ``run_dir``/``runs``).
    """

    ticks: int | None = None
    mode: str | None = None
    seed: int | None = None
    sim: str | None = None
    per_process: int = 1
    router: bool = True
    analyzer: bool = True
    quiet: bool = False
    network: Any = None
    analyzer_args: tuple[str, ...] = ()
    run_dir: str | None = None
    runs: str = "runs"

    def folder_options(self) -> RunOptions:
        """These options with ``--run-dir``/``--runs`` moved out of ``analyzer_args``."""
        args, rest = list(self.analyzer_args), []
        run_dir, runs = self.run_dir, self.runs
        while args:
            flag = args.pop(0)
            if flag in ("--run-dir", "--runs") and args:
                value = args.pop(0)
                if flag == "--run-dir":
                    run_dir = run_dir or value
                else:
                    runs = value
            else:
                rest.append(flag)
        return replace(self, analyzer_args=tuple(rest), run_dir=run_dir, runs=runs)


ANALYZER_FLAGS = (("--rerun", False), ("--save", True), ("--web", False), ("--viewer-url", True),
                  ("--grpc-port", True), ("--web-port", True), ("--no-log", False))
"""``shoal run`` flags passed through to ``shoal analyzer`` (flag, takes a value)."""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal run``."""
    from shoal.net import add_network_arguments

    p = subparsers.add_parser(
        "run", help="launch a scenario: world, router, analyzer and every agent",
        description="Check the scenario, start the world, the router and analyzer (when "
                    "present) and every agent as separate processes, show progress, stop "
                    "cleanly and summarise the run. Each run gets its own folder under "
                    "runs/ (logs, run-state, run log) and its own port: runs never collide.")
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario file or packaged name (default: explorer_supporters; "
                        "`shoal scenarios` lists them)")
    p.add_argument("--ticks", type=count(1), default=None, metavar="N",
                   help="stop after N ticks (default: the scenario's duration)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="clock mode (default: the scenario's)")
    p.add_argument("--seed", type=SEED, default=None, help="override [simulation] seed")
    p.add_argument("--sim", default=None, help="simulation name (default: the scenario's)")
    p.add_argument("--per-process", type=count(1), default=1, metavar="K",
                   help="host up to K consecutive agents of a Python or Rust group per process "
                        "(`shoal agent --count K` or `shoal-host --count K`; a group's own "
                        "`command` always runs one process per agent). Default 1: faster with "
                        "more, but a kill then takes the whole host down; docs/runtime.md")
    p.add_argument("--no-router", action="store_true", help="do not start the router")
    p.add_argument("--no-analyzer", action="store_true", help="do not start the analyzer")
    p.add_argument("--quiet", action="store_true",
                   help="no progress display (start line and summary stay)")
    p.add_argument("--run-dir", metavar="DIR", default=None,
                   help="the run folder: logs, run-state and run log (default: a new "
                        "runs/<sim>-<UTC time>/)")
    p.add_argument("--runs", metavar="ROOT", default="runs",
                   help="folder for new run folders (default: runs)")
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


def _run_cli(args: argparse.Namespace) -> int:
    from shoal import net
    from shoal.errors import ShoalError
    from shoal.launcher import main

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
                      per_process=args.per_process, router=not args.no_router,
                      analyzer=not args.no_analyzer, quiet=args.quiet, network=network,
                      analyzer_args=tuple(passed), run_dir=args.run_dir, runs=args.runs)
    return main(args.scenario, opts)


def check_options(opts: Any) -> None:
    """ShoalError for options that cannot work (the command line checks its own ranges).

    The same checks guard :func:`shoal.launcher.main` called from Python (``RunOptions``).
    """
    from shoal.errors import ShoalError

    if opts.per_process < 1:
        raise ShoalError(f"--per-process: expected at least 1, got {opts.per_process}")
    if opts.ticks is not None and opts.ticks < 1:
        raise ShoalError(f"--ticks: expected an integer >= 1, got {opts.ticks}")
    if opts.seed is not None and opts.seed < 0:
        raise ShoalError(f"--seed: expected an integer >= 0, got {opts.seed}")
    if "--rerun" in opts.analyzer_args and opts.analyzer and not has_display():
        raise ShoalError("--rerun opens the native rerun viewer, which needs a display, and "
                         "neither DISPLAY nor WAYLAND_DISPLAY is set; use --web (the viewer in "
                         "a browser) or --save FILE.rrd (open it later with `rerun FILE.rrd`)")


def has_display() -> bool:
    """Whether a native window can open here (an X11 or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
