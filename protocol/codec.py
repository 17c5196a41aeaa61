"""Encode and decode shoal messages: MessagePack maps validated against :mod:`.schema`.

``encode(kind, msg)`` validates ``msg``, orders its keys as the spec does (so the bytes equal what
Rust's ``rmp_serde::to_vec_named`` writes for the same struct), fills ``v`` when absent and packs.
``decode(kind, data)`` checks the size limit, unpacks, checks the version and every known field,
drops unknown keys and returns a new dict in canonical key order. Both raise
:class:`~shoal.errors.ProtocolError` whose message names the field.

Hot paths have unvalidated fast variants for the world's own clock and state and the
analyzer's own metrics, and a direct
decoder for actions (``decode_act``), since the world handles one act per agent per cycle. The
world packs its sense messages from its reading arrays (``shoal.world.runtime.sense_writer``),
byte for byte what ``encode("sense", ...)`` writes.
"""

from __future__ import annotations

from collections.abc import Mapping
from math import isfinite as _isfinite
from typing import Any, NoReturn

import msgpack

from shoal.errors import ProtocolError
from shoal.protocol.checks import show, vector
from shoal.protocol.schema import SPECS, VERSION, MessageSpec

_packb = msgpack.packb
_unpackb = msgpack.unpackb


def _spec(kind: str) -> MessageSpec:
    try:
        return SPECS[kind]
    except KeyError:
        raise ProtocolError(f"unknown message kind {kind!r}; known: {', '.join(SPECS)}") from None


def to_bytes(data: Any) -> bytes:
    """``bytes`` from a payload: bytes, bytearray, memoryview or a zenoh ``ZBytes``."""
    if type(data) is bytes:
        return data
    if isinstance(data, (bytearray, memoryview)):
        return bytes(data)
    to = getattr(data, "to_bytes", None)
    if to is not None:
        return to()
    raise ProtocolError(f"payload must be bytes, got {type(data).__name__}")


def unpack(kind: str, data: Any, max_size: int) -> dict[str, Any]:
    """Unpack one payload to a map, enforcing the size limit; no field checks."""
    data = to_bytes(data)
    if len(data) > max_size:
        raise ProtocolError(f"{kind}: {len(data)} bytes exceed the limit of {max_size}")
    try:
        obj = _unpackb(data)
    except Exception as exc:  # msgpack raises several types; all mean "not one valid message"
        problem = f"{type(exc).__name__}: {exc}"
        raise ProtocolError(f"{kind}: not a MessagePack message ({problem})") from None
    if type(obj) is not dict:
        raise ProtocolError(f"{kind}: expected a map, got {type(obj).__name__}")
    return obj


def _check_version(kind: str, v: Any) -> None:
    if v != VERSION or type(v) is not int:
        if v is None:
            raise ProtocolError(f"{kind}.v: required (protocol major version {VERSION})")
        raise ProtocolError(f"{kind}.v: unsupported protocol version {show(v)} (this side speaks "
                            f"{VERSION})")


def validate(kind: str, msg: dict[str, Any]) -> dict[str, Any]:
    """Check a message map; return its known fields, canonical, in spec order."""
    spec = _spec(kind)
    _check_version(kind, msg.get("v"))
    out: dict[str, Any] = {}
    for field in spec.fields:
        name = field.name
        if name in msg:
            value = msg[name]
            if value is None and not field.required:
                continue  # nil for an optional field means absent (serde's Option::None)
            out[name] = field.check(value, field.path)
        elif field.required:
            raise ProtocolError(f"{field.path}: required")
    if spec.post is not None:
        spec.post(out, kind)
    return out


def encode(kind: str, msg: dict[str, Any]) -> bytes:
    """Validate ``msg`` as a ``kind`` message and pack it (``v`` is filled in when absent)."""
    if type(msg) is not dict:
        raise ProtocolError(f"{kind}: expected a dict, got {type(msg).__name__}")
    if "v" not in msg:
        msg = {"v": VERSION, **msg}
    data = _packb(validate(kind, msg), use_bin_type=True)
    limit = SPECS[kind].max_size
    if len(data) > limit:
        raise ProtocolError(f"{kind}: {len(data)} bytes exceed the limit of {limit}")
    return data


