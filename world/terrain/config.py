"""Build a :class:`Terrain` from a scenario's ``[terrain]`` table (documented in docs/terrain.md).

Keys by ``kind`` (``where`` prefixes every error, e.g. ``"scenarios/x.toml: terrain.size"``):

==============  ===========================================================================
kind            keys (besides ``kind``, ``origin``)
==============  ===========================================================================
``heightmap``   ``path``, ``size``, ``scale`` (0.2), ``offset`` (-48), ``resolution``
``smoothed``    ``path``, ``size``, ``levels`` (2), ``noise`` (1.0), ``roughness`` (0.5),
                ``scale``, ``offset``, ``seed``
``random``      ``size``, ``resolution`` (257), ``roughness`` (0.5), ``depth`` (30),
                ``relief`` (20), ``noise`` (relief / 2), ``seed``
``npy``         ``path``, ``size`` or ``spacing``, ``scale`` (1), ``offset`` (0), ``resolution``
``flat``        ``size``, ``depth`` (30), ``resolution`` (2)
==============  ===========================================================================

``size`` defaults to ``[256, 256]`` metres, ``origin`` to ``[0, 0]``. Paths are relative to
``base_dir`` (the scenario file's folder). ``seed`` fixes the terrain independently of the
run's seed (``shoal.rng.stream(seed, "terrain")``); otherwise the passed ``rng`` is used.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from shoal.errors import ScenarioError, TerrainError
from shoal.rng import stream
from shoal.world.terrain.diamond_square import (
    is_two_power_plus_one,
    random_terrain,
    smoothed_heightmap,
)
from shoal.world.terrain.heightfield import Terrain
from shoal.world.terrain.heightmap import flat, load_heightmap, load_npy, resample

KEYS: dict[str, frozenset[str]] = {
    "heightmap": frozenset({"path", "size", "scale", "offset", "resolution"}),
    "smoothed": frozenset(
        {"path", "size", "levels", "noise", "roughness", "scale", "offset", "seed"}
    ),
    "random": frozenset({"size", "resolution", "roughness", "depth", "relief", "noise", "seed"}),
    "npy": frozenset({"path", "size", "spacing", "scale", "offset", "resolution"}),
    "flat": frozenset({"size", "depth", "resolution"}),
}
COMMON = frozenset({"kind", "origin"})
DEFAULT_SIZE = (256.0, 256.0)


class _Table:
    """Typed reads of one table's keys, each error naming ``where.key``."""

    def __init__(self, table: Mapping[str, Any], where: str) -> None:
        self.table = table
        self.where = where

    def _fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.where}.{key}", problem)

    def has(self, key: str) -> bool:
        return key in self.table

    def number(
        self, key: str, default: float | None, *, low: float | None = None,
        high: float | None = None,
    ) -> float:  # fmt: skip
        value = self.table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self._fail(key, f"expected a number, got {value!r}")
        value = float(value)
        if not np.isfinite(value):
            raise self._fail(key, f"expected a finite number, got {value}")
        if low is not None and value < low:
            raise self._fail(key, f"expected a number >= {low:g}, got {value:g}")
        if high is not None and value > high:
            raise self._fail(key, f"expected a number <= {high:g}, got {value:g}")
        return value

    def integer(self, key: str, default: int, *, low: int, high: int) -> int:
        value = self.table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self._fail(key, f"expected an integer, got {value!r}")
        if not low <= value <= high:
            raise self._fail(key, f"expected an integer in {low}..{high}, got {value}")
        return value

    def pair(
        self, key: str, default: tuple[float, float], *, positive: bool
    ) -> tuple[float, float]:
        value = self.table.get(key, default)
        ok = (
            isinstance(value, (list, tuple))
            and len(value) == 2
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                for v in value
            )
        )
        if not ok or (positive and min(value) <= 0):
            kind = "positive " if positive else ""
            raise self._fail(key, f"expected [x, y], two finite {kind}numbers, got {value!r}")
        return float(value[0]), float(value[1])

    def resolution(self, key: str = "resolution") -> tuple[int, int] | None:
        value = self.table.get(key)
        if value is None:
            return None
        if isinstance(value, int) and not isinstance(value, bool):
            value = [value, value]
        ok = (
            isinstance(value, (list, tuple))
            and len(value) == 2
            and all(
                isinstance(v, int) and not isinstance(v, bool) and 2 <= v <= 4097 for v in value
            )
        )
        if not ok:
            raise self._fail(key, f"expected vertices per side, n or [nx, ny] in 2..4097, "
                                  f"got {value!r}")  # fmt: skip
        return int(value[0]), int(value[1])

    def path(self, base_dir: Path) -> Path:
        value = self.table.get("path")
        if not isinstance(value, str) or not value:
            raise self._fail(
                "path", f"expected a file path (relative to {base_dir}), got {value!r}"
            )
        path = Path(value)
        return path if path.is_absolute() else base_dir / path


