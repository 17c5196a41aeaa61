"""Small validators for scenario values; each raises ScenarioError(where, "expected ...")."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from shoal.errors import ScenarioError


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def number(value: Any, where: str, *, lo: float | None = None, hi: float | None = None,
           positive: bool = False) -> float:
    """A finite number (int or float, not bool) within the bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(where, f"expected a number, got {_show(value)}")
    out = float(value)
    if not math.isfinite(out):
        raise ScenarioError(where, f"expected a finite number, got {_show(value)}")
    if positive and out <= 0:
        raise ScenarioError(where, f"expected a number > 0, got {_show(value)}")
    if lo is not None and out < lo:
        raise ScenarioError(where, f"expected a number >= {lo}, got {_show(value)}")
    if hi is not None and out > hi:
        raise ScenarioError(where, f"expected a number <= {hi}, got {_show(value)}")
    return out


def integer(value: Any, where: str, *, lo: int | None = None) -> int:
    """An integer (not bool), at least ``lo`` when given."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(where, f"expected an integer, got {_show(value)}")
    if lo is not None and value < lo:
        raise ScenarioError(where, f"expected an integer >= {lo}, got {value}")
    return value


def boolean(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(where, f"expected true or false, got {_show(value)}")
    return value


def string(value: Any, where: str, choices: Iterable[str] | None = None) -> str:
    if not isinstance(value, str):
        raise ScenarioError(where, f"expected a string, got {_show(value)}")
    if choices is not None:
        options = tuple(choices)
        if value not in options:
            raise ScenarioError(where, f"expected one of {', '.join(options)}, got {value!r}")
    return value


def number_list(value: Any, length: int, where: str) -> list[float]:
    """An array of exactly ``length`` finite numbers."""
    if not isinstance(value, list) or len(value) != length:
        raise ScenarioError(where, f"expected an array of {length} numbers, got {_show(value)}")
    return [number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def table(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(where, f"expected a table, got {type(value).__name__}")
    return value


def reject_unknown(value: Mapping[str, Any], known: Iterable[str], where: str) -> None:
    """Raise for the first key not in ``known``, listing the valid ones."""
    valid = sorted(known)
    for key in value:
        if key not in valid:
            raise ScenarioError(f"{where}.{key}",
                                f"unknown key; expected one of {', '.join(valid)}")
