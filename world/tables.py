"""Reading values from the scenario's [water], [contaminants] and [slick] tables.

Each reader takes the table, the key, a default and ``where`` (e.g. ``"scenarios/x.toml:
water"``) and raises :class:`~shoal.errors.ScenarioError` naming ``where.key`` and what was
expected, so that every bad value in those tables gets the same clear message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from shoal.errors import ScenarioError


def check_keys(table: Mapping[str, Any], allowed: Sequence[str], *, where: str) -> None:
    """Reject keys that are not in ``allowed``: a misspelt key must not be silently ignored."""
    if not isinstance(table, Mapping):
        raise ScenarioError(where, f"expected a table, got {type(table).__name__}")
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"{where}.{key}", f"unknown key; expected one of {', '.join(sorted(allowed))}"
            )


def number(
    table: Mapping[str, Any],
    key: str,
    default: float,
    *,
    where: str,
    minimum: float | None = None,
    maximum: float | None = None,
    positive: bool = False,
    strict: bool = False,
    allow_inf: bool = False,
) -> float:
    """A finite real number, optionally bounded.

    ``positive`` means strictly greater than 0, ``strict`` that ``minimum`` itself is out;
    ``allow_inf`` lets ±inf through (a bound still applies). The one reader of a number in a
    scenario table: the sensors' (``read_float``) and the channel media's readers are this one.
    """
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}.{key}", f"expected a number, got {value!r}")
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ScenarioError(f"{where}.{key}", f"expected a finite number, got {value!r}")
    if positive and value <= 0.0:
        raise ScenarioError(f"{where}.{key}", f"expected a number > 0, got {value!r}")
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        relation = ">" if strict else ">="
        raise ScenarioError(f"{where}.{key}",
                            f"expected a number {relation} {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ScenarioError(f"{where}.{key}", f"expected a number <= {maximum}, got {value!r}")
    return value


def integer(
    table: Mapping[str, Any], key: str, default: int, *, where: str, minimum: int = 0
) -> int:
    """An integer of at least ``minimum``."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{where}.{key}", f"expected an integer, got {value!r}")
    if value < minimum:
        raise ScenarioError(f"{where}.{key}", f"expected an integer >= {minimum}, got {value!r}")
    return int(value)


def flag(table: Mapping[str, Any], key: str, default: bool, *, where: str) -> bool:
    """A boolean (``true``/``false`` in TOML)."""
    value = table.get(key, default)
    if not isinstance(value, bool):
        raise ScenarioError(f"{where}.{key}", f"expected true or false, got {value!r}")
    return value


def choice(
    table: Mapping[str, Any], key: str, default: str, options: Sequence[str], *, where: str
) -> str:
    """One of a fixed set of strings."""
    value = table.get(key, default)
    if value not in options:
        raise ScenarioError(
            f"{where}.{key}", f"expected one of {', '.join(map(repr, options))}, got {value!r}"
        )
    return str(value)


def vector(
    table: Mapping[str, Any], key: str, default: Sequence[float], length: int, *, where: str
) -> np.ndarray:
    """A list of exactly ``length`` finite numbers, as a float64 array."""
    return array(table.get(key, default), (length,), where=f"{where}.{key}")


def array(value: Any, shape: tuple[int | None, ...], *, where: str) -> np.ndarray:
    """A nested list of finite numbers with the given shape (``None`` matches any length)."""
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ScenarioError(where, "expected an array of numbers") from None
    wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
    mismatch = out.ndim != len(shape) or any(
        s is not None and s != n for s, n in zip(shape, out.shape, strict=True)
    )
    if mismatch:
        raise ScenarioError(where, f"expected an array of shape {wanted}, got {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ScenarioError(where, "expected finite numbers")
    return out


def subtable(table: Mapping[str, Any], key: str, *, where: str) -> Mapping[str, Any] | None:
    """An optional nested table, or None when absent."""
    value = table.get(key)
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{where}.{key}", f"expected a table, got {value!r}")
    return value


def point_source(table: Mapping[str, Any], allowed: Sequence[str], *,
                 where: str) -> tuple[np.ndarray, float, float]:
    """A release point's ``position`` (required) and release window ``[start, stop)`` (s).

    What the droplet and the dissolved sources have in common; each reads its own rate after.
    """
    check_keys(table, allowed, where=where)
    if "position" not in table:
        raise ScenarioError(f"{where}.position", "a source needs a position [x, y, z]")
    start = number(table, "start", 0.0, where=where, minimum=0.0)
    stop = number(table, "stop", 0.0, where=where, minimum=start) if "stop" in table else math.inf
    return vector(table, "position", (0.0, 0.0, 0.0), 3, where=where), start, stop
