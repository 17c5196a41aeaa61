"""The message schemas of ``protocol/SPEC.md``, one :class:`MessageSpec` per message kind.

Field order here is the canonical map-key order on the wire (what ``rmp_serde::to_vec_named``
writes for a struct declared in that order). Keep this file and SPEC.md in step: the test vectors
are generated from these tables and checked against the spec's examples.
"""

from __future__ import annotations

import itertools
import struct
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from shoal.errors import ProtocolError
from shoal.protocol import checks as c
from shoal.protocol.sense_keys import SENSORS as BUILTIN_SENSORS

VERSION = 1
"""The protocol major version every message carries as ``v``."""

MAX_ID = 2**31 - 1
MAX_TICK = 2**63 - 1
MAX_BEAMS = 1024
MAX_EMITTERS = 4096
MAX_TX_DATA = 4096
MODES = ("lockstep", "realtime")
MEDIA = ("acoustic", "optical")
CTL_COMMANDS = ("status", "start", "pause", "resume", "step", "stop", "set")

KiB = 1024
MiB = 1024 * KiB


@dataclass(frozen=True)
class Field:
    """One map entry: its key, its checker, whether it must be present, what it means."""

    name: str
    check: c.Check
    required: bool
    doc: str = ""
    path: str = ""


@dataclass(frozen=True)
class MessageSpec:
    """A message kind: its key (relative to ``shoal/<sim>/``), size limit and fields in order."""

    kind: str
    key: str
    max_size: int
    fields: tuple[Field, ...]
    post: Callable[[dict[str, Any], str], None] | None = None

    def __post_init__(self) -> None:
        paths = tuple(replace(f, path=f"{self.kind}.{f.name}") for f in self.fields)
        object.__setattr__(self, "fields", paths)


def _f(name: str, check: c.Check, doc: str = "") -> Field:
    return Field(name, check, True, doc)


def _o(name: str, check: c.Check, doc: str = "") -> Field:
    return Field(name, check, False, doc)


_id = c.integer(0, MAX_ID)
_tick = c.integer(0, MAX_TICK)
_num = c.number()
_mode = c.string(16, MODES)
_medium = c.string(16, MEDIA)
_kind_name = c.string(64)

# --- sense: the per-agent reading (docs/sensors.md) ------------------------------------------
_opt_num = c.optional_number()
_vec3_or_nil = c.vector(3, allow_nil=True)
SENSE_WIRE_TYPES: dict[str, c.Check] = {
    "float|nil": _opt_num,
    "[float; 3]|nil": _vec3_or_nil,
    "bool|nil": c.optional_boolean(),
    "[float] (≤ 1024)": c.numbers(MAX_BEAMS),
    "[int] (≤ 4096)": c.integers(0, MAX_ID, MAX_EMITTERS),
    "[[float; 3]]": c.array_of(c.vector(3), MAX_EMITTERS),
    "[float]": c.numbers(MAX_EMITTERS),
}
"""The value types of ``sense.sensors`` (SPEC §4.3); every sensor's keys use these."""
SENSOR_FIELDS: dict[str, c.Check] = {
    key: SENSE_WIRE_TYPES[wire] for _, keys in BUILTIN_SENSORS for key, wire in keys}
"""The built-in sensors' keys in writing order, each with its check (from ``sense_keys``)."""
_SENSOR_CHECKS = {name: (check, f"sense.sensors.{name}") for name, check in SENSOR_FIELDS.items()}
_unknown_sensor = c.any_value(MAX_BEAMS)


_SCALAR_SENSORS = frozenset(k for k, v in SENSOR_FIELDS.items() if v is _opt_num)
_VECTOR_SENSORS = frozenset(k for k, v in SENSOR_FIELDS.items() if v is _vec3_or_nil)


