"""The launcher's settings, :class:`RunOptions`, shared by ``shoal run``'s flags and Python callers.

Both the command line (:mod:`shoal.launch.cli`) and :func:`shoal.launch.launcher.main` use
them, so they live apart from either: this module imports nothing heavy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any


@dataclass(frozen=True)
class RunOptions:
    """The launcher's settings (command-line flags).

    ``run_dir``: the run folder (default: a new ``<runs>/<sim>-<UTC time>[-k]``); ``runs``: the
    folder new run folders go in. ``secure``: every process gets its own identity and config
    from the credentials folder ``credentials`` (default ``credentials/<sim>``, made when
    missing; ``mtls`` makes certificates), docs/security.md. ``analyzer_args`` are passed to
    ``shoal analyzer`` as they are (a ``--run-dir``/``--runs`` among them is read as
    ``run_dir``/``runs``). ``world_priority``: ``shoal world --priority`` (realtime only).
    """

    ticks: int | None = None
    mode: str | None = None
    seed: int | None = None
    sim: str | None = None
    per_process: int = 1
    agents: int | None = None
    language: str | None = None
    router: bool = True
    analyzer: bool = True
    quiet: bool = False
    network: Any = None
    analyzer_args: tuple[str, ...] = ()
    run_dir: str | None = None
    runs: str = "runs"
    secure: bool = False
    mtls: bool = False
    credentials: str | None = None
    security: Any = None  # the loaded shoal.security.store.Credentials (set by the launcher)
    world_priority: str = "auto"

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


def check_options(opts: Any) -> None:
    """ShoalError for options that cannot work (the command line checks its own ranges).

    The same checks guard :func:`shoal.launch.launcher.main` called from Python.
    """
    from shoal.errors import ShoalError

    if opts.agents is not None:
        from shoal.scenarios.scale import check_agents

        check_agents(opts.agents)
    if opts.per_process < 1:
        raise ShoalError(f"--per-process: expected at least 1, got {opts.per_process}")
    if opts.ticks is not None and opts.ticks < 1:
        raise ShoalError(f"--ticks: expected an integer >= 1, got {opts.ticks}")
    if opts.seed is not None and opts.seed < 0:
        raise ShoalError(f"--seed: expected an integer >= 0, got {opts.seed}")
    if opts.mtls and not opts.secure:
        raise ShoalError("--mtls: only with --secure (it says how --secure makes credentials)")
    if opts.credentials and not opts.secure:
        raise ShoalError("--credentials: only with --secure")
    if opts.secure:
        check_secure(opts)
    if "--rerun" in opts.analyzer_args and opts.analyzer and not has_display():
        raise ShoalError("--rerun opens the native rerun viewer, which needs a display, and "
                         "neither DISPLAY nor WAYLAND_DISPLAY is set; use --web (the viewer in "
                         "a browser) or --save FILE.rrd (open it later with `rerun FILE.rrd`)")


def check_secure(opts: Any) -> None:
    """ShoalError for flags a secured run cannot honour."""
    from shoal.errors import ShoalError

    if opts.network is not None and opts.network.config:
        raise ShoalError("--config: --secure gives each process its own config from the "
                         "credentials folder; leave out --config (or --secure)")


def has_display() -> bool:
    """Whether a native window can open here (an X11 or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
