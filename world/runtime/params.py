"""Setting one model parameter by a dotted path, e.g. ``sensors.pressure.noise`` = 0.05.

The model is a tree of frozen dataclasses (and mappings); :func:`replace_path` rebuilds the
branch from the root with :func:`dataclasses.replace`, so nothing is mutated in place and every
other sub-model is shared. Only scalars can be set, and only with a value of the same kind as
the current one (a finite number for a number, a bool for a bool, a string for a string), so a
``ctl set`` can never put a wrong type or a NaN into the physics.

Which parameters may change at all, and within which range, is declared once in
:data:`SETTABLE` (``status.params`` lists exactly those): ``gravity``, ``water.*`` or
``features.*`` are not in it, and no range in it can make a reading non-finite (``ctl set
sensors.signal.source_level 1e308`` once put ``inf`` into senses).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_DEPTH = 8


class ParamError(ValueError):
    """The path does not name a settable scalar, or the value does not fit it."""


def _child(node: Any, name: str, path: str) -> Any:
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        if name in {f.name for f in dataclasses.fields(node)}:
            return getattr(node, name)
    elif isinstance(node, Mapping) and name in node:
        return node[name]
    raise ParamError(f"unknown parameter {path!r} (no {name!r} there)")


def get_path(root: Any, path: str) -> Any:
    """The value at ``path`` (dot-separated field or mapping keys)."""
    parts = _split(path)
    node = root
    for name in parts:
        node = _child(node, name, path)
    return node


def _split(path: str) -> list[str]:
    parts = path.split(".")
    if not path or len(parts) > MAX_DEPTH or any(not p for p in parts):
        raise ParamError(f"unknown parameter {path[:80]!r}")
    return parts


def coerce(current: Any, value: Any, path: str) -> Any:
    """``value`` converted to the kind of ``current``, or :class:`ParamError`."""
    if isinstance(current, (bool, np.bool_)):
        if isinstance(value, bool):
            return value
        raise ParamError(f"{path} is a boolean, got {type(value).__name__}")
    if isinstance(current, (int, float, np.integer, np.floating)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{path} is a number, got {type(value).__name__}")
        if not math.isfinite(float(value)):
            raise ParamError(f"{path} must be finite, got {value}")
        if isinstance(current, (int, np.integer)) and not isinstance(current, bool):
            if float(value) != int(value):
                raise ParamError(f"{path} is an integer, got {value}")
            return int(value)
        return float(value)
    if isinstance(current, str):
        if isinstance(value, str) and len(value) <= 200:
            return value
        raise ParamError(f"{path} is a string, got {type(value).__name__}")
    raise ParamError(f"{path} is not a scalar parameter ({type(current).__name__})")


def replace_path(root: Any, path: str, value: Any) -> Any:
    """A copy of ``root`` with the scalar at ``path`` set to ``value`` (checked and coerced)."""
    parts = _split(path)
    chain = [root]
    for name in parts:
        chain.append(_child(chain[-1], name, path))
    new = coerce(chain[-1], value, path)
    for parent, name in zip(reversed(chain[:-1]), reversed(parts), strict=True):
        if isinstance(parent, Mapping):
            copy = dict(parent)
            copy[name] = new
            new = copy
        else:
            new = dataclasses.replace(parent, **{name: new})
    return new


def scalar_leaves(root: Any, prefix: str, max_depth: int = 4, limit: int = 200) -> dict[str, Any]:
    """Every settable scalar under ``root`` as ``{"prefix.a.b": value}`` (depth and count bounded).

    This is what ``status.params`` lists: the names ``ctl set`` accepts under that sub-model.
    """
    out: dict[str, Any] = {}

    def walk(node: Any, path: str, depth: int) -> None:
        if len(out) >= limit:
            return
        if isinstance(node, (bool, np.bool_)):
            out[path] = bool(node)
        elif isinstance(node, (int, float, np.integer, np.floating)):
            if math.isfinite(float(node)):
                out[path] = node.item() if isinstance(node, np.generic) else node
        elif isinstance(node, str):
            out[path] = node
        elif depth < max_depth:
            if dataclasses.is_dataclass(node) and not isinstance(node, type):
                for f in dataclasses.fields(node):
                    if not f.name.startswith("_"):
                        walk(getattr(node, f.name), f"{path}.{f.name}", depth + 1)
            elif isinstance(node, Mapping):
                for key in sorted(k for k in node if isinstance(k, str)):
                    walk(node[key], f"{path}.{key}", depth + 1)

    walk(root, prefix, 0)
    return out


@dataclass(frozen=True)
class Settable:
    """A model parameter ``ctl set`` may change during a run: its type and its range.

    ``pattern`` is a dotted path where ``*`` stands for one name (``sensors.noise.*.sigma``).
    Ranges are chosen so that no value in them can make a reading non-finite (SPEC §1) or a
    cycle unbounded (a sampling step is not settable: 1e-9 m would freeze the world).
    """

    pattern: str
    kind: type
    low: float = -math.inf
    high: float = math.inf
    choices: tuple[str, ...] = ()

    def matches(self, path: str) -> bool:
        parts, want = path.split("."), self.pattern.split(".")
        return len(parts) == len(want) and all(w in ("*", p) for p, w in zip(parts, want,
                                                                           strict=True))

    def check(self, path: str, value: Any) -> str | None:
        """Why ``value`` does not fit (None: it does)."""
        if self.kind is bool:
            return None if isinstance(value, bool) else f"{path} is a boolean, got {value!r:.40}"
        if self.kind is str:
            if value in self.choices:
                return None
            return f"{path} is one of {', '.join(self.choices)}; got {value!r:.40}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{path} is a number, got {type(value).__name__}"
        if self.kind is int and float(value) != int(value):
            return f"{path} is an integer, got {value!r}"
        if not (math.isfinite(float(value)) and self.low <= value <= self.high):
            return f"{path} must be in [{self.low:g}, {self.high:g}], got {value!r}"
        return None


SETTABLE: tuple[Settable, ...] = (
    Settable("sensors.noise.*.sigma", float, 0.0, 1e3),
    Settable("sensors.noise.*.bias", float, -1e3, 1e3),
    Settable("sensors.noise.*.resolution", float, 0.0, 1e3),
    Settable("sensors.noise.*.dropout", float, 0.0, 1.0),
    Settable("sensors.chemical_radius", float, 1e-3, 1e3),
    Settable("sensors.slick_depth", float, 0.0, 1e3),
    Settable("sensors.include_gravity", bool),
    Settable("sensors.sonar.max_range", float, 0.1, 1e4),
    Settable("sensors.sonar.bodies", bool),
    Settable("sensors.sonar.neighbours", int, 0, 64),
    Settable("sensors.sonar.ping_energy", float, 0.0, 1e6),
    Settable("sensors.signal.source_level", float, 0.0, 300.0),
    Settable("sensors.signal.spreading", float, 0.0, 40.0),
    Settable("sensors.signal.absorption", float, 0.0, 1e3),
    Settable("sensors.signal.detection", str, choices=("gaussian", "logistic")),
    Settable("sensors.signal.range_scale", float, 1e-3, 1e5),
    Settable("sensors.signal.width", float, 1e-3, 1e5),
    Settable("sensors.signal.max_range", float, 1e-3, 1e5),
    Settable("sensors.signal.strength_sigma", float, 0.0, 100.0),
    Settable("sensors.signal.strength_resolution", float, 0.0, 100.0),
    Settable("sensors.signal.angle_sigma", float, 0.0, math.pi),
    Settable("sensors.signal.angle_sigma_per_m", float, 0.0, 0.1),
)
"""Every model parameter ``ctl set`` accepts; ``status.params`` lists those the model has."""


def settable(path: str) -> Settable | None:
    """The declaration that covers ``path`` (None: ``ctl set`` refuses it)."""
    return next((s for s in SETTABLE if s.matches(path)), None)
