"""Contaminant sources and transport parameters: the scenario's ``[contaminants]`` table.

:class:`ContaminantModel` (re-exported by :mod:`shoal.world.contaminants`, which steps it) holds
the droplet sources (:class:`DropletSource`) and the parameters shared by every droplet.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from shoal.errors import ScenarioError
from shoal.world import tables as cfg

CONTAMINANT_KEYS = (
    "enabled", "capacity", "diffusivity", "vertical_diffusivity", "drag_coefficient", "release",
    "motion_dt", "sources",
)
SOURCE_KEYS = (
    "position", "rate", "diameter", "diameter_spread", "oil_density", "start", "stop", "radius",
)


@dataclass(frozen=True)
class DropletSource:
    """One release point: ``rate`` droplets/s of median ``diameter`` m during [start, stop)."""

    position: np.ndarray
    rate: float
    diameter: float = 5e-4
    diameter_spread: float = 0.0  # σ of ln(diameter)
    oil_density: float = 850.0
    start: float = 0.0
    stop: float = math.inf
    radius: float = 0.0

    @classmethod
    def from_config(cls, table: Mapping[str, Any], *, where: str) -> DropletSource:
        position, start, stop = cfg.point_source(table, SOURCE_KEYS, where=where)
        return cls(
            position=position,
            rate=cfg.number(table, "rate", 10.0, where=where, minimum=0.0),
            diameter=cfg.number(table, "diameter", 5e-4, where=where, positive=True),
            diameter_spread=cfg.number(table, "diameter_spread", 0.0, where=where, minimum=0.0),
            oil_density=cfg.number(table, "oil_density", 850.0, where=where, positive=True),
            start=start,
            stop=stop,
            radius=cfg.number(table, "radius", 0.0, where=where, minimum=0.0),
        )


@dataclass(frozen=True)
class ContaminantModel:
    """Droplet sources and transport; the default ``ContaminantModel()`` is disabled (no-op)."""

    enabled: bool = False
    sources: tuple[DropletSource, ...] = ()
    capacity: int = 0
    diffusivity: float = 0.0
    vertical_diffusivity: float = 0.0
    drag_coefficient: float = 0.44
    release: str = "poisson"
    motion_dt: float = 0.05

    @property
    def active(self) -> bool:
        return self.enabled and self.capacity > 0 and len(self.sources) > 0

    @cached_property
    def source_oil_density(self) -> np.ndarray:
        """``(S,)`` oil density per source, indexed by ``particle_source``."""
        return np.array([s.oil_density for s in self.sources] or [850.0])

    @classmethod
    def from_config(cls, table: Mapping[str, Any] | None, *, where: str) -> ContaminantModel:
        """Parse ``[contaminants]`` (absent or ``enabled = false``: disabled)."""
        if table is None:
            return cls()
        cfg.check_keys(table, CONTAMINANT_KEYS, where=where)
        raw = table.get("sources", [])
        if not isinstance(raw, Sequence) or isinstance(raw, (str, bytes)):
            raise ScenarioError(f"{where}.sources", "expected a list of [[sources]] tables")
        sources = tuple(
            DropletSource.from_config(s, where=f"{where}.sources[{i}]") for i, s in enumerate(raw)
        )
        k = cfg.number(table, "diffusivity", 0.01, where=where, minimum=0.0)
        return cls(
            enabled=cfg.flag(table, "enabled", True, where=where),
            sources=sources,
            capacity=cfg.integer(table, "capacity", 5000, where=where, minimum=0),
            diffusivity=k,
            vertical_diffusivity=cfg.number(table, "vertical_diffusivity", k, where=where,
                                            minimum=0.0),
            drag_coefficient=cfg.number(table, "drag_coefficient", 0.44, where=where,
                                        minimum=0.0),
            release=cfg.choice(table, "release", "poisson", ("poisson", "steady"), where=where),
            motion_dt=cfg.number(table, "motion_dt", 0.05, where=where, minimum=0.0),
        )