def _check_sensors(value: Any, path: str) -> dict[str, Any]:
    """The ``sensors`` map: known keys checked (valid values pass without a call), others kept."""
    if type(value) is not dict:
        raise c.fail(path, "a map of sensor readings", value)
    changed: dict[str, Any] | None = None
    for key, item in value.items():
        kind = type(item)
        if kind is float and key in _SCALAR_SENSORS:
            if item - item == 0.0:
                continue
        elif kind is list and key in _VECTOR_SENSORS and len(item) == 3:
            x, y, z = item
            if type(x) is float and type(y) is float and type(z) is float:
                total = x + y + z
                if total - total == 0.0:
                    continue
        known = _SENSOR_CHECKS.get(key)
        if known is not None:
            out = known[0](item, known[1])
        elif type(key) is not str:
            raise ProtocolError(f"{path}: sensor names must be strings")
        else:
            out = _unknown_sensor(item, f"{path}.{key}")
        if out is not item:
            changed = changed if changed is not None else {}
            changed[key] = out
    if changed:
        value = {**value, **changed}
    n = len(value.get("signal_id", ()))
    for key in ("signal_dir", "signal_strength"):
        if key in value and len(value[key]) != n:
            raise ProtocolError(f"{path}.{key}: {len(value[key])} entries but signal_id has {n}")
    return value


# --- post checks: cross-field rules ------------------------------------------------------------
def _post_join_reply(msg: dict[str, Any], kind: str) -> None:
    if msg["ok"]:
        for name in ("id", "kind", "sim", "pos", "heading", "dt", "tick", "mode", "sensors"):
            if name not in msg:
                raise ProtocolError(f"{kind}.{name}: required when ok is true")
    elif "error" not in msg:
        raise ProtocolError(f"{kind}.error: required when ok is false")


def _need_bin(msg: dict[str, Any], kind: str, name: str, nbytes: int, what: str) -> None:
    if name in msg and len(msg[name]) != nbytes:
        raise ProtocolError(f"{kind}.{name}: {len(msg[name])} bytes, expected {nbytes} ({what})")


def _multiple(msg: dict[str, Any], kind: str, name: str, unit: int, what: str) -> None:
    if name in msg and len(msg[name]) % unit:
        raise ProtocolError(f"{kind}.{name}: {len(msg[name])} bytes is not a multiple of {unit} "
                            f"({what})")


def _post_state(msg: dict[str, Any], kind: str) -> None:
    n = msg["n"]
    _need_bin(msg, kind, "kind", 2 * n, "int16 per agent")
    for name in ("pos", "vel"):
        _need_bin(msg, kind, name, 24 * n, "3 float64 per agent")
    for name in ("heading", "battery"):
        _need_bin(msg, kind, name, 8 * n, "float64 per agent")
    for name in ("alive", "emitting"):
        _need_bin(msg, kind, name, n, "uint8 per agent")
    _multiple(msg, kind, "droplets", 24, "x, y, z float64 per droplet")
    _multiple(msg, kind, "slick", 24, "x, y, thickness float64 per slick node")
    if "slick_radius" in msg and len(msg["slick_radius"]) * 3 != len(msg.get("slick", b"")):
        raise ProtocolError(f"{kind}.slick_radius: {len(msg['slick_radius'])} bytes for "
                            f"{len(msg.get('slick', b'')) // 24} slick nodes (float64 per node)")


def _post_terrain(msg: dict[str, Any], kind: str) -> None:
    _need_bin(msg, kind, "heights", 8 * msg["nx"] * msg["ny"], "ny*nx float64")
    for name in ("spacing",):
        if any(s <= 0 for s in msg[name]):
            raise ProtocolError(f"{kind}.{name}: spacings must be positive")


def _post_links(msg: dict[str, Any], kind: str) -> None:
    n = len(msg["delivered"])
    _need_bin(msg, kind, "src", 4 * n, "int32 per link, as many as delivered")
    _need_bin(msg, kind, "dst", 4 * n, "int32 per link, as many as delivered")
    _need_bin(msg, kind, "snr_db", 8 * n, "float64 per link, as many as delivered")


def _post_senses(msg: dict[str, Any], kind: str) -> None:
    _multiple(msg, kind, "ids", 4, "int32 per sense")
    _need_bin(msg, kind, "ends", len(msg["ids"]), "int32 per sense, as many as ids")
    ends = struct.unpack(f"<{len(msg['ends']) // 4}i", msg["ends"])
    size = len(msg["data"])
    if ends and (ends[0] < 0 or any(b < a for a, b in itertools.pairwise(ends))
                 or ends[-1] != size):
        raise ProtocolError(f"{kind}.ends: expected non-decreasing offsets ending at the "
                            f"{size} bytes of data")
    if not ends and size:
        raise ProtocolError(f"{kind}.data: {size} bytes for no sense")


