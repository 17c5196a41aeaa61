"""Setting one model parameter by a dotted path, e.g. ``sensors.pressure.noise`` = 0.05.

The model is a tree of frozen dataclasses (and mappings); :func:`replace_path` rebuilds the
branch from the root with :func:`dataclasses.replace`, so nothing is mutated in place and every
other sub-model is shared. Only scalars can be set, and only with a value of the same kind as
the current one (a finite number for a number, a bool for a bool, a string for a string), so a
``ctl set`` can never put a wrong type or a NaN into the physics.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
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
