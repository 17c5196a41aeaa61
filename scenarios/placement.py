"""Initial placement of an agent group: parse the ``placement`` table, then realise positions.

Kinds (all coordinates in metres, world frame, z up):

- ``point``: ``pos = [x, y, z]``; every agent of the group starts there (use ``count = 1``, or
  ``jitter`` metres of uniform noise to spread several).
- ``random_box``: uniform in ``min = [x, y, z]`` .. ``max = [x, y, z]``; a draw below the seabed
  is lifted to ``clearance`` metres above it (default 1).
- ``grid``: ``origin = [x, y, z]``, ``spacing = [dx, dy]``, ``columns`` per row (default
  ``ceil(sqrt(count))``); agent k at ``origin + (k % columns · dx, k // columns · dy, 0)``.
- ``seabed``: anchored at the terrain height plus ``offset`` (default 0.5 m), at ``xy =
  [[x, y], ...]`` (one per agent) or uniform in ``min = [x, y]`` .. ``max = [x, y]``.

``heading`` (radians, CCW from east) is a number or ``"random"`` (uniform in [0, 2π)). Positions
are deterministic given the generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from shoal.errors import ScenarioError
from shoal.scenarios.model import Placement
from shoal.scenarios.values import number, number_list, reject_unknown

KINDS = ("point", "random_box", "grid", "seabed")
_KEYS = {
    "point": {"kind", "pos", "jitter", "heading"},
    "random_box": {"kind", "min", "max", "clearance", "heading"},
    "grid": {"kind", "origin", "spacing", "columns", "heading"},
    "seabed": {"kind", "xy", "min", "max", "offset", "heading"},
}

HeightAt = Callable[[np.ndarray], np.ndarray]
"""``height_at(xy (K, 2)) -> (K,)``: the terrain's seabed height under each point."""


def parse_placement(table: Any, where: str, count: int) -> Placement:
    """Validate a ``placement`` table for a group of ``count`` agents."""
    if not isinstance(table, Mapping):
        raise ScenarioError(where, "expected a table like {kind = \"point\", pos = [0, 0, -10]}, "
                                   f"got {type(table).__name__}")
    kind = table.get("kind")
    if kind not in KINDS:
        raise ScenarioError(f"{where}.kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    reject_unknown(table, _KEYS[kind], where)
    out: dict[str, Any] = {"kind": kind}
    if kind == "point":
        out["pos"] = number_list(_need(table, "pos", where), 3, f"{where}.pos")
        out["jitter"] = number(table.get("jitter", 0.0), f"{where}.jitter", lo=0.0)
    elif kind == "random_box":
        lo = number_list(_need(table, "min", where), 3, f"{where}.min")
        hi = number_list(_need(table, "max", where), 3, f"{where}.max")
        _ordered(lo, hi, where)
        out.update(min=lo, max=hi)
        out["clearance"] = number(table.get("clearance", 1.0), f"{where}.clearance", lo=0.0)
    elif kind == "grid":
        out["origin"] = number_list(_need(table, "origin", where), 3, f"{where}.origin")
        out["spacing"] = number_list(_need(table, "spacing", where), 2, f"{where}.spacing")
        columns = table.get("columns", math.ceil(math.sqrt(count)))
        if type(columns) is not int or columns < 1:
            raise ScenarioError(f"{where}.columns", f"expected a positive integer, got {columns!r}")
        out["columns"] = columns
    else:
        if "xy" in table:
            xy = table["xy"]
            if not isinstance(xy, list) or len(xy) != count:
                raise ScenarioError(f"{where}.xy", f"expected {count} [x, y] pairs (one per agent)")
            out["xy"] = [number_list(p, 2, f"{where}.xy[{i}]") for i, p in enumerate(xy)]
        elif "min" in table and "max" in table:
            lo = number_list(table["min"], 2, f"{where}.min")
            hi = number_list(table["max"], 2, f"{where}.max")
            _ordered(lo, hi, where)
            out.update(min=lo, max=hi)
        else:
            raise ScenarioError(where, "seabed placement needs xy = [[x, y], ...] or min/max")
        out["offset"] = number(table.get("offset", 0.5), f"{where}.offset")
    heading = table.get("heading", 0.0)
    if heading == "random":
        parsed: float | None = None
    else:
        parsed = number(heading, f"{where}.heading")
    return Placement(kind=kind, table=MappingProxyType(out), heading=parsed)


def _need(table: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in table:
        raise ScenarioError(f"{where}.{key}", "required for this placement kind")
    return table[key]


def _ordered(lo: list[float], hi: list[float], where: str) -> None:
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        raise ScenarioError(f"{where}.max", f"expected max >= min component-wise, got min {lo}, "
                                            f"max {hi}")


def place(placement: Placement, count: int, height_at: HeightAt,
          rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(count, 3)`` and headings ``(count,)`` for one group."""
    t = placement.table
    kind = placement.kind
    if kind == "point":
        pos = np.tile(np.asarray(t["pos"], dtype=float), (count, 1))
        if t["jitter"] > 0:
            pos += rng.uniform(-t["jitter"], t["jitter"], size=(count, 3))
    elif kind == "random_box":
        pos = rng.uniform(np.asarray(t["min"]), np.asarray(t["max"]), size=(count, 3))
        floor = height_at(pos[:, :2]) + t["clearance"]
        pos[:, 2] = np.maximum(pos[:, 2], floor)
    elif kind == "grid":
        k = np.arange(count)
        cols = t["columns"]
        pos = np.tile(np.asarray(t["origin"], dtype=float), (count, 1))
        pos[:, 0] += (k % cols) * t["spacing"][0]
        pos[:, 1] += (k // cols) * t["spacing"][1]
    else:
        if "xy" in t:
            xy = np.asarray(t["xy"], dtype=float).reshape(count, 2)
        else:
            xy = rng.uniform(np.asarray(t["min"]), np.asarray(t["max"]), size=(count, 2))
        pos = np.column_stack([xy, height_at(xy) + t["offset"]])
    if placement.heading is None:
        heading = rng.uniform(0.0, 2.0 * math.pi, size=count)
    else:
        heading = np.full(count, placement.heading)
    return pos.astype(float), heading
