"""Parse a scenario TOML file into :class:`~shoal.scenarios.model.Scenario`.

Errors are ``ScenarioError("file: key.path", "expected ...")``. Tables owned by other modules
(terrain, water, contaminants, slick, sensors, kinds.*, channel, metrics) are only checked to be
tables here; their owners' ``from_config`` validates their keys when the world model is built.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

from shoal.errors import ScenarioError
from shoal.rust import BEHAVIOURS as RUST_BEHAVIOURS
from shoal.rust import LANGUAGES
from shoal.rust import default_behaviour as default_rust_behaviour
from shoal.scenarios import values as val
from shoal.scenarios.model import (
    AgentGroup,
    Clock,
    Fault,
    Scenario,
    Simulation,
    WorldSettings,
)
from shoal.scenarios.placement import parse_placement
from shoal.world.model import Features

TOP_LEVEL = ("simulation", "clock", "world", "features", "terrain", "water", "contaminants",
             "dissolved", "slick", "sensors", "kinds", "agents", "channel", "faults", "metrics")
"""The valid top-level tables of a scenario file."""

MODES = ("lockstep", "realtime")
COMPONENTS = ("router", "analyzer")
_NAME = re.compile(r"^[A-Za-z0-9_\-.]{1,64}$")
_BEHAVIOUR = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")
_FEATURES = tuple(f.name for f in fields(Features))


def parse_file(path: Path, label: str) -> Scenario:
    """Read and parse one file; ``label`` is how errors name it."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(label, f"cannot read the file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(label, f"not valid TOML: {exc}") from None
    return parse_document(data, label, path=path, default_name=path.stem)


def parse_document(data: Mapping[str, Any], label: str, *, path: Path | None = None,
                   default_name: str = "shoal") -> Scenario:
    """Parse an already-loaded TOML document (a dict) into a Scenario."""
    for key in data:
        if key not in TOP_LEVEL:
            raise ScenarioError(f"{label}: {key}",
                                f"unknown top-level table; expected one of {', '.join(TOP_LEVEL)}")

    def where(key: str) -> str:
        return f"{label}: {key}"

    def owned(key: str) -> Mapping[str, Any]:
        if key not in data:
            return MappingProxyType({})
        return MappingProxyType(copy.deepcopy(dict(val.table(data[key], where(key)))))

    simulation = _simulation(data.get("simulation", {}), where("simulation"), default_name)
    clock = _clock(data.get("clock", {}), where("clock"))
    world = _world(data.get("world", {}), where("world"))
    features = _features(data.get("features", {}), where("features"))
    kinds = _kinds(data.get("kinds"), where("kinds"))
    agents = _agents(data.get("agents"), where("agents"), kinds)
    total = sum(g.count for g in agents)
    faults = _faults(data.get("faults", []), where("faults"), total, simulation.seed,
                     tuple(g.kind for g in agents for _ in range(g.count)))
    sensors = owned("sensors")
    for name, sub in sensors.items():
        val.table(sub, where(f"sensors.{name}"))
    channel = owned("channel")
    if "model" in channel:
        val.string(channel["model"], where("channel.model"))
    return Scenario(
        path=path, label=label, simulation=simulation, clock=clock, world=world,
        features=features, agents=agents, kinds=kinds, terrain=owned("terrain"),
        water=owned("water"), contaminants=owned("contaminants"), slick=owned("slick"),
        dissolved=owned("dissolved"),
        sensors=sensors, channel=channel, faults=faults, metrics=owned("metrics"),
        raw=MappingProxyType(copy.deepcopy(dict(data))),
    )


def _simulation(t: Any, where: str, default_name: str) -> Simulation:
    t = val.table(t, where)
    val.reject_unknown(t, ("name", "seed", "duration", "ticks", "description"), where)
    name = val.string(t.get("name", default_name), f"{where}.name")
    if not _NAME.match(name):
        raise ScenarioError(f"{where}.name", "expected 1-64 letters, digits, '_', '-' or '.' "
                                             f"(it becomes the key prefix shoal/<name>/), got "
                                             f"{name!r}")
    seed = val.integer(t.get("seed", 0), f"{where}.seed", lo=0)
    if "duration" in t and "ticks" in t:
        raise ScenarioError(f"{where}.ticks", "expected either duration or ticks, not both")
    ticks = val.integer(t["ticks"], f"{where}.ticks", lo=1) if "ticks" in t else None
    duration = None if ticks is not None else val.number(t.get("duration", 60.0),
                                                         f"{where}.duration", positive=True)
    description = val.string(t.get("description", ""), f"{where}.description")
    return Simulation(name=name, seed=seed, duration=duration, ticks=ticks,
                      description=description)


