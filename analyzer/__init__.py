"""The analyzer: live metrics of a running swarm, the run log and the rerun viewer.

``shoal analyze`` subscribes to ``world/state``, ``world/events``, ``eval/*``, ``router/links``
and the ``alive/*`` tokens, computes the scenario's metrics every tick (:mod:`.metrics`,
:mod:`.builtin`, pure functions in :mod:`.functions`), publishes them on ``metrics``, appends
state and metrics to a run log (:mod:`.runlog`) and optionally streams to rerun
(:mod:`.viewer`). Offline: ``state, metrics = shoal.analyzer.load_run("runs/<run>")``.
See docs/analyzer.md.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_events", "load_run"]


def __getattr__(name: str) -> Any:
    if name in __all__:  # imported on first use: pyarrow is not needed to build the CLI
        from shoal.analyzer import runlog

        return getattr(runlog, name)
    raise AttributeError(f"module 'shoal.analyzer' has no attribute {name!r}")