def _post_ctl_request(msg: dict[str, Any], kind: str) -> None:
    if msg["cmd"] == "set":
        for name in ("param", "value"):
            if name not in msg:
                raise ProtocolError(f"{kind}.{name}: required for cmd 'set'")


def _post_events(msg: dict[str, Any], kind: str) -> None:
    for i, event in enumerate(msg["events"]):
        if type(event.get("type")) is not str:
            raise ProtocolError(f"{kind}.events[{i}].type: required string")
        if "id" in event and (type(event["id"]) is not int or event["id"] < 0):
            raise ProtocolError(f"{kind}.events[{i}].id: expected a non-negative integer")


_v = _f("v", c.integer(0, 2**31), "protocol major version, 1")
_params = c.map_of(c.scalar_value(256), 64)

SPECS: dict[str, MessageSpec] = {
    s.kind: s
    for s in (
        MessageSpec("join_request", "world/join", 1 * KiB, (
            _v,
            _f("kind", _kind_name, "agent kind asked for, a [kinds.<name>] of the scenario"),
            _o("id", _id, "a specific slot; absent: the first free slot of that kind"),
            _o("lang", c.string(32), "implementation language, informative"),
            _o("bundle", c.string(64), "the host's name: senses bundled on senses/<bundle>"),
        )),
        MessageSpec("join_reply", "world/join", 64 * KiB, (
            _v,
            _f("ok", c.boolean()),
            _o("id", _id),
            _o("kind", _kind_name),
            _o("sim", c.string(128)),
            _o("pos", c.vector(3), "initial position, m"),
            _o("heading", _num, "initial yaw, rad CCW from east"),
            _o("dt", _num, "cycle length, simulated s"),
            _o("tick", _tick, "the world's current tick"),
            _o("mode", _mode),
            _o("sensors", c.array_of(c.string(64), 64), "the kind's sensor suite"),
            _o("params", _params, "the agent group's behaviour parameters"),
            _o("kind_params", c.map_of(c.any_value(64), 64), "the kind's physical parameters"),
            _o("error", c.string(1024), "why the join was refused"),
            _o("bundle", c.string(64), "the bundle granted: senses come on senses/<bundle>"),
        ), _post_join_reply),
        MessageSpec("sense", "sense/<id>", 256 * KiB, (
            _v, _f("id", _id), _f("tick", _tick), _f("time", _num, "simulated s"),
            _f("sensors", _check_sensors, "readings, layout in docs/sensors.md"),
        )),
        MessageSpec("act", "act/<id>", 1 * KiB, (
            _v, _f("id", _id), _f("tick", _tick, "the sense tick this answers"),
            _o("thrust", c.vector(3), "fraction of thrust_max along body x, y, z, [-1, 1]"),
            _o("fins", c.vector(2), "yaw, pitch deflection, [-1, 1]"),
            _o("emit", c.boolean(), "signal emitter on"),
            _o("dock", c.integer(-1, MAX_ID), "agent id to dock with, -1 none"),
            _o("sonar_ping", c.boolean(), "ping the sonar this tick; the echo is in the next "
               "sense (present at all: the agent commands its sonar)"),
            _o("sonar_steer", c.vector(2), "yaw, pitch offset of the sonar fan, [-1, 1] of "
               "the kind's sonar_steer_max"),
            _o("skim", c.boolean(), "run the kind's skimmer this tick"),
            _o("disperse", c.boolean(), "spray the kind's dispersant this tick"),
        )),
        MessageSpec("clock", "world/clock", 1 * KiB, (
            _v, _f("tick", _tick), _f("time", _num), _f("dt", _num), _f("mode", _mode),
            _f("running", c.boolean()),
        )),
        MessageSpec("state", "world/state", 256 * MiB, (
            _v, _f("tick", _tick), _f("time", _num), _f("n", c.integer(0, MAX_ID)),
            _f("kinds", c.array_of(_kind_name, 1024)),
            _f("kind", c.binary(256 * MiB)), _f("pos", c.binary(256 * MiB)),
            _f("vel", c.binary(256 * MiB)), _f("heading", c.binary(256 * MiB)),
            _f("battery", c.binary(256 * MiB)), _f("alive", c.binary(256 * MiB)),
            _f("emitting", c.binary(256 * MiB)),
            _o("droplets", c.binary(256 * MiB)), _o("slick", c.binary(256 * MiB)),
            _o("slick_radius", c.binary(256 * MiB)), _o("oil_surfaced", _num),
            _o("oil_recovered", _num), _o("oil_dispersed", _num),
        ), _post_state),
        MessageSpec("events", "world/events", 4 * MiB, (
            _v, _f("tick", _tick), _f("time", _num),
            _f("events", c.array_of(c.map_of(c.any_value(1024), 64), 100_000)),
        ), _post_events),
        MessageSpec("terrain", "world/terrain", 512 * MiB, (
            _v, _f("nx", c.integer(2, 1 << 16)), _f("ny", c.integer(2, 1 << 16)),
            _f("origin", c.vector(2)), _f("spacing", c.vector(2)),
            _f("heights", c.binary(512 * MiB)),
        ), _post_terrain),
        MessageSpec("ctl_request", "world/ctl", 1 * KiB, (
            _v, _f("cmd", c.string(16, CTL_COMMANDS)), _o("n", c.integer(1, 1 << 40)),
            _o("param", c.string(128)), _o("value", c.scalar_value(256)),
        ), _post_ctl_request),
        MessageSpec("ctl_reply", "world/ctl", 1 * MiB, (
            _v, _f("ok", c.boolean()), _o("status", c.map_of(c.any_value(4096), 256)),
            _o("error", c.string(1024)),
        )),
        MessageSpec("error", "error/<id>", 8 * KiB, (
            _v, _f("id", _id), _f("tick", _tick), _f("key", c.string(512)),
            _f("reason", c.string(1024)),
        )),
        MessageSpec("tx", "tx/<id>", 8 * KiB, (
            _v, _f("id", _id), _f("frame", c.integer(0, MAX_TICK)), _f("medium", _medium),
            _f("dst", c.integer(-1, MAX_ID)), _f("data", c.binary(MAX_TX_DATA)),
            _o("tick", _tick, "the sense tick it was sent in"),
        )),
        MessageSpec("rx", "rx/<id>", 8 * KiB, (
            _v, _f("id", _id), _f("src", _id), _f("frame", c.integer(0, MAX_TICK)),
            _f("medium", _medium), _f("data", c.binary(MAX_TX_DATA)),
            _f("time_sent", _num), _f("time", _num), _f("snr_db", _num), _f("level_db", _num),
            _f("corrupted", c.boolean()),
        )),
        MessageSpec("eval", "eval/<id>", 8 * KiB, (
            _v, _f("id", _id), _f("tick", _tick), _f("params", _params),
        )),
        MessageSpec("metrics", "metrics", 256 * KiB, (
            _v, _f("tick", _tick), _f("time", _num),
            _f("values", c.map_of(c.optional_number(), 4096, 128)),
        )),
        MessageSpec("links", "router/links", 64 * MiB, (
            _v, _f("tick", _tick), _f("time", _num),
            _f("src", c.binary(64 * MiB)), _f("dst", c.binary(64 * MiB)),
            _f("snr_db", c.binary(64 * MiB)), _f("delivered", c.binary(64 * MiB)),
        ), _post_links),
        MessageSpec("senses", "senses/<bundle>", 16 * MiB, (
            _v, _f("tick", _tick, "the tick of every sense in it"),
            _f("ids", c.binary(16 * MiB), "int32 agent id per sense"),
            _f("ends", c.binary(16 * MiB), "int32 end offset in data per sense"),
            _f("data", c.binary(16 * MiB), "the sense messages back to back"),
        ), _post_senses),
    )
}
"""Every message kind by name."""

KINDS: tuple[str, ...] = tuple(SPECS)