def decode(kind: str, data: Any) -> dict[str, Any]:
    """Unpack and validate a ``kind`` payload; unknown keys are dropped."""
    if kind == "act":
        return decode_act(data)
    spec = _spec(kind)
    return validate(kind, unpack(kind, data, spec.max_size))


# --- fast paths ---------------------------------------------------------------------------------
def encode_clock(tick: int, time: float, dt: float, mode: str, running: bool) -> bytes:
    """Pack a ``world/clock`` message with no validation.

    The bytes of ``encode("clock", ...)`` for the world's own values (an int tick, float
    seconds, a known mode, a bool).
    """
    return _packb({"v": VERSION, "tick": tick, "time": float(time), "dt": float(dt),
                   "mode": mode, "running": running is True}, use_bin_type=True)


def encode_state(msg: dict[str, Any]) -> bytes:
    """Pack a ``world/state`` message built by the world in spec key order, with no validation.

    The bytes of ``encode("state", msg)`` for such a map; see ``state_message``.
    """
    return _packb(msg, use_bin_type=True)


def encode_metrics(tick: int, time: float, values: Mapping[str, Any]) -> bytes:
    """Pack the analyzer's ``metrics`` message with no validation; non-finite values become nil.

    The bytes of ``encode("metrics", ...)`` for the analyzer's own values (numbers or None under
    its metric names): validating its few dozen values one call at a time was a third of the
    analyzer's work per tick.
    """
    clean = {k: (float(v) if v is not None and _isfinite(v) else None) for k, v in values.items()}
    return _packb({"v": VERSION, "tick": int(tick), "time": float(time), "values": clean},
                  use_bin_type=True)


_SENSE_MAX = SPECS["sense"].max_size


def decode_sense(data: Any, agent_id: int | None = None, *, check: bool = True) -> dict[str, Any]:
    """Decode a ``sense/<id>`` payload; with ``agent_id``, its ``id`` must match.

    ``check=False`` skips the per-sensor checks (only the size, the map and ``v``/``id``/``tick``
    are checked): for SDKs hosting many agents that trust their world.
    """
    if check:
        msg = validate("sense", unpack("sense", data, _SENSE_MAX))
    else:
        msg = unpack("sense", data, _SENSE_MAX)
        _check_version("sense", msg.get("v"))
        if type(msg.get("id")) is not int or type(msg.get("tick")) is not int:
            raise ProtocolError("sense: id and tick must be integers")
        if type(msg.get("sensors")) is not dict:
            raise ProtocolError("sense.sensors: expected a map")
    if agent_id is not None and msg["id"] != agent_id:
        raise ProtocolError(f"sense.id: {msg['id']} does not match the key's id {agent_id}")
    return msg


_ACT_MAX = SPECS["act"].max_size


_vector3 = vector(3)
_vector2 = vector(2)


