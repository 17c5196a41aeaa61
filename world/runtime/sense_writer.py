"""``sense/<id>`` messages packed straight from one tick's reading arrays (the world's writer).

Two encoders of the sense message remain, on purpose: this packed one, which the world uses
every tick, and the protocol's generic codec, ``protocol.encode("sense", msg)``, which validates
any message. The packed one exists because building one dict per agent and packing it took a
noticeable share of a tick (bench/README.md); it writes no layout of its own: which keys each
kind's message holds, and in which order, is :func:`shoal.world.sensors.readings.kind_layout`,
read from the sensor registry (the same layout as ``SensorReadings.for_agent``), and the bytes
are what the generic codec writes (msgpack as ``msgpack.packb`` writes it: floats as float64,
the smallest encoding of each int and of each map, array and string header, a dropped reading
as nil). tests/test_sensors_wire.py checks them byte for byte against
``protocol.encode("sense", {..., "sensors": readings.for_agent(id)})`` on random worlds of every
sensor, with dropouts, several emitters, several kinds and a sensor from outside the package.

Readings of a type the pass does not write (anything but float64 and bool arrays) go through
the generic codec, so the result is always its bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import msgpack
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from shoal.protocol.schema import VERSION
from shoal.world.sensors.readings import SensorReadings, kind_layout

_FLOAT, _FLOATS, _BOOL = 0, 1, 2
_SIGNAL_KEYS = tuple(msgpack.packb(k) for k in ("signal_id", "signal_dir", "signal_strength"))
SIGNAL_KEY_BYTES = sum(len(k) for k in _SIGNAL_KEYS)  # 10 + 11 + 16
_TICK, _TIME, _SENSORS = (msgpack.packb(k) for k in ("tick", "time", "sensors"))
_packb = msgpack.packb


@lru_cache(maxsize=4)
def _head(version: int) -> np.ndarray:
    """``"v": version, "id"`` as msgpack (what follows the map header of every message)."""
    head = np.frombuffer(msgpack.packb("v") + msgpack.packb(version) + msgpack.packb("id"),
                         dtype=np.uint8)
    return head


def sense_messages(readings: SensorReadings, ids: Sequence[int], tick: int, time: float,
                   version: int = VERSION) -> list[bytes]:
    """The packed ``sense`` message of every agent in ``ids`` (in that order)."""
    buffer, bounds = packed_senses(readings, ids, tick, time, version)
    data = buffer.tobytes()
    edges = bounds.tolist()
    return [data[edges[k]:edges[k + 1]] for k in range(len(edges) - 1)]


def packed_senses(readings: SensorReadings, ids: Sequence[int], tick: int, time: float,
                  version: int = VERSION) -> tuple[np.ndarray, np.ndarray]:
    """Every message of :func:`sense_messages` back to back in one ``uint8`` buffer.

    Message ``k`` is ``buffer[bounds[k]:bounds[k + 1]]`` (``bounds`` int64, one longer than
    ``ids``): the form the native message loop puts from in one call
    (:mod:`shoal.world.runtime.native`), with no ``bytes`` object per message.
    """
    agent_ids = np.asarray(ids, dtype=np.int64).reshape(-1)  # one conversion, not one per id
    if not agent_ids.size:
        return no_senses()
    plan = _plan(readings)
    if plan is None or tick < 0 or agent_ids.min() < 0 or not 0 <= version < 128:
        return joined(_fallback(readings, agent_ids.tolist(), tick, time, version))
    keys, signal_at, programs, starts, float_keys, bool_keys, signal_of_kind, fixed = plan
    n = readings.num_agents
    if agent_ids.max() >= n:
        raise ValueError(f"sense messages: agent id {int(agent_ids.max())} is not one of the "
                         f"{n} agents of these readings")
    fields = readings.fields
    floats = [fields[k].reshape(n, -1) for k in float_keys]
    bools = [fields[k].reshape(n, 1) for k in bool_keys]
    float_matrix = (np.ascontiguousarray(np.concatenate(floats, axis=1), dtype=np.float64)
                    if floats else np.zeros((n, 1)))
    bool_matrix = (np.ascontiguousarray(np.concatenate(bools, axis=1), dtype=np.uint8)
                   if bools else np.zeros((n, 1), np.uint8))
    receiver = readings.signal.get("signal_receiver")
    if receiver is not None and receiver.size:
        offsets = np.searchsorted(receiver, np.arange(n + 1)).astype(np.int64)
        sid = np.ascontiguousarray(readings.signal["signal_emitter"], dtype=np.int64)
        sdir = np.ascontiguousarray(readings.signal["signal_dir"], dtype=np.float64)
        sstr = np.ascontiguousarray(readings.signal["signal_strength"], dtype=np.float64)
    else:
        offsets = np.zeros(n + 1, np.int64)
        sid, sdir, sstr = np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0)
    head = _head(version)
    middle = np.frombuffer(b"".join((_TICK, _packb(int(tick)), _TIME, _packb(float(time)),
                                     _SENSORS)), dtype=np.uint8)
    kinds = np.ascontiguousarray(readings.agent_kind, dtype=np.int64)
    # the most any message can take: envelope, map header, every key and value at its widest,
    # the signal's keys and headers; then 46 bytes per detection (id, direction, strength)
    per_agent = 1 + head.size + 9 + middle.size + fixed + SIGNAL_KEY_BYTES + 15
    capacity = agent_ids.size * per_agent + 46 * int(sid.size)
    buffer = np.empty(capacity, np.uint8)
    bounds = np.empty(agent_ids.size + 1, np.int64)
    # one lane: in the two lanes of shoal.world.lanes each message needs a room of its own and
    # a copy back to back after, and touching those fresh pages cost more than the lane saved
    end = _write(agent_ids, kinds, head, middle, keys, signal_at, programs, starts,
                 signal_of_kind, float_matrix, float_matrix.view(np.uint64), bool_matrix,
                 offsets, sid, sdir.view(np.uint64), sstr.view(np.uint64), buffer, bounds)
    if end > capacity:  # pragma: no cover - the bound above is exact
        raise RuntimeError("sense messages overran their buffer")
    bounds[agent_ids.size] = end
    return buffer[:end], bounds


def no_senses() -> tuple[np.ndarray, np.ndarray]:
    """:func:`packed_senses` of no agent."""
    return np.zeros(0, np.uint8), np.zeros(1, np.int64)


def joined(messages: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """``messages`` as :func:`packed_senses` returns them."""
    bounds = np.zeros(len(messages) + 1, np.int64)
    np.cumsum([len(m) for m in messages], out=bounds[1:])
    return np.frombuffer(b"".join(messages), np.uint8), bounds


def _fallback(readings: SensorReadings, ids: list[int], tick: int, time: float,
              version: int) -> list[bytes]:
    from shoal.protocol import encode

    if version != VERSION:
        raise ValueError(f"sense messages: protocol version {version} is not spoken here")
    return [encode("sense", {"v": version, "id": i, "tick": tick, "time": float(time),
                             "sensors": r})
            for i, r in zip(ids, readings.encode_all(ids), strict=True)]


def _plan(readings: SensorReadings) -> tuple[Any, ...] | None:
    """Key bytes, per-kind programs and column order for ``readings`` (None: use the dicts)."""
    shapes = tuple((key, values.dtype.str, values.shape[1:])
                   for key, values in readings.fields.items())
    return _plan_for(readings.layout, readings.kind_suites, readings.computed, shapes)


@lru_cache(maxsize=64)
def _plan_for(sensors: tuple[tuple[str, tuple[str, ...]], ...],
              suites: tuple[frozenset[str], ...], computed: frozenset[str],
              shapes: tuple[tuple[str, str, tuple[int, ...]], ...]) -> tuple[Any, ...] | None:
    """:func:`_plan` for one layout (the same every tick of a run, so it is made once)."""
    field_shapes = {key: (np.dtype(dtype), shape) for key, dtype, shape in shapes}
    layout = kind_layout(sensors, suites, computed, tuple(field_shapes))
    columns: list[str] = []
    for names, _ in layout:
        for key in names:
            if key not in columns:
                columns.append(key)
    float_start: dict[str, int] = {}
    bool_col: dict[str, int] = {}
    width_of: dict[str, int] = {}
    nf = nb = 0
    for key in columns:
        dtype, shape = field_shapes[key]
        if dtype == np.bool_ and not shape:
            bool_col[key] = nb
            nb += 1
        elif dtype == np.float64 and len(shape) <= 1:
            float_start[key] = nf
            width_of[key] = shape[0] if shape else 0
            nf += max(width_of[key], 1)
        else:
            return None
    key_bytes = bytearray()
    program: list[list[int]] = []
    starts = [0]
    signal_of_kind = []
    for names, with_signal in layout:
        for key in names:
            encoded = msgpack.packb(key)
            if key in bool_col:
                kind, col, width = _BOOL, bool_col[key], 1
            elif width_of[key] == 0:
                kind, col, width = _FLOAT, float_start[key], 1
            else:
                kind, col, width = _FLOATS, float_start[key], width_of[key]
            program.append([len(key_bytes), len(encoded), kind, col, width])
            key_bytes += encoded
        starts.append(len(program))
        signal_of_kind.append(1 if with_signal else 0)
    signal_at = len(key_bytes)
    for encoded in _SIGNAL_KEYS:
        key_bytes += encoded
    programs = np.array(program, dtype=np.int64).reshape(-1, 5)
    starts_array = np.array(starts, np.int64)
    keys = np.frombuffer(bytes(key_bytes), dtype=np.uint8).copy()
    for array in (keys, programs, starts_array):
        array.setflags(write=False)
    fixed = int(np.max(_fixed_bound(programs, starts_array)))
    floats = tuple(k for k in columns if k in float_start)
    bools = tuple(k for k in columns if k in bool_col)
    return (keys, signal_at, programs, starts_array, floats, bools,
            np.array(signal_of_kind, np.int64), fixed)


def _fixed_bound(programs: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per kind, an upper bound of the bytes of its sensors map without the signal lists."""
    out = np.full(max(starts.size - 1, 1), 5, np.int64)  # the map header
    for k in range(starts.size - 1):
        rows = programs[starts[k]:starts[k + 1]]
        out[k] += int(np.sum(rows[:, 1] + 5 + 9 * rows[:, 4]))  # key, list header, floats
    return out


