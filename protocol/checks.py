"""Precompiled value checkers for the message schemas in ``protocol/SPEC.md``.

Each builder returns a checker ``check(value, path) -> value`` that validates one field and
returns it in canonical form (integers given where a float is expected become floats, bytes-like
values become ``bytes``). A checker raises :class:`~shoal.errors.ProtocolError` with a reason that
starts with the field's path, e.g. ``act.thrust[1]: expected a finite number, got nan``.

Checkers are built once at import time from the schema tables; decoding a message runs only
these closures, never interprets the schema.
"""

from __future__ import annotations

import math
import numbers as _numbers
import reprlib
from collections.abc import Callable, Collection
from typing import Any

import numpy as _np

from shoal.errors import ProtocolError

Check = Callable[[Any, str], Any]

_isfinite = math.isfinite


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 40, 40


def show(value: Any) -> str:
    """A short repr of an untrusted value, for error texts.

    ``reprlib`` stops at three levels and a few items, so a value nested a thousand lists deep
    (which msgpack unpacks) or a list of 10^5 items costs no recursion error and no megabyte
    string.
    """
    text = _REPR.repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def fail(path: str, expected: str, value: Any) -> ProtocolError:
    """The error for a field ``path`` that holds ``value`` instead of ``expected``."""
    return ProtocolError(f"{path}: expected {expected}, got {type(value).__name__} {show(value)}")


def _as_float(value: Any, path: str) -> float:
    kind = type(value)
    if kind is float:
        if _isfinite(value):
            return value
        raise ProtocolError(f"{path}: expected a finite number, got {value!r}")
    if kind is int:
        return float(value)
    if kind is not bool and isinstance(value, _numbers.Real) and not isinstance(value, _np.bool_):
        # numpy scalars on the encode side
        return _as_float(float(value), path)
    raise fail(path, "a finite number", value)


def number() -> Check:
    """A finite float64 (integers are accepted and widened)."""
    return _as_float


def optional_number() -> Check:
    """A finite float64 or nil (a reading lost to dropout, an undefined metric)."""

    def check(value: Any, path: str) -> float | None:
        return None if value is None else _as_float(value, path)

    return check


def integer(lo: int | None = None, hi: int | None = None) -> Check:
    """An integer (not a bool) within ``[lo, hi]`` when given."""

    def check(value: Any, path: str) -> int:
        if type(value) is not int:
            if type(value) is not bool and isinstance(value, _numbers.Integral):  # numpy ints
                value = int(value)
            else:
                raise fail(path, "an integer", value)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ProtocolError(f"{path}: {value} is outside [{lo}, {hi}]")
        return value

    return check


def boolean() -> Check:
    """A msgpack boolean (``true``/``false``; integers are not booleans)."""

    def check(value: Any, path: str) -> bool:
        if value is True or value is False:
            return value
        if isinstance(value, _np.bool_):  # numpy booleans on the encode side
            return bool(value)
        raise fail(path, "a boolean", value)

    return check


def optional_boolean() -> Check:
    """A boolean or nil."""
    inner = boolean()

    def check(value: Any, path: str) -> bool | None:
        return None if value is None else inner(value, path)

    return check


def string(max_len: int = 256, choices: Collection[str] | None = None) -> Check:
    """A UTF-8 string of at most ``max_len`` characters, one of ``choices`` when given."""
    allowed = frozenset(choices) if choices is not None else None

    def check(value: Any, path: str) -> str:
        if type(value) is not str:
            raise fail(path, "a string", value)
        if len(value) > max_len:
            raise ProtocolError(f"{path}: string of {len(value)} characters exceeds {max_len}")
        if allowed is not None and value not in allowed:
            raise ProtocolError(f"{path}: {show(value)} is not one of {sorted(allowed)}")
        return value

    return check


def binary(max_len: int) -> Check:
    """A msgpack ``bin`` of at most ``max_len`` bytes."""

    def check(value: Any, path: str) -> bytes:
        if type(value) is not bytes:
            if isinstance(value, (bytearray, memoryview)):
                value = bytes(value)
            else:
                raise fail(path, "binary (msgpack bin)", value)
        if len(value) > max_len:
            raise ProtocolError(f"{path}: {len(value)} bytes exceed the limit of {max_len}")
        return value

    return check


_FLOAT = {float}
_INT = {int}


def floats_ok(value: Any) -> bool:
    """True when ``value`` is a list of finite floats (fast, C-level checks only)."""
    if type(value) is not list:
        return False
    if not value:
        return True
    if set(map(type, value)) != _FLOAT:
        return False
    total = sum(value)
    return total - total == 0.0  # false for any nan/inf (or an overflowing sum: slow path)