def decode_act(data: Any, agent_id: int | None = None) -> dict[str, Any]:
    """Decode an ``act/<id>`` payload; with ``agent_id``, its ``id`` must match the key's id.

    Equivalent to ``decode("act", data)`` plus the id check, written out for speed.
    """
    obj = unpack("act", data, _ACT_MAX)
    v = obj.get("v")
    if v != VERSION or type(v) is not int:
        _check_version("act", v)
    ident = obj.get("id")
    if type(ident) is not int or ident < 0 or ident > 2**31 - 1:
        if ident is None:
            raise ProtocolError("act.id: required")
        raise ProtocolError(f"act.id: expected an agent id (integer >= 0), got {show(ident)}")
    if agent_id is not None and ident != agent_id:
        raise ProtocolError(f"act.id: {ident} does not match the key's id {agent_id}")
    tick = obj.get("tick")
    if type(tick) is not int or tick < 0:
        if tick is None:
            raise ProtocolError("act.tick: required")
        raise ProtocolError(f"act.tick: expected a tick (integer >= 0), got {show(tick)}")
    out: dict[str, Any] = {"v": VERSION, "id": ident, "tick": tick}
    thrust = obj.get("thrust")
    if thrust is not None:
        if (type(thrust) is list and len(thrust) == 3 and type(thrust[0]) is float
                and type(thrust[1]) is float and type(thrust[2]) is float
                and _finite3(thrust)):
            out["thrust"] = thrust
        else:
            out["thrust"] = _vector3(thrust, "act.thrust")
    fins = obj.get("fins")
    if fins is not None:
        if (type(fins) is list and len(fins) == 2 and type(fins[0]) is float
                and type(fins[1]) is float and _finite2(fins)):
            out["fins"] = fins
        else:
            out["fins"] = _vector2(fins, "act.fins")
    emit = obj.get("emit")
    if emit is not None:
        out["emit"] = emit if emit is True or emit is False else _not_boolean(emit, "act.emit")
    dock = obj.get("dock")
    if dock is not None:
        if type(dock) is not int or dock < -1 or dock > 2**31 - 1:
            raise ProtocolError(f"act.dock: expected an agent id or -1, got {show(dock)}")
        out["dock"] = dock
    if "sonar_ping" in obj or "sonar_steer" in obj:
        _decode_sonar(obj, out)
    for name in ("skim", "disperse"):  # the oil-response switches (SPEC §4.4)
        switch = obj.get(name)
        if switch is not None:
            if switch is not True and switch is not False:
                raise ProtocolError(f"act.{name}: expected a boolean, got "
                                    f"{type(switch).__name__} {switch!r}"[:120])
            out[name] = switch
    return out


def _not_boolean(value: Any, path: str) -> NoReturn:
    """The error of an act flag that is not a boolean (the check stays inline: the hot path)."""
    raise ProtocolError(f"{path}: expected a boolean, got {type(value).__name__} {show(value)}")


def _decode_sonar(obj: dict[str, Any], out: dict[str, Any]) -> None:
    """The sonar's act fields (rare next to thrust: kept off the common path)."""
    ping = obj.get("sonar_ping")
    if ping is not None:
        out["sonar_ping"] = (ping if ping is True or ping is False
                             else _not_boolean(ping, "act.sonar_ping"))
    steer = obj.get("sonar_steer")
    if steer is not None:
        out["sonar_steer"] = _vector2(steer, "act.sonar_steer")


def _finite3(x: list[float]) -> bool:
    s = x[0] + x[1] + x[2]
    return s - s == 0.0 and x[0] - x[0] == 0.0 and x[1] - x[1] == 0.0


def _finite2(x: list[float]) -> bool:
    s = x[0] + x[1]
    return s - s == 0.0 and x[0] - x[0] == 0.0


_STATE_FLOATS = (("pos", 3), ("vel", 3), ("heading", 1), ("battery", 1))


def check_state(msg: dict[str, Any], n_agents: int) -> None:
    """A decoded ``state`` that a reader knowing the scenario may believe (ProtocolError if not).

    The schema checks the layout (byte counts match ``n``); this checks what only a reader with
    the scenario knows, and what a ``bin`` hides from the schema: ``n`` is the scenario's agent
    count, every float is finite (SPEC §1), kind indexes name an entry of ``kinds``.
    """
    import numpy as np

    if msg["n"] != n_agents:
        raise ProtocolError(f"state.n: {msg['n']} agents, the scenario has {n_agents}")
    for name, _ in _STATE_FLOATS:
        values = np.frombuffer(msg[name], "<f8")
        if not np.isfinite(values).all():
            raise ProtocolError(f"state.{name}: expected finite numbers, got "
                                f"{int(np.count_nonzero(~np.isfinite(values)))} that are not")
    for name in ("droplets", "slick", "slick_radius"):
        if name in msg and not np.isfinite(np.frombuffer(msg[name], "<f8")).all():
            raise ProtocolError(f"state.{name}: expected finite numbers")
    kind = np.frombuffer(msg["kind"], "<i2")
    if kind.size and (kind.min() < 0 or kind.max() >= len(msg["kinds"])):
        raise ProtocolError(f"state.kind: indexes must name one of {len(msg['kinds'])} kinds")
