"""What the sensors need of a model, worked out once per run instead of every tick.

A :class:`SensorPlan` holds, for one sensor model and one body model, each kind's suite, which
sensors the agents' kinds carry at all, and per sensor the ``(N,)`` mask and ids of its
carriers (before the alive mask). :func:`plan_for` caches it on the sensor model, keyed by the
body model it was made for, so ``compute_sensors`` pays for none of it per tick.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class SensorPlan:
    """Per-run constants of the sensors for one body model (arrays are read-only)."""

    bodies: Any
    suites: tuple[frozenset[str], ...]
    """The sensors each kind carries, by kind index."""
    carried: frozenset[str]
    """The sensors some agent's kind carries (all agents alive)."""
    carrier_mask: Mapping[str, NDArray[np.bool_]]
    """Per sensor: ``(N,)`` whether each agent's kind carries it."""
    carrier_rows: Mapping[str, NDArray[np.int64]]
    """Per sensor: the ids of the agents whose kind carries it (do not modify)."""
    order: tuple[str, ...]
    """``carried`` in the order the sensors are computed."""
    radius: NDArray[np.float64]
    """``(N,)`` body radii, float64 and contiguous (for the kernels)."""
    radius_max: float
    beams: NDArray[np.float64]
    """The sonar's ``(B, 3)`` body-frame beams (for the kernels)."""
    sensors: tuple[Any, ...] = ()
    """Every sensor of the model (``Sensor`` descriptions), in computing order."""
    keys: Mapping[str, frozenset[str]] = field(default_factory=dict)
    """Per sensor (not the signal): the keys its computation returns."""
    layout: tuple[tuple[str, tuple[str, ...]], ...] = ()
    """Per sensor, in computing order: its keys in an agent's reading."""
    foreign: frozenset[str] = frozenset()
    """The sensors a scenario named with ``use``: their arrays are checked every tick."""
    scratch: dict[str, Any] = field(default_factory=dict)
    """Working memory the sensors keep between ticks for speed alone, by sensor (the sonar's
    kept neighbours): no reading depends on what it holds."""

    def carriers(self, name: str, alive: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``(N,)`` the alive agents whose kind carries ``name`` (do not modify the result)."""
        mask = self.carrier_mask[name]
        return mask if alive.all() else mask & alive

    def rows(self, name: str, alive: NDArray[np.bool_]) -> NDArray[np.int64]:
        """Ids of the alive agents whose kind carries ``name``, ascending."""
        if alive.all():
            return self.carrier_rows[name]
        return np.flatnonzero(self.carrier_mask[name] & alive)

    def carried_now(self, alive: NDArray[np.bool_]) -> frozenset[str]:
        """The sensors some alive agent carries."""
        if alive.all():
            return self.carried
        kinds = np.unique(self.bodies.agent_kind[alive]).tolist()
        return frozenset().union(*(self.suites[k] for k in kinds))


def build_plan(sensors: Any, bodies: Any) -> SensorPlan:
    """Work out the plan of sensor model ``sensors`` for body model ``bodies``."""
    suites = tuple(sensors.suite(name) for name in bodies.kind_names)
    agent_kind = np.asarray(bodies.agent_kind, dtype=np.int64)
    present = np.unique(agent_kind).tolist()
    carried = frozenset().union(*(suites[k] for k in present))
    masks: dict[str, NDArray[np.bool_]] = {}
    rows: dict[str, NDArray[np.int64]] = {}
    for name in sensors.names:
        by_kind = np.array([name in suite for suite in suites], dtype=bool)
        mask = by_kind[agent_kind] if by_kind.size else np.zeros(agent_kind.shape[0], bool)
        index = np.flatnonzero(mask).astype(np.int64)
        mask.setflags(write=False)
        masks[name], rows[name] = mask, index
    order = tuple(name for name in sensors.names if name in carried)
    radius = np.array(bodies.agent_radius, dtype=np.float64)
    radius_max = float(radius.max()) if radius.size else 0.0
    beams = np.array(sensors.sonar.beams, dtype=np.float64)
    catalog = tuple(sensors.catalog)
    keys = {s.name: frozenset(s.key_names) for s in catalog if not s.detections}
    layout = tuple((s.name, s.key_names) for s in catalog)
    from shoal.world.sensors.registry import SENSOR_NAMES

    # a scenario cannot replace a built-in (registry.catalog), so a built-in name is a built-in
    # sensor, even one whose compute is wrapped (bench/world_step.py times each that way)
    foreign = frozenset(s.name for s in catalog if s.name not in SENSOR_NAMES)
    return SensorPlan(bodies, suites, carried, masks, rows, order, radius, radius_max, beams,
                      catalog, keys, layout, foreign)


def plan_for(sensors: Any, bodies: Any) -> SensorPlan:
    """The (cached) plan of sensor model ``sensors`` for body model ``bodies``."""
    plan = sensors.__dict__.get("_plan")
    if plan is None or plan.bodies is not bodies:
        plan = build_plan(sensors, bodies)
        object.__setattr__(sensors, "_plan", plan)
    return plan