def vector(length: int, allow_nil: bool = False) -> Check:
    """An array of exactly ``length`` finite numbers (nil too when ``allow_nil``)."""

    def check(value: Any, path: str) -> list[float] | None:
        if type(value) is list and len(value) == length:
            if length == 3:
                x, y, z = value
                if type(x) is float and type(y) is float and type(z) is float:
                    total = x + y + z
                    if total - total == 0.0:
                        return value
            elif floats_ok(value):
                return value
        if value is None and allow_nil:
            return None
        if not isinstance(value, (list, tuple)):
            raise fail(path, f"an array of {length} numbers", value)
        if len(value) != length:
            raise ProtocolError(f"{path}: expected {length} numbers, got {len(value)}")
        return [_as_float(item, f"{path}[{i}]") for i, item in enumerate(value)]

    return check


def _array(value: Any, path: str, max_len: int, expected: str) -> None:
    """An array's own checks, before its items': a list (or tuple) of at most ``max_len``."""
    if not isinstance(value, (list, tuple)):
        raise fail(path, expected, value)
    if len(value) > max_len:
        raise ProtocolError(f"{path}: {len(value)} items exceed the limit of {max_len}")


def numbers(max_len: int) -> Check:
    """An array of at most ``max_len`` finite numbers."""

    def check(value: Any, path: str) -> list[float]:
        if floats_ok(value) and len(value) <= max_len:
            return value
        _array(value, path, max_len, "an array of numbers")
        return [_as_float(item, f"{path}[{i}]") for i, item in enumerate(value)]

    return check


def integers(lo: int, hi: int, max_len: int) -> Check:
    """An array of at most ``max_len`` integers within ``[lo, hi]``."""
    item = integer(lo, hi)

    def check(value: Any, path: str) -> list[int]:
        if type(value) is list and len(value) <= max_len and (
                not value or (set(map(type, value)) == _INT and min(value) >= lo
                              and max(value) <= hi)):
            return value
        _array(value, path, max_len, "an array of integers")
        return [item(x, f"{path}[{i}]") for i, x in enumerate(value)]

    return check


def array_of(item: Check, max_len: int) -> Check:
    """An array of at most ``max_len`` items, each checked by ``item``."""

    def check(value: Any, path: str) -> list[Any]:
        _array(value, path, max_len, "an array")
        out = list(value)
        for i, x in enumerate(out):
            try:
                out[i] = item(x, path)
            except ProtocolError:  # say which item, computing the path only on failure
                item(x, f"{path}[{i}]")
                raise
        return out

    return check


def map_of(value_check: Check, max_len: int, max_key: int = 64) -> Check:
    """A map with string keys (at most ``max_key`` characters) and checked values."""

    def check(value: Any, path: str) -> dict[str, Any]:
        if type(value) is not dict:
            raise fail(path, "a map", value)
        if len(value) > max_len:
            raise ProtocolError(f"{path}: {len(value)} entries exceed the limit of {max_len}")
        out = {}
        for key, item in value.items():
            if type(key) is not str or len(key) > max_key:
                raise ProtocolError(f"{path}: keys must be strings of at most {max_key} characters")
            out[key] = value_check(item, f"{path}.{key}")
        return out

    return check


def scalar_value(max_str: int = 256) -> Check:
    """A finite number, a boolean, or a string: the values of ``eval`` and ``params`` maps."""
    text = string(max_str)

    def check(value: Any, path: str) -> Any:
        if value is True or value is False:
            return value
        if type(value) is str:
            return text(value, path)
        return _as_float(value, path) if type(value) is float else integer_or_float(value, path)

    return check


def integer_or_float(value: Any, path: str) -> int | float:
    """An integer kept as an integer, or a finite float."""
    if type(value) is int:
        return value
    return _as_float(value, path)


MAX_DEPTH = 16
"""How deeply free-form values (event details, ctl status) may nest."""


def any_value(max_len: int = 4096) -> Check:
    """Any msgpack value (a status or event detail); only checked to be plain, finite data."""

    def walk(value: Any, path: str, depth: int) -> Any:
        if value is None or type(value) in (bool, int, str, bytes):
            return value
        if type(value) is float:
            if not _isfinite(value):
                raise ProtocolError(f"{path}: expected a finite number, got {value!r}")
            return value
        if isinstance(value, (list, tuple, dict)):
            if depth >= MAX_DEPTH:
                raise ProtocolError(f"{path}: nested deeper than {MAX_DEPTH} levels")
            if len(value) > max_len:
                raise ProtocolError(f"{path}: {len(value)} items exceed the limit of {max_len}")
            if type(value) is not dict:
                return [walk(x, f"{path}[{i}]", depth + 1) for i, x in enumerate(value)]
            out = {}
            for key, item in value.items():
                if type(key) is not str:
                    raise ProtocolError(f"{path}: keys must be strings")
                out[key] = walk(item, f"{path}.{key}", depth + 1)
            return out
        if isinstance(value, _np.generic):
            return walk(value.item(), path, depth)
        raise fail(path, "plain data (nil, bool, number, string, bin, array, map)", value)

    def check(value: Any, path: str) -> Any:
        return walk(value, path, 0)

    return check
