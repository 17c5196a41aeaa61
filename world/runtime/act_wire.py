"""``act/<id>`` messages read straight from their bytes, a whole batch in one pass.

The world receives one act per agent per cycle; decoding each into a dict with the protocol
codec and checking it field by field cost ~7 µs of the world's own thread per act, most of a
1000-agent cycle (docs/runtime.md, Performance). :func:`accept_run` takes the common act — the
one every SDK sends — without building anything: it walks the MessagePack bytes of the batch,
one message after another, and writes each into the agent's row of the action table
(:func:`shoal.world.actions.action_table`), stopping at the first message it cannot take as
it is.

It takes a message only when the general path (``decode_act`` and
:func:`shoal.world.actions.validate_action` in :class:`~.ingress.ActInbox`) would accept it with
no problem to report, and then writes the same values. That is: a fixmap whose keys are only
``v``, ``id``, ``tick``, ``thrust``, ``fins``, ``emit``, ``dock`` (the sonar's fields are rare
beside them and take the general path), each at most once, in any order,
ending exactly at the message's end within the size limit; ``v`` 1; ``id`` the key's id, a live
agent; ``tick`` the tick being collected (unsigned ints in any msgpack width); ``thrust`` and
``fins`` arrays of 3 and 2 float64 in [-1, 1]; ``emit`` a bool; ``dock`` -1 or an agent id;
any of the last four may be nil or absent. Everything else — a clip, an error, a late or future
tick, float32, a signed-int form, an unknown key — stops the run, and the caller hands that one
message to the general path, which says exactly what is wrong (protocol/SPEC.md §6), then
resumes the run after it. Arrival order is kept, so the latest act of a tick still wins.
tests/test_act_wire.py checks both paths against each other on a grid of encodings.
"""

from __future__ import annotations

import numba
import numpy as np

from shoal.world.actions import DOCK, EMIT, FINS, PRESENT, THRUST, action_table

_V, _ID, _TICK, _THRUST, _FINS, _EMIT, _DOCK = range(7)
_NONE = -1


@numba.njit(cache=True, nogil=True)
def _key(buffer, at, length):
    """Which act key the ``length`` bytes at ``at`` spell (-1: none of them)."""
    c = buffer[at]
    if length == 1:
        return _V if c == 0x76 else _NONE  # v
    if length == 2:
        return _ID if c == 0x69 and buffer[at + 1] == 0x64 else _NONE  # id
    if length == 6:  # thrust
        if (c == 0x74 and buffer[at + 1] == 0x68 and buffer[at + 2] == 0x72
                and buffer[at + 3] == 0x75 and buffer[at + 4] == 0x73 and buffer[at + 5] == 0x74):
            return _THRUST
        return _NONE
    if length != 4:
        return _NONE
    word = (c << 24) | (buffer[at + 1] << 16) | (buffer[at + 2] << 8) | buffer[at + 3]
    if word == 0x7469636B:  # tick
        return _TICK
    if word == 0x66696E73:  # fins
        return _FINS
    if word == 0x656D6974:  # emit
        return _EMIT
    if word == 0x646F636B:  # dock
        return _DOCK
    return _NONE


@numba.njit(cache=True, nogil=True)
def _uint(buffer, at, end):
    """An unsigned msgpack int at ``at``: (value, next position); value -1 if it is not one."""
    c = buffer[at]
    if c < 0x80:
        return np.int64(c), at + 1
    width = 1 if c == 0xCC else 2 if c == 0xCD else 4 if c == 0xCE else 8 if c == 0xCF else 0
    if width == 0 or at + 1 + width > end or (width == 8 and buffer[at + 1] >= 0x80):
        return np.int64(-1), at
    value = np.int64(0)
    for b in range(width):
        value = (value << 8) | buffer[at + 1 + b]
    return value, at + 1 + width