@numba.njit(cache=True, nogil=True)
def _uint(buffer, at, value):
    """A non-negative int as msgpack-python packs it; returns the next position."""
    if value < 128:
        buffer[at] = value
        return at + 1
    if value < 256:
        buffer[at] = 0xCC
        buffer[at + 1] = value
        return at + 2
    if value < 65536:
        buffer[at] = 0xCD
        buffer[at + 1] = value >> 8
        buffer[at + 2] = value & 0xFF
        return at + 3
    if value < 4294967296:
        buffer[at] = 0xCE
        for b in range(4):
            buffer[at + 1 + b] = (value >> (24 - 8 * b)) & 0xFF
        return at + 5
    buffer[at] = 0xCF
    for b in range(8):
        buffer[at + 1 + b] = (value >> (56 - 8 * b)) & 0xFF
    return at + 9


@numba.njit(cache=True, nogil=True)
def _header(buffer, at, count, small, mid, large):
    """A map or array header for ``count`` items (fix, 16- or 32-bit form)."""
    if count < 16:
        buffer[at] = small | count
        return at + 1
    if count < 65536:
        buffer[at] = mid
        buffer[at + 1] = count >> 8
        buffer[at + 2] = count & 0xFF
        return at + 3
    buffer[at] = large
    for b in range(4):
        buffer[at + 1 + b] = (count >> (24 - 8 * b)) & 0xFF
    return at + 5


