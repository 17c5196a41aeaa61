"""Built-in metrics of the paper's oil-spill task: how close the swarm has come to the leak.

``source_distance`` (on request, ``[metrics] use``) follows DISCOVERY §1's "tracking oil spills
to their sources": the distance from the true source, which the scenario states and the agents
do not know, to the nearest alive agent of ``kinds``. A study reads its minimum over the run
(``source_distance.min``) to say whether a tracker got there.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shoal.analyzer.builtin_service import chosen_kinds
from shoal.analyzer.context import Context, Setup
from shoal.analyzer.frame import Frame
from shoal.analyzer.metrics import Metric, Values
from shoal.errors import ScenarioError


class SourceDistance(Metric):
    """How close the swarm is to the true source.

    ``source_distance``: metres from ``source = [x, y, z]`` to the nearest alive agent of
    ``kinds`` (default all; None when none is alive); ``source_distance.min``: the least so far.
    """

    name = "source_distance"
    keys = ("source", "kinds")

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        super().__init__(config, setup, where=where)
        source = config.get("source")
        if not (isinstance(source, (list, tuple)) and len(source) == 3 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in source)):
            raise ScenarioError(f"{where}.source", f"expected the true source [x, y, z] m, got "
                                f"{source!r}")
        self.source = np.array(source, dtype=np.float64)
        kinds = set(chosen_kinds(self, setup))
        self.members = np.array([k in kinds for k in setup.agent_kinds], dtype=bool)
        self.closest = np.inf

    def update(self, frame: Frame, ctx: Context) -> Values:
        who = frame.alive & self.members[: frame.n]
        if not who.any():
            return {"source_distance": None,
                    "source_distance.min": None if np.isinf(self.closest) else self.closest}
        distance = float(np.min(np.linalg.norm(frame.pos[who] - self.source, axis=1)))
        self.closest = min(self.closest, distance)
        return {"source_distance": distance, "source_distance.min": self.closest}
