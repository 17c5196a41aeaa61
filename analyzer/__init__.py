"""The analyzer: live metrics of a running swarm, the run log and the rerun viewer.

``shoal analyze`` subscribes to ``world/state``, ``world/events``, ``eval/*``, ``router/links``
and the ``alive/*`` tokens, computes the scenario's metrics every tick (:mod:`.metrics`,
:mod:`.builtin`, pure functions in :mod:`.functions`), publishes them on ``metrics``, appends
state and metrics to a run log (:mod:`.runlog`) and optionally streams to rerun
(:mod:`.viewer`). Offline: ``state, metrics = shoal.analyzer.load_run("runs/<run>")``.
See docs/analyzer.md.
"""

from shoal.analyzer.runlog import load_events, load_run

__all__ = ["load_events", "load_run"]