def _clock(t: Any, where: str) -> Clock:
    t = val.table(t, where)
    val.reject_unknown(t, ("mode", "cycle", "lockstep_timeout", "join_timeout"), where)
    return Clock(
        mode=val.string(t.get("mode", "lockstep"), f"{where}.mode", MODES),
        cycle=val.number(t.get("cycle", 0.01), f"{where}.cycle", positive=True),
        lockstep_timeout=val.number(t.get("lockstep_timeout", 1.0), f"{where}.lockstep_timeout",
                                    positive=True),
        join_timeout=val.number(t.get("join_timeout", 20.0), f"{where}.join_timeout",
                                positive=True),
    )


def _world(t: Any, where: str) -> WorldSettings:
    t = val.table(t, where)
    val.reject_unknown(t, ("gravity", "restitution"), where)
    return WorldSettings(
        gravity=val.number(t.get("gravity", 9.81), f"{where}.gravity", lo=0.0),
        restitution=val.number(t.get("restitution", 1.0), f"{where}.restitution", lo=0.0,
                               hi=1.0),
    )


def _features(t: Any, where: str) -> Features:
    t = val.table(t, where)
    val.reject_unknown(t, _FEATURES, where)
    return Features(**{k: val.boolean(v, f"{where}.{k}") for k, v in t.items()})


def _kinds(t: Any, where: str) -> Mapping[str, Mapping[str, Any]]:
    if t is None:
        raise ScenarioError(where, "required: at least one [kinds.<name>] table")
    t = val.table(t, where)
    if not t:
        raise ScenarioError(where, "expected at least one [kinds.<name>] table")
    out = {}
    for name, sub in t.items():
        if not _NAME.match(name):
            raise ScenarioError(f"{where}.{name}", "expected a kind name of letters, digits, "
                                                   "'_', '-' or '.'")
        out[name] = MappingProxyType(copy.deepcopy(dict(val.table(sub, f"{where}.{name}"))))
    return MappingProxyType(out)


_GROUP_KEYS = ("kind", "behaviour", "command", "language", "count", "placement", "params",
               "name")


def _agents(t: Any, where: str, kinds: Mapping[str, Any]) -> tuple[AgentGroup, ...]:
    if t is None:
        raise ScenarioError(where, "required: at least one [[agents]] group")
    if not isinstance(t, list) or not t:
        raise ScenarioError(where, "expected a non-empty array of [[agents]] tables")
    groups = []
    first = 0
    for i, g in enumerate(t):
        w = f"{where}[{i}]"
        g = val.table(g, w)
        val.reject_unknown(g, _GROUP_KEYS, w)
        if "kind" not in g:
            raise ScenarioError(f"{w}.kind", f"required; expected one of {', '.join(kinds)}")
        kind = val.string(g["kind"], f"{w}.kind")
        if kind not in kinds:
            raise ScenarioError(f"{w}.kind", f"unknown kind {kind!r}; expected one of "
                                             f"{', '.join(kinds)} (declared as [kinds.<name>])")
        count = val.integer(g.get("count", 1), f"{w}.count", lo=1)
        language = val.string(g.get("language", "python"), f"{w}.language", LANGUAGES)
        if language == "rust":
            behaviour, command = _rust_behaviour(g, w, kind), None
        else:
            behaviour, command = _behaviour(g, w)
        params = _params(g.get("params", {}), f"{w}.params")
        if "placement" not in g:
            raise ScenarioError(f"{w}.placement", "required, e.g. {kind = \"point\", pos = "
                                                  "[0, 0, -10]}")
        placement = parse_placement(g["placement"], f"{w}.placement", count)
        name = val.string(g.get("name", f"{kind}"), f"{w}.name")
        groups.append(AgentGroup(kind=kind, count=count, placement=placement, first_id=first,
                                 behaviour=behaviour, command=command, params=params, name=name,
                                 language=language))
        first += count
    return tuple(groups)


def _behaviour(g: Mapping[str, Any], w: str) -> tuple[str | None, tuple[str, ...] | None]:
    has_b, has_c = "behaviour" in g, "command" in g
    if has_b == has_c:
        raise ScenarioError(w, "expected exactly one of behaviour = \"module:Class\" or "
                               "command = [\"executable\", \"arg\", ...]")
    if has_b:
        b = val.string(g["behaviour"], f"{w}.behaviour")
        if not _BEHAVIOUR.match(b):
            raise ScenarioError(f"{w}.behaviour", f"expected \"module.path:ClassName\", got {b!r}")
        return b, None
    c = g["command"]
    if (not isinstance(c, list) or not c
            or not all(isinstance(a, str) and a for a in c)):
        raise ScenarioError(f"{w}.command", "expected a non-empty array of non-empty strings, "
                                            f"got {c!r}")
    return None, tuple(c)


