"""The analyzer: live metrics of a running swarm, the run log and the rerun viewer.

``shoal analyze`` subscribes to ``world/state``, ``world/events``, ``eval/*``, ``router/links``
and the ``alive/*`` tokens, computes the scenario's metrics every tick (:mod:`.metrics`,
:mod:`.builtin`, pure functions in :mod:`.functions`), publishes them on ``metrics``, appends
state and metrics to a run log (:mod:`.runlog`) and optionally streams to rerun
(:mod:`.viewer`). Offline: ``state, metrics = shoal.analyzer.load_run("runs/<run>")``; a
study's tables (``shoal sweep``, :mod:`.study`): ``runs, ticks = load_study("studies/<s>")``.
See docs/analyzer.md.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_events", "load_run", "load_study"]


def __getattr__(name: str) -> Any:
    if name == "load_study":
        from shoal.analyzer.study.results import load_study

        return load_study
    if name in __all__:  # imported on first use: pyarrow is not needed to build the CLI
        from shoal.analyzer import runlog

        return getattr(runlog, name)
    raise AttributeError(f"module 'shoal.analyzer' has no attribute {name!r}")
