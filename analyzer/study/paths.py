"""Scenario value paths: ``agents.supporter.params.range = 12`` applied to a scenario's tables.

A study changes a scenario by paths into its TOML document, never by editing the file:

- ``agents.<group>.<key>`` addresses an ``[[agents]]`` group by its ``name`` (which defaults to
  its ``kind``), e.g. ``agents.supporter.params.range`` or ``agents.supporter.count``;
- ``faults[<i>].<key>`` addresses one ``[[faults]]`` entry (``i`` one past the last adds an
  entry), ``faults.<key>`` every entry (the scenario must have one), e.g.
  ``faults[0].kill_fraction``;
- any other path is dotted into the tables, creating sub-tables that are absent, e.g.
  ``simulation.seed``, ``simulation.duration``, ``channel.acoustic.source_level``.

:func:`apply` returns a patched copy of the raw document; :func:`check` parses the patched
document with the scenario loader itself (and builds what the loader leaves to its owners:
the channel, the metrics, the Python behaviours' parameters), so a bad path or a bad value is a
:class:`~shoal.errors.ScenarioError` naming the path before any run starts.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from shoal.errors import ScenarioError

_INDEX = re.compile(r"^(?P<name>[A-Za-z0-9_\-]+)\[(?P<index>\d+)\]$")
_PART = re.compile(r"^[A-Za-z0-9_\-]+$")


def parse_value(text: str) -> Any:
    """A command-line value as TOML reads it: ``5`` int, ``5.0`` float, ``true``, ``[1, 2]``.

    Anything TOML does not read is a plain string (``basic``).
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def split_values(text: str) -> list[str]:
    """``"1,2,[3, 4],'a,b'"`` -> the comma-separated items outside brackets and quotes."""
    items, depth, quote, start = [], 0, "", 0
    for k, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:k].strip())
            start = k + 1
    items.append(text[start:].strip())
    return [item for item in items if item]


def parse_assignment(text: str, flag: str) -> tuple[str, str]:
    """``"PATH=VALUE"`` -> ``(PATH, VALUE)``; ScenarioError naming ``flag`` otherwise."""
    path, sep, value = text.partition("=")
    if not sep or not path.strip() or not value.strip():
        raise ScenarioError(flag, f"expected PATH=VALUE, got {text!r}")
    return path.strip(), value.strip()


def parse_settings(texts: Iterable[str], base: Mapping[str, Any] | None = None,
                   flag: str = "--set") -> dict[str, Any]:
    """``base`` (a study file's ``[sweep.set]``) with each ``PATH=VALUE`` of ``texts`` over it."""
    fixed = dict(base or {})
    for text in texts:
        path, value = parse_assignment(text, flag)
        fixed[path] = parse_value(value)
    return fixed


def _parts(path: str) -> list[str]:
    parts = path.split(".")
    for part in parts:
        if not (_PART.match(part) or _INDEX.match(part)):
            raise ScenarioError(path, "expected a dotted path of names, e.g. "
                                      "agents.supporter.params.range")
    return parts


