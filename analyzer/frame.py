"""One tick of ground truth as numpy arrays, decoded from ``world/state`` without per-agent Python.

:func:`frame_from_message` turns a decoded ``world/state`` (protocol/SPEC.md §4.6; the analyzer
checks it first, :mod:`.core`) into a :class:`Frame`: every bulk field is a read-only
``numpy.frombuffer`` view of the message, reshaped; nothing loops over agents.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

_EMPTY3 = np.zeros((0, 3), dtype=np.float64)
_EMPTY3.flags.writeable = False


@dataclass(frozen=True)
class Frame:
    """The world's state at one tick.

    ``kind (N,) int16`` indexes ``kinds``; ``pos (N,3)`` m, ``vel (N,3)`` m/s, ``heading (N,)``
    rad, ``battery (N,)`` J, ``alive (N,) bool``, ``emitting (N,) bool``, ``droplets (P,3)`` m,
    ``slick (M,3)`` (x, y, thickness m), ``slick_radius (M,)`` m and ``oil`` (surfaced,
    recovered, dispersed m³) — None when the world sent none. ``wall`` is the wall-clock second
    it arrived.
    """

    tick: int
    time: float
    kinds: tuple[str, ...]
    kind: NDArray[np.int16]
    pos: NDArray[np.float64]
    vel: NDArray[np.float64]
    heading: NDArray[np.float64]
    battery: NDArray[np.float64]
    alive: NDArray[np.bool_]
    emitting: NDArray[np.bool_]
    droplets: NDArray[np.float64]
    slick: NDArray[np.float64]
    wall: float = 0.0
    slick_radius: NDArray[np.float64] | None = None
    oil: tuple[float, float, float] | None = None

    @property
    def n(self) -> int:
        return int(self.pos.shape[0])

    def kind_mask(self, name: str) -> NDArray[np.bool_]:
        """Agents of kind ``name`` (all False when the scenario has no such kind)."""
        if name not in self.kinds:
            return np.zeros(self.n, dtype=bool)
        return self.kind == self.kinds.index(name)


def _array(msg: dict[str, Any], name: str, dtype: str, shape: tuple[int, ...]) -> NDArray[Any]:
    return np.frombuffer(msg[name], dtype=dtype).reshape(shape)


def frame_from_message(msg: dict[str, Any], wall: float = 0.0) -> Frame:
    """A :class:`Frame` of a decoded ``state`` message (bulk fields still ``bytes``)."""
    n = int(msg["n"])
    droplets = msg.get("droplets")
    slick = msg.get("slick")
    return Frame(
        tick=int(msg["tick"]),
        time=float(msg["time"]),
        kinds=tuple(msg["kinds"]),
        kind=_array(msg, "kind", "<i2", (n,)),
        pos=_array(msg, "pos", "<f8", (n, 3)),
        vel=_array(msg, "vel", "<f8", (n, 3)),
        heading=_array(msg, "heading", "<f8", (n,)),
        battery=_array(msg, "battery", "<f8", (n,)),
        alive=_array(msg, "alive", "u1", (n,)).view(np.bool_),
        emitting=_array(msg, "emitting", "u1", (n,)).view(np.bool_),
        droplets=np.frombuffer(droplets, "<f8").reshape(-1, 3) if droplets else _EMPTY3,
        slick=np.frombuffer(slick, "<f8").reshape(-1, 3) if slick else _EMPTY3,
        wall=wall,
        slick_radius=_optional(msg, "slick_radius"),
        oil=_oil(msg),
    )


def _optional(msg: dict[str, Any], name: str) -> NDArray[np.float64] | None:
    value = msg.get(name)
    return None if value is None else np.frombuffer(value, "<f8")


_OIL = ("oil_surfaced", "oil_recovered", "oil_dispersed")


def _oil(msg: dict[str, Any]) -> tuple[float, float, float] | None:
    if not all(name in msg for name in _OIL):
        return None
    return tuple(float(msg[name]) for name in _OIL)  # type: ignore[return-value]