@numba.njit(cache=True, nogil=True)
def _unit_floats(buffer, at, end, count, row, column, bits):
    """``count`` float64 in [-1, 1] at ``at`` into ``row[column:]``; next position or -1."""
    if at + 9 * count > end:
        return -1
    words = bits.view(np.uint64)
    for k in range(count):
        if buffer[at] != 0xCB:
            return -1
        word = np.uint64(0)
        for b in range(8):
            word = (word << np.uint64(8)) | np.uint64(buffer[at + 1 + b])
        words[0] = word
        x = bits[0]
        if not -1.0 <= x <= 1.0:  # also False for a NaN
            return -1
        row[column + k] = x
        at += 9
    return at


@numba.njit(cache=True, nogil=True)
def _read(buffer, at, end, agent_id, tick, n_agents, row, blank, bits):
    """One act into ``row`` (reset to ``blank`` first); False if the general path must look."""
    row[:] = blank
    head = buffer[at]
    if head & 0xF0 != 0x80:
        return False
    at += 1
    seen = 0
    for _ in range(head & 0x0F):
        if at >= end or buffer[at] & 0xE0 != 0xA0:
            return False
        length = buffer[at] & 0x1F
        at += 1
        if at + length >= end:
            return False
        key = _key(buffer, at, length)
        if key == _NONE or seen & (1 << key):
            return False
        seen |= 1 << key
        at += length
        c = buffer[at]
        if key == _V:
            if c != 1:
                return False
            at += 1
        elif key == _ID or key == _TICK:
            value, at = _uint(buffer, at, end)
            if value != (agent_id if key == _ID else tick):
                return False
        elif c == 0xC0:  # nil: an optional field left out
            at += 1
        elif key == _THRUST or key == _FINS:
            count = 3 if key == _THRUST else 2
            if c != 0x90 | count:
                return False
            at = _unit_floats(buffer, at + 1, end, count, row, THRUST if count == 3 else FINS,
                              bits)
            if at < 0:
                return False
        elif key == _EMIT:
            if c != 0xC2 and c != 0xC3:
                return False
            row[EMIT] = 1.0 if c == 0xC3 else 0.0
            at += 1
        elif c == 0xFF:  # dock -1
            at += 1
        else:
            value, at = _uint(buffer, at, end)
            if not 0 <= value < n_agents:
                return False
            row[DOCK] = value
    row[PRESENT] = 1.0
    return at == end and (seen & 0b111) == 0b111  # v, id and tick


@numba.njit(cache=True, nogil=True)
def accept_run(buffer, bounds, agent_ids, start, live, tick, n_agents, max_size, blank, table,
               arrived):
    """Take messages ``start, start + 1, ...`` of a batch while the fast path can take them.

    Message ``k`` is ``buffer[bounds[k]:bounds[k + 1]]`` from the key of agent ``agent_ids[k]``
    (-1: not a known agent key). Each taken act overwrites its agent's row of ``table`` and its
    id goes to ``arrived``; ``blank`` is the row of an agent that did not act. Returns
    ``(stop, taken)``: the index of the first message not taken (the batch's length if all
    were) and how many ids ``arrived`` holds.
    """
    row = np.empty(table.shape[1])
    bits = np.empty(1, np.float64)
    taken = 0
    k = start
    while k < agent_ids.shape[0]:
        agent_id = agent_ids[k]
        lo, hi = bounds[k], bounds[k + 1]
        if agent_id < 0 or hi <= lo or hi - lo > max_size or live[agent_id] == 0:
            break
        if not _read(buffer, lo, hi, agent_id, tick, n_agents, row, blank, bits):
            break
        table[agent_id, :] = row
        arrived[taken] = agent_id
        taken += 1
        k += 1
    return k, taken


def warm_up() -> None:
    """Compile (or load from numba's cache) the reader on a one-act batch."""
    import msgpack

    data = msgpack.packb({"v": 1, "id": 0, "tick": 0, "thrust": [0.0, 0.0, 0.0],
                          "fins": [0.0, 0.0], "emit": True, "dock": -1})
    table = action_table(1)
    accept_run(np.frombuffer(data, np.uint8), np.array([0, len(data)], np.int64),
               np.zeros(1, np.int64), 0, np.ones(1, np.uint8), 0, 1, 1 << 16, table[0].copy(),
               table, np.empty(1, np.int64))