def terrain_from_config(
    table: Mapping[str, Any],
    *,
    where: str,
    base_dir: str | Path = ".",
    rng: np.random.Generator | None = None,
) -> Terrain:
    """The terrain a ``[terrain]`` table describes; see the module docstring for the keys."""
    if not isinstance(table, Mapping):
        raise ScenarioError(where, f"expected a table, got {type(table).__name__}")
    kind = table.get("kind", "flat")
    if kind not in KEYS:
        raise ScenarioError(
            f"{where}.kind", f"expected one of {', '.join(map(repr, KEYS))}, got {kind!r}"
        )
    allowed = KEYS[kind] | COMMON
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"{where}.{key}",
                f"unknown key for kind {kind!r}; expected one of {', '.join(sorted(allowed))}",
            )
    t = _Table(table, where)
    base = Path(base_dir)
    origin = t.pair("origin", (0.0, 0.0), positive=False)
    size = t.pair("size", DEFAULT_SIZE, positive=True)
    try:
        terrain = _build(kind, t, base, origin, size, rng)
    except TerrainError as err:
        raise TerrainError(f"{where}: {err}") from err
    return terrain


def _generator(t: _Table, rng: np.random.Generator | None) -> np.random.Generator:
    if t.has("seed"):
        seed = t.integer("seed", 0, low=0, high=2**63 - 1)
        return stream(seed, "terrain")
    if rng is None:
        raise ScenarioError(f"{t.where}.seed", "this terrain kind is random: give a seed")
    return rng


def _build(
    kind: str,
    t: _Table,
    base: Path,
    origin: tuple[float, float],
    size: tuple[float, float],
    rng: np.random.Generator | None,
) -> Terrain:
    if kind == "flat":
        res = t.resolution() or (2, 2)
        return flat(t.number("depth", 30.0, low=0.0), *size, resolution=res, origin=origin)
    if kind == "random":
        res = t.resolution() or (257, 257)
        if res[0] != res[1] or not is_two_power_plus_one(res[0]):
            raise ScenarioError(
                f"{t.where}.resolution",
                f"expected one number of vertices per side of the form 2^k + 1 "
                f"(3, 5, ..., 129, 257, 513), got {t.table.get('resolution')!r}",
            )
        relief = t.number("relief", 20.0, low=0.0)
        return random_terrain(
            res[0], *size, t.number("roughness", 0.5, low=0.0, high=1.0), _generator(t, rng),
            depth=t.number("depth", 30.0), relief=relief,
            noise=t.number("noise", 0.5 * relief, low=0.0), origin=origin,
        )  # fmt: skip
    path = t.path(base)
    if kind == "smoothed":
        scale = t.number("scale", None) if t.has("scale") else None
        offset = t.number("offset", None) if t.has("offset") else None
        return smoothed_heightmap(
            path, *size, t.integer("levels", 2, low=0, high=8), t.number("noise", 1.0, low=0.0),
            _generator(t, rng), roughness=t.number("roughness", 0.5, low=0.0, high=1.0),
            scale=scale, offset=offset, origin=origin,
        )  # fmt: skip
    if kind == "heightmap":
        terrain = load_heightmap(
            path, *size, t.number("scale", 0.2), t.number("offset", -48.0), origin=origin
        )
    else:  # npy
        if t.has("spacing") and t.has("size"):
            raise ScenarioError(f"{t.where}.spacing", "give either size or spacing, not both")
        scale, offset = t.number("scale", 1.0), t.number("offset", 0.0)
        if t.has("spacing"):
            spacing = t.pair("spacing", (1.0, 1.0), positive=True)
            terrain = load_npy(path, spacing=spacing, scale=scale, offset=offset, origin=origin)
        else:
            terrain = load_npy(
                path, size_x=size[0], size_y=size[1], scale=scale, offset=offset, origin=origin
            )
    res = t.resolution()
    return terrain if res is None else resample(terrain, *res)
