"""Value checks for a medium's table: each raises ScenarioError naming ``where.key``.

Shared by every medium's ``parse`` (built-in or a plugin's) and by ``[channel]`` itself, so a
bad value reads the same whichever table holds it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from shoal.errors import ScenarioError
from shoal.world import tables


def table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(where, f"expected a table, got {type(value).__name__}")
    return dict(value)


def number(
    t: Mapping[str, Any], key: str, default: float, where: str, *, low: float | None = None,
    high: float | None = None, allow_inf: bool = False,
) -> float:
    """``t[key]`` (or ``default``) as a float within ``[low, high]``.

    :func:`shoal.world.tables.number` in the media's spelling of the bounds.
    """
    return tables.number(t, key, default, where=where, minimum=low, maximum=high,
                         allow_inf=allow_inf)


def integer(t: Mapping[str, Any], key: str, default: int, where: str, *, low: int) -> int:
    value = t.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ScenarioError(f"{where}.{key}", f"expected an integer >= {low}, got {value!r}")
    return int(value)


def boolean(t: Mapping[str, Any], key: str, default: bool, where: str) -> bool:
    value = t.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}.{key}", f"expected true or false, got {value!r}")
    return value


def known_keys(t: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for key in t:
        if key not in allowed:
            raise ScenarioError(f"{where}.{key}", f"unknown key; expected one of {sorted(allowed)}")
