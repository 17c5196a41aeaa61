"""One tick of sensor readings for all agents, and the per-agent dicts the world publishes.

:class:`SensorReadings` holds arrays over all N agents (``pressure (N,)``, ``flow (N, 3)``,
``sonar (N, B)``, ...) and the signal's detections as flat arrays sorted by receiver.
:meth:`SensorReadings.encode_all` turns them into one plain-Python dict per agent (floats,
ints, bools, lists; msgpack-ready, no numpy scalars) holding only the keys of that agent's
kind's suite: each array is converted with ``tolist()`` once, then indexed per agent.
Dropped readings (``NaN``) become ``None``.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache, lru_cache

import numpy as np


@cache
def builtin_layout() -> tuple[tuple[str, tuple[str, ...]], ...]:
    """Each built-in sensor's keys in an agent's reading, in computing order."""
    from shoal.world.sensors.registry import builtin

    return tuple((s.name, s.key_names) for s in builtin())


_SIGNAL_FLAT = ("signal_receiver", "signal_emitter", "signal_dir", "signal_strength",
                "signal_emitters")


@dataclass(frozen=True, eq=False)
class SensorReadings:
    """Readings of one tick. ``fields`` maps reading keys to ``(N, ...)`` arrays.

    ``computed`` names the sensors computed this tick (those some alive agent carries);
    ``kind_suites[k]`` the sensors kind ``k`` (index into ``model.bodies.kinds``) carries.
    """

    tick: int
    time: float
    agent_kind: np.ndarray
    kind_suites: tuple[frozenset[str], ...]
    computed: frozenset[str]
    fields: Mapping[str, np.ndarray]
    signal: Mapping[str, np.ndarray] = field(default_factory=dict)
    layout: tuple[tuple[str, tuple[str, ...]], ...] = field(default_factory=builtin_layout)
    """Per sensor of the model, in computing order: its keys in an agent's reading."""

    @property
    def num_agents(self) -> int:
        return int(self.agent_kind.shape[0])

    def __getitem__(self, key: str) -> np.ndarray:
        """The array of one reading key, e.g. ``readings["pressure"]`` ``(N,)``."""
        if key in self.fields:
            return self.fields[key]
        return self.signal[key]

    def keys_for_kind(self, kind: int) -> tuple[str, ...]:
        """The dict keys an agent of kind index ``kind`` receives, in the documented order."""
        return _kind_keys(self.layout, self.kind_suites[kind], self.computed)

    def signal_padded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The signal as padded arrays over all emitters of the tick.

        Returns ``(emitters (E,), mask (N, E), dir (N, E, 3), strength (N, E))``; entries
        where ``mask`` is False are 0.
        """
        n = self.num_agents
        emitters = self.signal.get("signal_emitters", np.zeros(0, dtype=np.int64))
        e = emitters.shape[0]
        mask = np.zeros((n, e), dtype=bool)
        direction = np.zeros((n, e, 3))
        strength = np.zeros((n, e))
        if e and self.signal["signal_receiver"].size:
            col = np.searchsorted(emitters, self.signal["signal_emitter"])
            row = self.signal["signal_receiver"]
            mask[row, col] = True
            direction[row, col] = self.signal["signal_dir"]
            strength[row, col] = self.signal["signal_strength"]
        return emitters, mask, direction, strength

    def for_agent(self, i: int) -> dict[str, object]:
        """Agent ``i``'s readings as plain Python values, only its kind's sensors."""
        return self.encode_all([i])[0]

    def encode_all(self, ids: Iterable[int]) -> list[dict[str, object]]:
        """One dict per agent id in ``ids`` (the same layout as :meth:`for_agent`).

        Each array is converted once (``tolist``); per agent the work is one ``dict(zip(...))``
        over a row tuple built in C, plus three list slices for the signal.
        """
        collecting = gc.isenabled()
        gc.disable()  # thousands of new lists would trigger collections that find no garbage
        try:
            return self._encode([int(i) for i in ids])
        finally:
            if collecting:
                gc.enable()

    def _encode(self, ids: list[int]) -> list[dict[str, object]]:
        kinds = self.agent_kind.tolist()
        layout = kind_layout(self.layout, self.kind_suites, self.computed, tuple(self.fields))
        wanted = set(kinds) if len(ids) >= len(kinds) else {kinds[i] for i in ids}
        names: dict[int, tuple[str, ...]] = {}
        columns: dict[str, list] = {}
        for k in wanted:
            names[k] = layout[k][0]
            for key in names[k]:
                if key not in columns:
                    columns[key] = _column(self.fields[key])
        rows = {k: list(zip(*(columns[key] for key in names[k]), strict=True)) if names[k]
                else None for k in wanted}
        with_signal = {k for k in wanted if layout[k][1]}
        if with_signal:
            receiver = self.signal["signal_receiver"]
            offsets = np.searchsorted(receiver, np.arange(self.num_agents + 1)).tolist()
            sid = self.signal["signal_emitter"].tolist()
            sdir = self.signal["signal_dir"].tolist()
            sstr = self.signal["signal_strength"].tolist()
        out: list[dict[str, object]] = []
        append = out.append
        for i in ids:
            k = kinds[i]
            row = rows[k]
            reading = dict(zip(names[k], row[i], strict=True)) if row is not None else {}
            if k in with_signal:
                lo, hi = offsets[i], offsets[i + 1]
                reading["signal_id"] = sid[lo:hi]
                reading["signal_dir"] = sdir[lo:hi]
                reading["signal_strength"] = sstr[lo:hi]
            append(reading)
        return out


@lru_cache(maxsize=256)
def _kind_keys(layout: tuple[tuple[str, tuple[str, ...]], ...], suite: frozenset[str],
               computed: frozenset[str]) -> tuple[str, ...]:
    carried = suite & computed
    return tuple(k for name, keys in layout if name in carried for k in keys)


@lru_cache(maxsize=64)
def kind_layout(layout: tuple[tuple[str, tuple[str, ...]], ...],
                suites: tuple[frozenset[str], ...], computed: frozenset[str],
                fields: tuple[str, ...]) -> tuple[tuple[tuple[str, ...], bool], ...]:
    """Per kind: the array-backed keys of its dict, and whether it gets the signal lists.

    The one definition of an agent's reading layout: the dicts and the packed sense writer
    both follow it.
    """
    out = []
    for suite in suites:
        keys = _kind_keys(layout, suite, computed)
        out.append((tuple(key for key in keys if key in fields), "signal_id" in keys))
    return tuple(out)


def _column(values: np.ndarray) -> list:
    """``values.tolist()`` with rows holding a NaN (a dropped reading) replaced by ``None``."""
    column = values.tolist()
    if values.dtype.kind == "f" and math.isnan(values.sum()):  # one call when nothing is lost
        lost = np.isnan(values)
        if lost.ndim > 1:
            lost = lost.any(axis=tuple(range(1, lost.ndim)))
        for i in np.flatnonzero(lost).tolist():
            column[i] = None
    return column
