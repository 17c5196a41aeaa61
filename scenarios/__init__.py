"""Scenario files: TOML that declares terrain, water, kinds, agents, clock, channel, faults.

    from shoal.scenarios import load, default_path
    scenario = load("explorer_supporters")        # a packaged name, or a path to a .toml file
    scenario.agent_kinds                           # ('explorer', 'supporter', ...)

Every error is a :class:`~shoal.errors.ScenarioError` naming the file, the key and what was
expected. The layout of every table is in docs/scenarios.md.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from shoal.errors import ScenarioError
from shoal.scenarios.model import (
    AgentGroup,
    Clock,
    Fault,
    Placement,
    Scenario,
    Simulation,
    WorldSettings,
)
from shoal.scenarios.parse import TOP_LEVEL, parse_document, parse_file

DEFAULT = "explorer_supporters"
"""The scenario ``shoal run`` uses when none is named."""

__all__ = [
    "DEFAULT",
    "TOP_LEVEL",
    "AgentGroup",
    "Clock",
    "Fault",
    "Placement",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "WorldSettings",
    "default_path",
    "load",
    "packaged",
    "parse_document",
    "resolve",
]


def packaged() -> list[str]:
    """Names of the scenarios shipped with shoal (the ``*.toml`` files of this package)."""
    folder = resources.files("shoal.scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def resolve(path_or_name: str | Path) -> tuple[Path, str]:
    """The file a path or packaged name refers to, and the label errors use for it."""
    text = str(path_or_name)
    if isinstance(path_or_name, Path) or "/" in text or text.endswith(".toml"):
        path = Path(text).expanduser()
        if not path.is_file():
            raise ScenarioError(text, "no such scenario file")
        return path.resolve(), text
    candidate = resources.files("shoal.scenarios") / f"{text}.toml"
    if not candidate.is_file():
        raise ScenarioError(text, f"no such packaged scenario; expected one of "
                                  f"{', '.join(packaged())} or a path to a .toml file")
    return Path(str(candidate)), f"scenarios/{text}.toml"


def default_path() -> Path:
    """The packaged default scenario's file (``explorer_supporters.toml``)."""
    return resolve(DEFAULT)[0]


def load(path_or_name: str | Path | None = None) -> Scenario:
    """Parse a scenario file, or a packaged scenario by name (default: the default scenario)."""
    path, label = resolve(DEFAULT if path_or_name is None else path_or_name)
    return parse_file(path, label)
