"""The parsed scenario: frozen dataclasses, one per table the runtime reads itself.

Tables that belong to a sub-model's owner (terrain, water, contaminants, slick, sensors, kinds,
channel, metrics) are kept as read-only mappings and handed, unchanged, to that owner's
``from_config``; this module only checks that they are tables.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from shoal.world.model import Features

EMPTY: Mapping[str, Any] = MappingProxyType({})


def _empty() -> Mapping[str, Any]:
    return EMPTY


@dataclass(frozen=True)
class Simulation:
    """``[simulation]``: the run's name (the ``<sim>`` of every key), seed and length."""

    name: str
    seed: int = 0
    duration: float | None = 60.0
    ticks: int | None = None
    description: str = ""

    def total_ticks(self, dt: float) -> int:
        """How many ticks the run lasts: ``ticks``, or ``duration / dt`` rounded."""
        if self.ticks is not None:
            return self.ticks
        return max(1, round((self.duration or 0.0) / dt))


@dataclass(frozen=True)
class Clock:
    """``[clock]``: lockstep (reproducible, as fast as possible) or realtime (wall-clock paced).

    ``cycle`` is the simulated length of one tick in seconds (and the wall-clock period in
    realtime); ``lockstep_timeout`` is how long the world waits for a missing action;
    ``join_timeout`` is how long it waits for every scenario agent before ticking anyway.
    """

    mode: str = "lockstep"
    cycle: float = 0.01
    lockstep_timeout: float = 1.0
    join_timeout: float = 20.0


@dataclass(frozen=True)
class WorldSettings:
    """``[world]``: constants of the physics."""

    gravity: float = 9.81
    restitution: float = 1.0


@dataclass(frozen=True)
class Placement:
    """Where an agent group starts: ``kind`` is point, random_box, grid or seabed.

    ``table`` is the validated placement table (see docs/scenarios.md); ``heading`` is a fixed
    yaw in radians, or None for a uniformly random heading.
    """

    kind: str
    table: Mapping[str, Any]
    heading: float | None = 0.0


@dataclass(frozen=True)
class AgentGroup:
    """One ``[[agents]]`` entry: ``count`` agents of one kind with one behaviour.

    Exactly one of ``behaviour`` (``"module:Class"``, a Python behaviour run by the SDK) and
    ``command`` (an executable and its arguments, for other languages) is set, except for
    ``language = "rust"`` groups, whose ``behaviour`` names a packaged Rust behaviour
    (``supporter``, ...) run by the prebuilt ``shoal-host`` (``shoal.rust``). ``first_id`` is
    the id of the group's first agent (ids follow scenario order).
    """

    kind: str
    count: int
    placement: Placement
    first_id: int
    behaviour: str | None = None
    command: tuple[str, ...] | None = None
    params: Mapping[str, Any] = field(default_factory=_empty)
    name: str = ""
    language: str = "python"

    @property
    def ids(self) -> range:
        return range(self.first_id, self.first_id + self.count)


@dataclass(frozen=True)
class Fault:
    """One ``[[faults]]`` entry: at simulated time ``at`` the launcher kills ``kill``.

    ``kill`` holds agent ids and/or component names (``"router"``, ``"analyzer"``).
    """

    at: float
    kill: tuple[int | str, ...]
    table: Mapping[str, Any] = field(default_factory=_empty)


@dataclass(frozen=True)
class Scenario:
    """A whole scenario file. ``path`` is the file; ``base_dir`` resolves relative file names."""

    path: Path | None
    label: str
    simulation: Simulation
    clock: Clock
    world: WorldSettings
    features: Features
    agents: tuple[AgentGroup, ...]
    kinds: Mapping[str, Mapping[str, Any]]
    terrain: Mapping[str, Any] = field(default_factory=_empty)
    water: Mapping[str, Any] = field(default_factory=_empty)
    contaminants: Mapping[str, Any] = field(default_factory=_empty)
    slick: Mapping[str, Any] = field(default_factory=_empty)
    dissolved: Mapping[str, Any] = field(default_factory=_empty)
    sensors: Mapping[str, Any] = field(default_factory=_empty)
    channel: Mapping[str, Any] = field(default_factory=_empty)
    faults: tuple[Fault, ...] = ()
    metrics: Mapping[str, Any] = field(default_factory=_empty)
    raw: Mapping[str, Any] = field(default_factory=_empty, repr=False)

    @property
    def name(self) -> str:
        return self.simulation.name

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path is not None else Path.cwd()

    @property
    def num_agents(self) -> int:
        return sum(group.count for group in self.agents)

    @property
    def agent_kinds(self) -> tuple[str, ...]:
        """The kind name of every agent, index = agent id."""
        return tuple(g.kind for g in self.agents for _ in range(g.count))

    def group_of(self, agent_id: int) -> AgentGroup:
        """The group that agent ``agent_id`` belongs to (IndexError when out of range)."""
        for group in self.agents:
            if agent_id in group.ids:
                return group
        raise IndexError(f"agent id {agent_id} is outside 0..{self.num_agents - 1}")

    def where(self, key: str) -> str:
        """The ``where`` string for a key path of this file, e.g. ``"x.toml: terrain"``."""
        return f"{self.label}: {key}"