def _word_pointer(context, builder, signature, args):
    """An ``i64*`` to ``array[index]`` of a uint8 array (unaligned)."""
    array = context.make_array(signature.args[0])(context, builder, args[0])
    ptr = cgutils.get_item_pointer(context, builder, signature.args[0], array, [args[1]])
    return builder.bitcast(ptr, ir.IntType(64).as_pointer())


@intrinsic
def _store_word(typingctx, buffer, at, word, big_endian):
    """``buffer[at:at + 8]`` = the uint64 ``word`` (big-endian if asked): one unaligned store."""
    if not (isinstance(buffer, types.Array) and buffer.dtype == types.uint8
            and isinstance(big_endian, types.BooleanLiteral)):
        return None
    swap = big_endian.literal_value

    def codegen(context, builder, signature, args):
        value = context.cast(builder, args[2], signature.args[2], types.uint64)
        builder.store(builder.bswap(value) if swap else value,
                      _word_pointer(context, builder, signature, args), align=1)
        return context.get_dummy_value()

    return types.void(buffer, at, word, big_endian), codegen


@intrinsic
def _load_word(typingctx, source, at):
    """``source[at:at + 8]`` as one uint64, in memory order: one unaligned load."""
    if not (isinstance(source, types.Array) and source.dtype == types.uint8):
        return None

    def codegen(context, builder, signature, args):
        return builder.load(_word_pointer(context, builder, signature, args), align=1)

    return types.uint64(source, at), codegen