def apply(raw: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of the document ``raw`` with every ``path = value`` of ``values`` set."""
    doc = copy.deepcopy(dict(raw))
    for path, value in values.items():
        _set(doc, path, value)
    return doc


def _set(doc: dict[str, Any], path: str, value: Any) -> None:
    parts = _parts(path)
    head, rest = parts[0], parts[1:]
    if not rest:
        raise ScenarioError(path, "expected a value inside a table (e.g. simulation.seed), "
                                  "not a whole table")
    if head == "agents":
        for table in _groups(doc, path, rest[0]):
            _set_in(table, rest[1:], value, path)
        return
    match = _INDEX.match(head)
    if head == "faults" or (match and match["name"] == "faults"):
        for table in _faults(doc, path, int(match["index"]) if match else None):
            _set_in(table, rest, value, path)
        return
    if match:
        raise ScenarioError(path, f"{head}: only [[faults]] entries are addressed by index")
    _set_in(doc, parts, value, path)


def _groups(doc: dict[str, Any], path: str, name: str) -> list[dict[str, Any]]:
    groups = doc.get("agents")
    if not isinstance(groups, list):
        raise ScenarioError(path, "the scenario has no [[agents]] groups")
    found = [g for g in groups if isinstance(g, dict) and g.get("name", g.get("kind")) == name]
    if not found:
        names = ", ".join(str(g.get("name", g.get("kind"))) for g in groups if isinstance(g, dict))
        raise ScenarioError(path, f"no [[agents]] group named {name!r} (a group's name "
                                  f"defaults to its kind); the groups are {names}")
    return found


def _faults(doc: dict[str, Any], path: str, index: int | None) -> list[dict[str, Any]]:
    faults = doc.get("faults")
    if index is not None and (faults is None or isinstance(faults, list)) \
            and index == len(faults or []):
        faults = doc.setdefault("faults", [])
        faults.append({})  # the next entry: a study may add a fault to a scenario
        return [faults[index]]
    if not isinstance(faults, list) or not faults:
        raise ScenarioError(path, "the scenario has no [[faults]] entries to set (add one "
                                  "with faults[0].at and faults[0].kill_fraction)")
    if index is None:
        return [f for f in faults if isinstance(f, dict)]
    if index >= len(faults):
        raise ScenarioError(path, f"faults[{index}]: the scenario has {len(faults)} "
                                  f"[[faults]] entries (0..{len(faults) - 1})")
    return [faults[index]]


def _set_in(table: dict[str, Any], parts: list[str], value: Any, path: str) -> None:
    if not parts:
        raise ScenarioError(path, "expected a key inside the group, e.g. params.range")
    for part in parts[:-1]:
        sub = table.setdefault(part, {})
        if not isinstance(sub, dict):
            raise ScenarioError(path, f"{part} is a value ({sub!r}), not a table")
        table = sub
    if isinstance(table.get(parts[-1]), dict) and not isinstance(value, dict):
        raise ScenarioError(path, f"{parts[-1]} is a table; name a key inside it")
    table[parts[-1]] = value


WORLD_TABLES = ("world", "features", "terrain", "water", "contaminants", "slick", "sensors",
                "kinds")
"""Tables the world model's owners validate when it is built (``check(build=True)``)."""


def check(doc: Mapping[str, Any], label: str, path: Path | None, *, build: bool = False) -> Any:
    """Parse and check a patched document; the :class:`Scenario`, or ScenarioError.

    ``build`` also builds the world model (terrain, water, kinds, sensors check their tables
    there), for values under :data:`WORLD_TABLES`.
    """
    from shoal.analyzer.context import Setup
    from shoal.analyzer.metrics import load_metrics
    from shoal.router.config import ChannelConfig
    from shoal.scenarios import parse_document

    default_name = path.stem if path is not None else "shoal"
    scenario = parse_document(doc, label, path=path, default_name=default_name)
    if scenario.channel:
        ChannelConfig.from_config(scenario.channel, where=scenario.where("channel"))
    load_metrics(Setup.from_scenario(scenario), where=scenario.where("metrics"))
    check_behaviours(scenario)
    if build:
        from shoal.world.build import build_model

        build_model(scenario)
    return scenario


def check_behaviours(scenario: Any) -> None:
    """Run each Python group's ``setup`` on its params: a bad parameter fails here, not mid-run."""
    from shoal.agents.behaviour import AgentInfo
    from shoal.agents.cli import load_behaviour
    from shoal.world.build import build_kinds
    from shoal.world.kindinfo import kind_params
    from shoal.world.sensors import SensorModel

    kinds = {k.name: k for k in build_kinds(scenario)}
    sensors = SensorModel.from_config(dict(scenario.sensors), tuple(kinds.values()),
                                      where=scenario.where("sensors"))
    for k, group in enumerate(scenario.agents):
        if group.behaviour is None or getattr(group, "language", "python") != "python":
            continue  # a command, or a packaged Rust behaviour: its own process checks it
        where = scenario.where(f"agents[{k}]")
        try:
            cls = load_behaviour(group.behaviour)
        except Exception as exc:  # noqa: BLE001 - whatever the import raised, named
            raise ScenarioError(f"{where}.behaviour", str(exc)) from None
        info = AgentInfo(id=group.first_id, kind=group.kind, sim=scenario.name,
                         pos=(0.0, 0.0, 0.0), heading=0.0, dt=scenario.clock.cycle, tick=0,
                         mode=scenario.clock.mode, sensors=(), params=dict(group.params),
                         kind_params=kind_params(kinds[group.kind], sensors)
                         if group.kind in kinds else {})
        try:
            cls().bind(info)
        except (ValueError, TypeError, KeyError) as exc:
            raise ScenarioError(f"{where}.params", str(exc)) from None
