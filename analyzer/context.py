"""What metrics know besides the current frame: the scenario's setup and the bus's recent past.

- :class:`Setup` is static, from the scenario: agent kinds and behaviour parameters per id, the
  cycle, the world's extent, the ``[metrics]`` table.
- :class:`Context` is what the analyzer has heard so far: each agent's latest ``eval/<id>``
  parameters, the router's recent link reports, the live ``alive/<id>`` tokens and counters of
  world events (deaths, deadline misses, lockstep timeouts). The analyzer's single worker thread
  owns it, so metrics read it without locks.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

_EMPTY: Mapping[str, Any] = MappingProxyType({})
MAX_PARAMS = 256
"""Distinct ``eval`` parameter names the analyzer keeps columns for (SPEC §4.13 allows 64 per
message; the built-in behaviours use a handful)."""
MAX_DEATHS = 100_000


@dataclass(frozen=True)
class Setup:
    """Static facts of a run. ``agent_params[i]`` is agent ``i``'s group ``params`` table.

    ``origin (x0, y0)`` and ``size (sx, sy)`` bound the world horizontally (m); ``depth`` is the
    deepest z of interest below sea level (m, > 0); ``cycle`` is simulated seconds per tick.
    """

    sim: str
    agent_kinds: tuple[str, ...]
    agent_params: tuple[Mapping[str, Any], ...]
    cycle: float = 0.01
    mode: str = "lockstep"
    origin: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] = (100.0, 100.0)
    depth: float = 50.0
    metrics: Mapping[str, Any] = field(default_factory=lambda: _EMPTY)
    sensors: Mapping[str, Any] = field(default_factory=lambda: _EMPTY)
    kinds: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: _EMPTY)
    ticks: int | None = None
    label: str = ""  # the scenario file as errors name it

    @property
    def n_agents(self) -> int:
        return len(self.agent_kinds)

    def ids_of_kind(self, kind: str) -> NDArray[np.int64]:
        return np.array([i for i, k in enumerate(self.agent_kinds) if k == kind], dtype=np.int64)

    @classmethod
    def from_scenario(cls, scenario: Any, *, sim: str | None = None) -> Setup:
        """The setup of a loaded :class:`shoal.scenarios.Scenario`."""
        params = tuple(g.params for g in scenario.agents for _ in range(g.count))
        t = scenario.terrain
        size = t.get("size", (100.0, 100.0))
        if not isinstance(size, (list, tuple)):
            size = (float(size), float(size))
        origin = t.get("origin", (0.0, 0.0))
        depth = float(t.get("depth", 30.0)) + float(t.get("relief", 0.0))
        return cls(
            sim=sim or scenario.name,
            agent_kinds=scenario.agent_kinds,
            agent_params=params,
            cycle=float(scenario.clock.cycle),
            mode=scenario.clock.mode,
            origin=(float(origin[0]), float(origin[1])),
            size=(float(size[0]), float(size[1])),
            depth=max(1.0, depth),
            metrics=scenario.metrics,
            sensors=scenario.sensors,
            kinds=scenario.kinds,
            ticks=scenario.simulation.total_ticks(float(scenario.clock.cycle)),
            label=str(getattr(scenario, "label", "")),
        )


@dataclass
class LinkReport:
    """One ``router/links`` message as arrays (L,)."""

    tick: int
    time: float
    src: NDArray[np.int32]
    dst: NDArray[np.int32]
    delivered: NDArray[np.bool_]


class ParamColumn:
    """One ``eval`` parameter's latest value per agent.

    ``time (N,)`` of the report (-inf: never), ``number (N,)`` (NaN unless numeric),
    ``is_float (N,)``, ``label (N,) object`` (the value as a string unless it is a float);
    ``version`` counts the reports that changed a value, so a metric can tell that nothing
    changed since it looked (a swarm's reports come every tick, most of them repeating the
    agent's last value: counting every report made a metric's cache miss every tick).
    """

    def __init__(self, n: int) -> None:
        self.version = 0
        self.time = np.full(n, -np.inf)
        self.number = np.full(n, np.nan)
        self.is_float = np.zeros(n, dtype=bool)
        self.label = np.full(n, None, dtype=object)

    def set(self, i: int, time: float, value: Any) -> None:
        self.time[i] = time
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        number = float(value) if numeric else np.nan
        is_float = isinstance(value, float)
        label = None if is_float else str(value)
        old = self.number[i]
        same = (self.is_float[i] == is_float and self.label[i] == label
                and (old == number or (old != old and number != number)))  # NaN == NaN here
        if not same:
            self.version += 1
            self.number[i], self.is_float[i], self.label[i] = number, is_float, label


class Context:
    """Mutable bus history the metrics read (owned by one thread)."""

    def __init__(self, n_agents: int, *, link_memory: float = 60.0) -> None:
        self.n_agents = n_agents
        self.evals: dict[int, tuple[int, float, Mapping[str, Any]]] = {}
        self.links: deque[LinkReport] = deque()
        self.link_memory = link_memory
        self.tokens: set[int] = set()
        self.tokens_seen = False
        self.deaths: list[tuple[int, int]] = []  # (tick, id)
        self.deadline_misses = 0
        self.lockstep_timeouts = 0
        self.events_seen = 0
        self.last_links: LinkReport | None = None
        self.params: dict[str, ParamColumn] = {}
        self.params_dropped = 0  # parameter values not kept: beyond MAX_PARAMS names

    def add_eval(self, agent_id: int, tick: int, time: float, params: Mapping[str, Any]) -> None:
        """Record agent ``agent_id``'s report (kept per parameter as columns over all agents).

        Only ids of the scenario are kept, and at most :data:`MAX_PARAMS` parameter names over
        the run (each is a column of N entries): a peer inventing names cannot grow it.
        """
        if not 0 <= agent_id < self.n_agents:
            return
        self.evals[agent_id] = (tick, time, params)
        for key, value in params.items():
            column = self.params.get(key)
            if column is None:
                if len(self.params) >= MAX_PARAMS:
                    self.params_dropped += 1
                    continue
                column = self.params[key] = ParamColumn(self.n_agents)
            column.set(agent_id, time, value)

    def param(self, key: str) -> ParamColumn | None:
        """The latest reports of parameter ``key`` over all agents (None: nobody reported it)."""
        return self.params.get(key)

    def add_links(self, report: LinkReport) -> None:
        self.links.append(report)
        self.last_links = report
        while self.links and self.links[0].time < report.time - self.link_memory:
            self.links.popleft()

    def links_since(self, time: float) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
        """Sources and destinations of the links delivered at or after simulated ``time``."""
        srcs = [r.src[r.delivered] for r in self.links if r.time >= time]
        dsts = [r.dst[r.delivered] for r in self.links if r.time >= time]
        if not srcs:
            empty = np.zeros(0, dtype=np.int32)
            return empty, empty
        return np.concatenate(srcs), np.concatenate(dsts)

    def add_events(self, tick: int, events: list[Mapping[str, Any]]) -> None:
        for event in events:
            self.events_seen += 1
            kind = event.get("type")
            if kind == "death" and isinstance(event.get("id"), int):
                if len(self.deaths) < MAX_DEATHS:
                    self.deaths.append((tick, int(event["id"])))
            elif kind == "deadline_miss":
                misses = event.get("misses")
                self.deadline_misses = int(misses) if isinstance(misses, int) else (
                    self.deadline_misses + 1)
            elif kind == "lockstep_timeout":
                self.lockstep_timeouts += 1

    def set_token(self, agent_id: int, present: bool) -> None:
        self.tokens_seen = True
        if present:
            self.tokens.add(agent_id)
        else:
            self.tokens.discard(agent_id)