@numba.njit(cache=True, nogil=True)
def _float(buffer, at, word):
    """A float64 from its bits ``word`` (0xcb and its eight big-endian bytes)."""
    buffer[at] = 0xCB
    _store_word(buffer, at + 1, word, True)
    return at + 9


@numba.njit(cache=True, nogil=True)
def _copy(buffer, at, source, start, count):
    """``source[start:start + count]`` to ``buffer[at:]``, eight bytes at a time."""
    k = 0
    while k + 8 <= count:
        _store_word(buffer, at + k, _load_word(source, start + k), False)
        k += 8
    while k < count:
        buffer[at + k] = source[start + k]
        k += 1
    return at + count


@numba.njit(cache=True, nogil=True)
def _write(ids, kinds, head, middle, keys, signal_at, programs, starts, signal_of_kind,
           floats, words, bools, offsets, sid, sdir, sstr, buffer, bounds):
    """Every agent's message into ``buffer``; message k starts at ``bounds[k]``; returns the end.

    ``words`` is ``floats`` seen as ``uint64`` (as are ``sdir`` and ``sstr``): the bits are
    written from those views, read once per call instead of once per float.
    """
    at = 0
    for k in range(ids.shape[0]):
        i = ids[k]
        kind = kinds[i]
        bounds[k] = at
        buffer[at] = 0x85
        at = _copy(buffer, at + 1, head, 0, head.shape[0])
        at = _uint(buffer, at, i)
        at = _copy(buffer, at, middle, 0, middle.shape[0])
        first, last = starts[kind], starts[kind + 1]
        lo, hi = offsets[i], offsets[i + 1]
        with_signal = signal_of_kind[kind] == 1
        count = last - first + (3 if with_signal else 0)
        at = _header(buffer, at, count, 0x80, 0xDE, 0xDF)
        for p in range(first, last):
            at = _copy(buffer, at, keys, programs[p, 0], programs[p, 1])
            form, col, width = programs[p, 2], programs[p, 3], programs[p, 4]
            if form == 2:
                buffer[at] = 0xC3 if bools[i, col] else 0xC2
                at += 1
                continue
            lost = False
            for c in range(col, col + width):
                if np.isnan(floats[i, c]):
                    lost = True
            if lost:
                buffer[at] = 0xC0
                at += 1
            elif form == 0:
                at = _float(buffer, at, words[i, col])
            else:
                at = _header(buffer, at, width, 0x90, 0xDC, 0xDD)
                for c in range(col, col + width):
                    at = _float(buffer, at, words[i, c])
        if with_signal:
            n = hi - lo
            at = _copy(buffer, at, keys, signal_at, 10)  # "signal_id" (a fixstr of 9)
            at = _header(buffer, at, n, 0x90, 0xDC, 0xDD)
            for m in range(lo, hi):
                at = _uint(buffer, at, sid[m])
            at = _copy(buffer, at, keys, signal_at + 10, 11)  # "signal_dir"
            at = _header(buffer, at, n, 0x90, 0xDC, 0xDD)
            for m in range(lo, hi):
                buffer[at] = 0x93
                at += 1
                for c in range(3):
                    at = _float(buffer, at, sdir[m, c])
            at = _copy(buffer, at, keys, signal_at + 21, 16)  # "signal_strength"
            at = _header(buffer, at, n, 0x90, 0xDC, 0xDD)
            for m in range(lo, hi):
                at = _float(buffer, at, sstr[m])
    return at


def warm_up() -> None:
    """Compile (or load from numba's cache) the writer's kernel on a two-agent reading."""
    suite = frozenset({"pressure", "flow", "collision", "signal"})
    sense_messages(SensorReadings(
        tick=0, time=0.0, agent_kind=np.zeros(2, np.int64), kind_suites=(suite,),
        computed=suite, fields={"pressure": np.ones(2), "flow": np.ones((2, 3)),
                                "collision": np.zeros(2, bool),
                                "collision_normal": np.zeros((2, 3))},
        signal={"signal_receiver": np.array([0]), "signal_emitter": np.array([1]),
                "signal_dir": np.ones((1, 3)), "signal_strength": np.ones(1),
                "signal_emitters": np.array([1])}), [0, 1], 1, 0.01)