def _rust_behaviour(g: Mapping[str, Any], w: str, kind: str) -> str:
    """A Rust group's behaviour: a packaged Rust behaviour's name (default: the kind's)."""
    if "command" in g:
        raise ScenarioError(f"{w}.command", "a language = \"rust\" group runs shoal-host; give "
                                            "either language or command, not both")
    names = ", ".join(sorted(RUST_BEHAVIOURS))
    if "behaviour" not in g:
        b = default_rust_behaviour(kind)
        if b is None:
            raise ScenarioError(f"{w}.behaviour", f"required for kind {kind!r} in Rust: one of "
                                                  f"{names}")
        return b
    b = val.string(g["behaviour"], f"{w}.behaviour")
    if b not in RUST_BEHAVIOURS:
        raise ScenarioError(f"{w}.behaviour", f"expected a Rust behaviour ({names}), got {b!r}")
    return RUST_BEHAVIOURS[b]


def _params(t: Any, where: str) -> Mapping[str, Any]:
    t = val.table(t, where)
    out = {}
    for key, value in t.items():
        if isinstance(value, bool) or isinstance(value, str):
            out[key] = value
        elif isinstance(value, (int, float)):
            out[key] = val.number(value, f"{where}.{key}") if isinstance(value, float) else value
        else:
            raise ScenarioError(f"{where}.{key}", "expected a number, string or boolean (params "
                                                  f"travel in the join reply), got {value!r}")
    return MappingProxyType(out)


def _faults(t: Any, where: str, total: int, seed: int = 0,
            kinds: tuple[str, ...] = ()) -> tuple[Fault, ...]:
    if not isinstance(t, list):
        raise ScenarioError(where, "expected an array of [[faults]] tables")
    out = []
    for i, f in enumerate(t):
        w = f"{where}[{i}]"
        f = val.table(f, w)
        val.reject_unknown(f, ("at", "kill", "kill_fraction", "kinds"), w)
        at = val.number(f.get("at"), f"{w}.at", lo=0.0) if "at" in f else None
        if at is None:
            raise ScenarioError(f"{w}.at", "required: simulated time in seconds")
        if "kill" not in f and "kill_fraction" not in f:
            raise ScenarioError(f"{w}.kill", "required: kill = [agent ids or component names] "
                                             "and/or kill_fraction = 0..1")
        targets = _kill_list(f["kill"], f"{w}.kill", total) if "kill" in f else []
        if "kill_fraction" in f:
            targets += [k for k in _kill_fraction(f, w, seed, i, kinds) if k not in targets]
        elif "kinds" in f:
            raise ScenarioError(f"{w}.kinds", "only with kill_fraction")
        out.append(Fault(at=at, kill=tuple(targets), table=MappingProxyType(dict(f))))
    return tuple(sorted(out, key=lambda fault: fault.at))


def _kill_list(kill: Any, where: str, total: int) -> list[int | str]:
    if not isinstance(kill, list) or not kill:
        raise ScenarioError(where, "expected a non-empty array of agent ids or "
                                   f"component names ({', '.join(COMPONENTS)})")
    targets: list[int | str] = []
    for j, k in enumerate(kill):
        if isinstance(k, str):
            val.string(k, f"{where}[{j}]", COMPONENTS)
        elif isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < total:
            raise ScenarioError(f"{where}[{j}]", f"expected an agent id in 0..{total - 1} "
                                                 f"or one of {', '.join(COMPONENTS)}, got {k!r}")
        targets.append(k)
    return targets


def _kill_fraction(f: Mapping[str, Any], w: str, seed: int, index: int,
                   kinds: tuple[str, ...]) -> list[int]:
    """``round(kill_fraction x candidates)`` agent ids drawn from ``stream(seed, "faults", i)``.

    Candidates are the agents of ``kinds`` (default: every agent); the draw depends only on the
    scenario's seed and the fault's index, so a run and its rerun kill the same agents.
    """
    from shoal.rng import stream

    fraction = val.number(f["kill_fraction"], f"{w}.kill_fraction", lo=0.0, hi=1.0)
    wanted = f.get("kinds")
    if wanted is not None:
        if not isinstance(wanted, list) or not all(isinstance(k, str) for k in wanted):
            raise ScenarioError(f"{w}.kinds", f"expected an array of kind names, got {wanted!r}")
        for k in wanted:
            if k not in kinds:
                raise ScenarioError(f"{w}.kinds", f"no agent of kind {k!r} (kinds: "
                                                  f"{', '.join(sorted(set(kinds)))})")
    candidates = [i for i, k in enumerate(kinds) if wanted is None or k in wanted]
    count = round(fraction * len(candidates))
    rng = stream(seed, "faults", index)
    return sorted(int(i) for i in rng.choice(candidates, size=count, replace=False))
