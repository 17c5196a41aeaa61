"""Sense bundles: one ``senses/<bundle>`` message a tick for every agent of one host (SPEC §4.16).

A put costs the world about a microsecond of Zenoh's routing whatever the payload's size, so at
1000 agents the per-agent ``sense/<id>`` puts were the largest single part of the world's own
time a cycle after the sensors (docs/runtime.md, Performance). A host of many agents that names
itself in its joins (``join_request.bundle``) gets its agents' senses in one message instead:
the same packed bytes, back to back, with their ids and end offsets beside them.

:class:`SenseBundles` holds which slot is in which bundle; it is written by the join queryable's
thread and read by the world's loop, so every write replaces the array it reads (never edits
it in place). :func:`bundle_messages` cuts one tick's packed buffer into the bundles' payloads.
"""

from __future__ import annotations

import json
import struct
import threading

import msgpack
import numpy as np
import zenoh

from shoal.protocol import keys

DATA_LIMIT = 8 * 1024 * 1024
"""Bytes of senses in one bundle message at most; a larger bundle goes as several (SPEC §4.16
caps a message at 16 MiB)."""


def allowed(config: zenoh.Config) -> bool:
    """Whether a world of ``config`` grants bundles.

    Not when Zenoh's access control is on (a secured run, docs/security.md): its rules let an
    agent subscribe to its own keys only.
    """
    try:
        rules = json.loads(config.get_json("access_control"))
    except (zenoh.ZError, ValueError):
        return True
    return not (isinstance(rules, dict) and rules.get("enabled"))


class SenseBundles:
    """Which agent slots take their senses in which host's bundle.

    ``allowed`` False (a secured world) grants no bundle: every agent keeps ``sense/<id>``.
    """

    def __init__(self, sim: str, n_agents: int, allowed: bool) -> None:
        self.sim = sim
        self.allowed = allowed
        self._lock = threading.Lock()
        self._of = np.full(n_agents, -1, np.int32)  # bundle index per slot, -1: none
        self._names: list[str] = []
        self._keys: list[str] = []
        self._routed: tuple = (None, None, None)  # (the array of, the ids, their route)

    def assign(self, slot: int, bundle: str | None) -> str | None:
        """Put ``slot`` in ``bundle`` (None: in none); the bundle granted, or None."""
        granted = bundle if self.allowed else None
        with self._lock:
            index = -1
            if granted is not None:
                if granted not in self._names:
                    self._names.append(granted)
                    self._keys.append(keys.senses(self.sim, granted))
                index = self._names.index(granted)
            if self._of[slot] != index:
                of = self._of.copy()
                of[slot] = index
                self._of = of
        return granted

    def held(self) -> dict[str, int]:
        """Each bundle's name and how many slots it holds now (the ctl status's)."""
        of, names = self._of, list(self._names)
        counts = np.bincount(of[of >= 0], minlength=len(names))
        return {name: int(count) for name, count in zip(names, counts, strict=True) if count}

    def route(self, ids: np.ndarray) -> tuple[np.ndarray | None,
                                              list[tuple[str, np.ndarray]]]:
        """Split a tick's sensing ``ids`` into the senses put alone and each bundle's.

        Returns ``ids`` with -1 where the agent is bundled (None: every one is), and each
        bundle's key with the positions in ``ids`` of its senses, ascending. The answer is kept
        while neither the bundles nor the sensing agents change (most ticks).
        """
        of = self._of  # one read: a join may replace it meanwhile
        last_of, last_ids, routed = self._routed
        if of is last_of and np.array_equal(ids, last_ids):
            return routed
        where = of[ids]
        if not where.size or where.max() < 0:
            routed = ids, []
        else:
            own = np.where(where < 0, ids, -1)
            groups = [(self._keys[b], np.flatnonzero(where == b))
                      for b in np.unique(where[where >= 0])]
            routed = (own if own.max() >= 0 else None), groups
        self._routed = of, ids.copy(), routed
        return routed


Message = tuple[bytes, np.ndarray]
"""One ``senses`` payload in two parts: the msgpack map up to and including the ``data`` bin's
header, then the senses themselves (a view of the packed buffer where they lie together), so
that the payload is put with one copy of the senses (``header + data``)."""


def bundle_messages(tick: int, ids: np.ndarray, buffer: np.ndarray, bounds: np.ndarray,
                    positions: np.ndarray, limit: int = DATA_LIMIT) -> list[Message]:
    """The ``senses`` payloads of the senses at ``positions``.

    Message k of ``buffer`` spans ``bounds[k]:bounds[k+1]`` and is agent ``ids[k]``'s. Each
    payload holds at most ``limit`` bytes of senses, unless one sense alone is more.
    """
    first, last = int(positions[0]), int(positions[-1])
    if last - first + 1 == positions.size and bounds[last + 1] - bounds[first] <= limit:
        # the common case: one message of senses that lie together (one host's slots in a row)
        data = buffer[bounds[first]:bounds[last + 1]]
        return [(_header(tick, ids[first:last + 1], bounds[first + 1:last + 2] - bounds[first],
                         data.size), data)]
    lo, hi = bounds[positions], bounds[positions + 1]
    sizes = hi - lo
    out, start = [], 0
    while start < positions.size:
        total = np.cumsum(sizes[start:])
        stop = start + max(1, int(np.searchsorted(total, limit, side="right")))
        out.append(_message(tick, ids[positions[start:stop]], buffer, lo[start:stop],
                            hi[start:stop]))
        start = stop
    return out


def _message(tick: int, ids: np.ndarray, buffer: np.ndarray, lo: np.ndarray,
             hi: np.ndarray) -> Message:
    """One ``senses`` payload; its data is a view of ``buffer`` when the senses lie together."""
    if np.array_equal(lo[1:], hi[:-1]):
        data = buffer[lo[0]:hi[-1]]
        ends = hi - lo[0]
    else:
        data = np.concatenate([buffer[a:b] for a, b in zip(lo.tolist(), hi.tolist(),
                                                           strict=True)])
        ends = np.cumsum(hi - lo)
    return _header(tick, ids, ends, data.size), data


def _header(tick: int, ids: np.ndarray, ends: np.ndarray, size: int) -> bytes:
    """The map ``{v, tick, ids, ends, data}`` in SPEC order, up to the ``data`` bin's header."""
    packer = msgpack.Packer(use_bin_type=True)
    return b"".join((packer.pack_map_header(5), packer.pack("v"), packer.pack(1),
                     packer.pack("tick"), packer.pack(tick),
                     packer.pack("ids"), packer.pack(ids.astype("<i4").tobytes()),
                     packer.pack("ends"), packer.pack(ends.astype("<i4").tobytes()),
                     packer.pack("data"), _bin_header(size)))


def _bin_header(size: int) -> bytes:
    """A msgpack ``bin`` header (msgpack-python's Packer writes none on its own)."""
    if size < 1 << 8:
        return struct.pack(">BB", 0xC4, size)
    if size < 1 << 16:
        return struct.pack(">BH", 0xC5, size)
    return struct.pack(">BI", 0xC6, size)
