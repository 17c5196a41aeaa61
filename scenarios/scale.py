"""A scenario grown (or shrunk) to N agents at the same density: ``shoal run --agents N``.

The largest ``[[agents]]`` group takes up the difference (the default scenario's Supporters;
every other group keeps its count), and with more agents than the file holds the sea floor
grows with them, so that the agents per square metre stay what the scenario's author chose:
``terrain.size`` and every placement's horizontal coordinates are scaled about
``terrain.origin`` by ``sqrt(N / agents in the file)``. Ten thousand Supporters in the default
scenario's 128 m square would stand 1.3 m apart, every body's neighbourhood crowded with
hundreds of others, a different experiment from the paper's; at the same density they spread
over 3.9 km. A ``random`` terrain keeps its vertex spacing up to :data:`MAX_RESOLUTION`
vertices a side (its heights are drawn again, from the same seed, on the larger grid).

The clock's waits grow too: at 10,000 agents the hosts join for tens of seconds and a
lockstep cycle of Python hosts lasts seconds, so ``join_timeout`` and ``lockstep_timeout``
are at least :data:`JOIN_PER_AGENT` and :data:`LOCKSTEP_PER_AGENT` seconds an agent (a
lockstep timeout would drop the missing agents' actions from the tick and end the run's
determinism). ``language`` moves every group to the Rust host (each kind's packaged Rust
behaviour) or to Python.

    doc = scale_document(scenario.raw, 10_000, language="rust")
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

from shoal.errors import ScenarioError

MAX_RESOLUTION = 1025
"""Most vertices a side of a scaled ``random`` terrain (8 MB of heights; the default scenario's
1 m spacing would need 3,900 a side at 10,000 agents, 15 million vertices)."""
JOIN_PER_AGENT = 0.02
"""Seconds of ``join_timeout`` per agent at least (200 s at 10,000 agents)."""
LOCKSTEP_PER_AGENT = 0.002
"""Seconds of ``lockstep_timeout`` per agent at least (20 s at 10,000 agents)."""
_XY_KEYS = ("pos", "min", "max", "origin")


def check_agents(value: Any, where: str = "--agents") -> int:
    """``value`` as an agent count, or a ScenarioError saying what a count must be."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(where, f"expected a whole number of agents >= 1, got {value!r}")
    return value


def scale_document(doc: Mapping[str, Any], agents: int, *, language: str | None = None,
                   where: str = "--agents") -> dict[str, Any]:
    """A copy of the scenario document ``doc`` with ``agents`` agents (see the module text)."""
    agents = check_agents(agents, where)
    out = copy.deepcopy(dict(doc))
    groups = out.get("agents")
    if not isinstance(groups, list) or not groups or not all(isinstance(g, dict) for g in groups):
        raise ScenarioError(where, "the scenario has no [[agents]] groups to scale")
    counts = [g.get("count", 1) for g in groups]
    if not all(isinstance(c, int) and not isinstance(c, bool) for c in counts):
        raise ScenarioError(where, "every [[agents]] group needs an integer count to scale it")
    largest = max(range(len(groups)), key=lambda i: (counts[i], i))
    others = sum(counts) - counts[largest]
    if agents <= others:
        raise ScenarioError(where, f"expected more than {others} agents: the groups other "
                                   f"than agents[{largest}] already hold {others}")
    groups[largest]["count"] = agents - others
    factor = math.sqrt(agents / sum(counts)) if agents > sum(counts) else 1.0
    terrain = out.setdefault("terrain", {})
    origin = terrain.get("origin", [0.0, 0.0])
    if factor > 1.0:
        _grow_terrain(terrain, factor)
        for g in groups:
            if isinstance(g.get("placement"), dict):
                _scale_placement(g["placement"], origin, factor)
    clock = out.setdefault("clock", {})
    clock["join_timeout"] = max(float(clock.get("join_timeout", 20.0)), JOIN_PER_AGENT * agents)
    clock["lockstep_timeout"] = max(float(clock.get("lockstep_timeout", 1.0)),
                                    LOCKSTEP_PER_AGENT * agents)
    if language is not None:
        for i, g in enumerate(groups):
            _set_language(g, language, f"{where}: agents[{i}]")
    sim = out.setdefault("simulation", {})
    sim["description"] = (f"{sim.get('description', '')} - scaled to {agents} agents "
                          f"(shoal run --agents {agents})").lstrip(" -")
    return out


def _grow_terrain(terrain: dict[str, Any], factor: float) -> None:
    """``terrain.size`` times ``factor``; a random terrain's resolution grows with it."""
    size = terrain.get("size", [256.0, 256.0])
    terrain["size"] = [float(s) * factor for s in size]
    if terrain.get("kind") == "random":
        res = int(terrain.get("resolution", 257))
        want = (res - 1) * factor + 1
        grown = 2 ** math.ceil(math.log2(max(want - 1, 1))) + 1
        terrain["resolution"] = max(res, min(grown, MAX_RESOLUTION))


def _scale_placement(table: dict[str, Any], origin: list[float], factor: float) -> None:
    """A placement's horizontal coordinates moved away from ``origin`` by ``factor``."""
    for key in _XY_KEYS:
        if isinstance(table.get(key), list) and len(table[key]) >= 2:
            table[key] = _scaled_xy(table[key], origin, factor)
    if isinstance(table.get("xy"), list):
        table["xy"] = [_scaled_xy(p, origin, factor) for p in table["xy"]]


def _scaled_xy(point: list[Any], origin: list[float], factor: float) -> list[Any]:
    xy = [float(origin[k]) + (float(point[k]) - float(origin[k])) * factor for k in range(2)]
    return [*xy, *point[2:]]


def _set_language(group: dict[str, Any], language: str, where: str) -> None:
    """Move a group to ``language``: Rust runs the kind's packaged behaviour."""
    from shoal.rust import LANGUAGES, default_behaviour

    if language not in LANGUAGES:
        raise ScenarioError(where, f"expected a language in {', '.join(LANGUAGES)}, "
                                   f"got {language!r}")
    if group.get("language", "python") == language:
        return
    if language == "rust":
        if default_behaviour(str(group.get("kind"))) is None:
            raise ScenarioError(where, f"kind {group.get('kind')!r} has no packaged Rust "
                                       "behaviour; keep this group in Python")
        group.pop("behaviour", None)
        group.pop("command", None)
    else:
        raise ScenarioError(where, "a Rust group names no Python behaviour; move it to Python "
                                   "in the file (language and behaviour = \"module:Class\")")
    group["language"] = language
