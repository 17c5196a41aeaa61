"""The cases behind ``protocol/vectors/*.json``: valid messages and must-fail payloads.

Valid cases are messages in canonical field order; the generator encodes them. Must-fail cases
are raw payloads (bytes, or a map packed without validation) with the substring the decoder's
reason must contain. Add a case here, then run ``python -m shoal.protocol.vectors_gen``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import msgpack


@dataclass(frozen=True)
class Valid:
    """A message that must decode to itself and re-encode byte for byte."""

    name: str
    kind: str
    message: dict[str, Any]
    wire: dict[str, Any] | None = None  # a different map on the wire (extra / reordered keys)


@dataclass(frozen=True)
class MustFail:
    """A payload every decoder must reject with a reason containing ``reason``."""

    name: str
    kind: str
    payload: bytes
    reason: str


def _pack(obj: Any) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def _f64(*values: float) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def _i16(*values: int) -> bytes:
    return struct.pack(f"<{len(values)}h", *values)


def _i32(*values: int) -> bytes:
    return struct.pack(f"<{len(values)}i", *values)


_SENSE = {  # in the order of SPEC §4.3's sensor table, as the world writes them
    "temperature": 11.75, "pressure": 20.13, "flow": [0.125, -0.5, 0.0], "battery": 0.975,
    "battery_j": 351000.0, "accelerometer": [0.0, 0.0, 9.81], "compass": 90.0,
    "compass_pitch": -2.5, "collision": False, "collision_normal": [0.0, 0.0, 0.0],
    "sonar": [12.5, 50.0, 50.0, 3.25], "signal_id": [0], "signal_dir": [[0.6, 0.8, 0.0]],
    "signal_strength": [-42.5],
}
# two agents' senses as the world packs them, for the bundle vectors (SPEC §4.16)
_SENSE_3 = _pack({"v": 1, "id": 3, "tick": 10, "time": 0.1, "sensors": {"pressure": 10.5}})
_SENSE_4 = _pack({"v": 1, "id": 4, "tick": 10, "time": 0.1, "sensors": {"pressure": None}})
_ACT = {"v": 1, "id": 3, "tick": 10, "thrust": [1.0, 0.0, -0.25], "fins": [0.5, 0.0],
        "emit": True, "dock": -1}

VALID: tuple[Valid, ...] = (
    Valid("join_request_kind", "join_request", {"v": 1, "kind": "supporter"}),
    Valid("join_request_slot", "join_request", {"v": 1, "kind": "supporter", "id": 7,
                                                "lang": "rust"}),
    Valid("join_reply_ok", "join_reply", {
        "v": 1, "ok": True, "id": 7, "kind": "supporter", "sim": "explorer_supporters",
        "pos": [40.5, 52.25, -10.0], "heading": 1.5, "dt": 0.01, "tick": 0, "mode": "lockstep",
        "sensors": ["pressure", "compass", "signal"],
        "params": {"range": 10.0, "tolerance": 1.0, "extra_thrust": False, "rule": "iii"}}),
    Valid("join_reply_kind_params", "join_reply", {
        "v": 1, "ok": True, "id": 2, "kind": "supporter", "sim": "explorer_supporters",
        "pos": [40.5, 52.25, -10.0], "heading": 0.0, "dt": 0.01, "tick": 0, "mode": "lockstep",
        "sensors": ["pressure", "sonar", "signal"],
        "kind_params": {"mass": 15.0, "radius": 0.35, "mobile": True, "anchored": False,
                        "thrust_max": [40.0, 20.0, 20.0], "speed_max": 2.0, "fin_gain": 0.5,
                        "pitch_max": 1.0471975511965976, "emits_signal": False,
                        "battery_capacity": 360000.0, "dock_range": 1.0,
                        "sonar_beams": [[0.0, 0.0], [0.0, -45.0], [0.0, -90.0]],
                        "sonar_max_range": 50.0, "signal_max_range": 80.0}}),
    Valid("join_request_bundled", "join_request", {"v": 1, "kind": "explorer", "id": 3,
                                                   "lang": "rust", "bundle": "host-7f3a"}),
    Valid("join_reply_bundled", "join_reply", {
        "v": 1, "ok": True, "id": 3, "kind": "explorer", "sim": "explorer_supporters",
        "pos": [1.0, 2.0, -3.0], "heading": 0.0, "dt": 0.01, "tick": 0, "mode": "lockstep",
        "sensors": ["pressure"], "bundle": "host-7f3a"}),
    Valid("senses_two", "senses", {"v": 1, "tick": 10, "ids": _i32(3, 4),
                                   "ends": _i32(len(_SENSE_3), len(_SENSE_3) + len(_SENSE_4)),
                                   "data": _SENSE_3 + _SENSE_4}),
    Valid("senses_none", "senses", {"v": 1, "tick": 0, "ids": b"", "ends": b"", "data": b""}),
    Valid("join_reply_refused", "join_reply", {"v": 1, "ok": False,
                                               "error": "no free slot of kind 'supporter'"}),
    Valid("sense_full", "sense", {"v": 1, "id": 3, "tick": 10, "time": 0.1, "sensors": _SENSE}),
    Valid("sense_empty_signal", "sense", {
        "v": 1, "id": 0, "tick": 123456, "time": 1234.56,
        "sensors": {"pressure": None, "signal_id": [], "signal_dir": [], "signal_strength": []}}),
    Valid("sense_large_tick", "sense", {"v": 1, "id": 2147483647, "tick": 2**40, "time": 1e9,
                                        "sensors": {}}),
    Valid("act_full", "act", _ACT),
    Valid("act_minimal", "act", {"v": 1, "id": 0, "tick": 0}),
    Valid("act_thrust_only", "act", {"v": 1, "id": 12, "tick": 300, "thrust": [0.5, 0.5, 0.0]}),
    Valid("act_dock", "act", {"v": 1, "id": 4, "tick": 65536, "emit": False, "dock": 10}),
    Valid("act_unknown_keys_reordered", "act", {"v": 1, "id": 3, "tick": 10,
                                                "thrust": [1.0, 0.0, 0.0]},
          wire={"thrust": [1.0, 0.0, 0.0], "tick": 10, "note": "ignored", "id": 3, "v": 1}),
    Valid("act_sonar_ping", "act", {"v": 1, "id": 2, "tick": 40, "thrust": [0.5, 0.0, 0.0],
                                    "sonar_ping": True}),
    Valid("act_sonar_steered_ping", "act", {"v": 1, "id": 2, "tick": 41, "sonar_ping": True,
                                            "sonar_steer": [0.5, -0.25]}),
    Valid("act_sonar_quiet", "act", {"v": 1, "id": 2, "tick": 42, "sonar_ping": False}),
    Valid("act_skim", "act", {"v": 1, "id": 5, "tick": 900, "thrust": [0.0, 0.0, 0.25],
                              "skim": True}),
    Valid("act_dock_disperse", "act", {"v": 1, "id": 6, "tick": 901, "dock": -1,
                                       "skim": False, "disperse": True}),
    Valid("clock", "clock", {"v": 1, "tick": 600, "time": 6.0, "dt": 0.01, "mode": "realtime",
                             "running": True}),
    Valid("state_two_agents", "state", {
        "v": 1, "tick": 5, "time": 0.05, "n": 2, "kinds": ["explorer", "supporter"],
        "kind": _i16(0, 1), "pos": _f64(1.0, 2.0, -3.0, 4.0, 5.0, -6.0),
        "vel": _f64(0.0, 0.0, 0.0, 0.5, 0.0, 0.0), "heading": _f64(0.0, 3.14159),
        "battery": _f64(1000.0, 900.0), "alive": bytes([1, 0]), "emitting": bytes([1, 0])}),
    Valid("state_with_droplets", "state", {
        "v": 1, "tick": 1, "time": 0.01, "n": 1, "kinds": ["auv"], "kind": _i16(0),
        "pos": _f64(0.0, 0.0, -1.0), "vel": _f64(0.0, 0.0, 0.0), "heading": _f64(0.0),
        "battery": _f64(1.0), "alive": bytes([1]), "emitting": bytes([0]),
        "droplets": _f64(1.0, 1.0, -20.0), "slick": _f64(5.0, 5.0, 1e-6)}),
    Valid("state_with_slick_patches", "state", {
        "v": 1, "tick": 2, "time": 0.02, "n": 1, "kinds": ["skimmer"], "kind": _i16(0),
        "pos": _f64(5.0, 5.0, -0.3), "vel": _f64(0.0, 0.0, 0.0), "heading": _f64(0.0),
        "battery": _f64(1.0), "alive": bytes([1]), "emitting": bytes([0]),
        "slick": _f64(5.0, 5.0, 1e-6, 9.0, 4.0, 2.5e-7), "slick_radius": _f64(1.5, 0.25),
        "oil_surfaced": 0.0125, "oil_recovered": 0.0025, "oil_dispersed": 0.0}),
    Valid("events", "events", {"v": 1, "tick": 42, "time": 0.42, "events": [
        {"type": "join", "id": 3, "kind": "supporter"},
        {"type": "collision", "id": 1, "normal": [0.0, 0.0, 1.0]},
        {"type": "rejected", "key": "shoal/demo/act/abc", "reason": "key: agent id 'abc'"}]}),
    Valid("terrain_2x2", "terrain", {"v": 1, "nx": 2, "ny": 2, "origin": [0.0, 0.0],
                                     "spacing": [128.0, 128.0],
                                     "heights": _f64(-30.0, -28.5, -31.0, -12.0)}),
    Valid("ctl_status", "ctl_request", {"v": 1, "cmd": "status"}),
    Valid("ctl_step", "ctl_request", {"v": 1, "cmd": "step", "n": 100}),
    Valid("ctl_set", "ctl_request", {"v": 1, "cmd": "set", "param": "lockstep_timeout",
                                     "value": 0.5}),
    Valid("ctl_reply", "ctl_reply", {"v": 1, "ok": True, "status": {
        "tick": 600, "time": 6.0, "mode": "lockstep", "running": False, "alive": 11,
        "agents": 11, "deadline_misses": 0}}),
    Valid("ctl_reply_error", "ctl_reply", {"v": 1, "ok": False,
                                           "error": "step: the world is running; pause first"}),
    Valid("error", "error", {"v": 1, "id": 3, "tick": 10, "key": "shoal/demo/act/3",
                             "reason": "act.thrust[1]: expected a finite number, got nan"}),
    Valid("tx_broadcast", "tx", {"v": 1, "id": 3, "frame": 17, "medium": "acoustic", "dst": -1,
                                 "data": b"hello"}),
    Valid("tx_unicast_with_tick", "tx", {"v": 1, "id": 3, "frame": 18, "medium": "optical",
                                         "dst": 4, "data": b"hi", "tick": 120}),
    Valid("rx", "rx", {"v": 1, "id": 5, "src": 3, "frame": 17, "medium": "optical",
                       "data": bytes(range(8)), "time_sent": 1.25, "time": 1.2625,
                       "snr_db": 18.5, "level_db": 120.25, "corrupted": False}),
    Valid("eval", "eval", {"v": 1, "id": 3, "tick": 10, "params": {
        "state": "approach", "range": 9.75, "hops": 2, "seen": True}}),
    Valid("metrics", "metrics", {"v": 1, "tick": 100, "time": 1.0, "values": {
        "alive": 11.0, "range_ratio": 0.97, "spatial_entropy": None}}),
    Valid("links", "links", {"v": 1, "tick": 3, "time": 0.03, "src": _i32(0, 1),
                             "dst": _i32(1, -1), "snr_db": _f64(12.0, -3.5),
                             "delivered": bytes([1, 0])}),
)

_NAN = float("nan")
_INF = float("inf")


def _act(**changes: Any) -> bytes:
    msg = dict(_ACT)
    for key, value in changes.items():
        if value is ...:
            msg.pop(key)
        else:
            msg[key] = value
    return _pack(msg)


def _nested(depth: int) -> list[Any]:
    value: list[Any] = []
    for _ in range(depth):
        value = [value]
    return value


MUST_FAIL: tuple[MustFail, ...] = (
    MustFail("act_garbage", "act", b"\xc1\x00\xff", "not a MessagePack message"),
    MustFail("act_truncated", "act", _act()[:-3], "not a MessagePack message"),
    MustFail("act_trailing_bytes", "act", _act() + b"\x00", "not a MessagePack message"),
    MustFail("act_not_a_map", "act", _pack([1, 3, 10]), "expected a map"),
    MustFail("act_no_version", "act", _act(v=...), "act.v: required"),
    MustFail("act_version_2", "act", _act(v=2), "act.v: unsupported protocol version 2"),
    MustFail("act_no_id", "act", _act(id=...), "act.id: required"),
    MustFail("act_negative_id", "act", _act(id=-1), "act.id"),
    MustFail("act_id_string", "act", _act(id="3"), "act.id"),
    MustFail("act_no_tick", "act", _act(tick=...), "act.tick: required"),
    MustFail("act_float_tick", "act", _act(tick=10.0), "act.tick"),
    MustFail("act_thrust_nan", "act", _act(thrust=[0.0, _NAN, 0.0]), "act.thrust[1]"),
    MustFail("act_thrust_inf", "act", _act(thrust=[_INF, 0.0, 0.0]), "act.thrust[0]"),
    MustFail("act_thrust_short", "act", _act(thrust=[1.0, 0.0]), "act.thrust: expected 3"),
    MustFail("act_thrust_string", "act", _act(thrust="fast"), "act.thrust"),
    MustFail("act_fins_huge_array", "act", _act(fins=[0.0] * 100), "act.fins: expected 2"),
    MustFail("act_emit_int", "act", _act(emit=1), "act.emit: expected a boolean"),
    MustFail("act_dock_float", "act", _act(dock=2.0), "act.dock"),
    MustFail("act_oversized", "act", _act(pad="x" * 2000), "exceed the limit of 1024"),
    MustFail("act_sonar_ping_int", "act", _act(sonar_ping=1), "act.sonar_ping: expected a boolean"),
    MustFail("act_sonar_ping_string", "act", _act(sonar_ping="yes"), "act.sonar_ping"),
    MustFail("act_sonar_steer_nan", "act", _act(sonar_ping=True, sonar_steer=[0.0, _NAN]),
             "act.sonar_steer[1]"),
    MustFail("act_sonar_steer_short", "act", _act(sonar_steer=[0.5]),
             "act.sonar_steer: expected 2"),
    MustFail("act_sonar_steer_string", "act", _act(sonar_steer="left"), "act.sonar_steer"),
    MustFail("act_skim_int", "act", _act(skim=1), "act.skim: expected a boolean"),
    MustFail("act_disperse_string", "act", _act(disperse="on"),
             "act.disperse: expected a boolean"),
    MustFail("sense_sensors_not_map", "sense", _pack({"v": 1, "id": 0, "tick": 0, "time": 0.0,
                                                      "sensors": [1.0]}), "sense.sensors"),
    MustFail("sense_pressure_nan", "sense", _pack({"v": 1, "id": 0, "tick": 0, "time": 0.0,
                                                   "sensors": {"pressure": _NAN}}),
             "sense.sensors.pressure"),
    MustFail("sense_signal_lengths", "sense", _pack({
        "v": 1, "id": 0, "tick": 0, "time": 0.0,
        "sensors": {"signal_id": [1, 2], "signal_dir": [[1.0, 0.0, 0.0]]}}),
        "sense.sensors.signal_dir"),
    MustFail("sense_time_inf", "sense", _pack({"v": 1, "id": 0, "tick": 0, "time": _INF,
                                               "sensors": {}}), "sense.time"),
    MustFail("sense_unknown_sensor_too_deep", "sense", _pack({
        "v": 1, "id": 0, "tick": 0, "time": 0.0, "sensors": {"future": _nested(40)}}),
        "nested deeper than 16 levels"),
    MustFail("events_detail_too_deep", "events", _pack({
        "v": 1, "tick": 0, "time": 0.0, "events": [{"type": "x", "detail": _nested(40)}]}),
        "events.events[0].detail"),
    MustFail("sense_unpacker_depth", "sense", b"\x85\xa1v\x01\xa2id\x00\xa4tick\x00\xa4time"
             b"\x00\xa7sensors\x81\xa1x" + b"\x91" * 3000 + b"\x90", "sense"),
    MustFail("join_request_no_kind", "join_request", _pack({"v": 1}), "join_request.kind"),
    MustFail("join_request_kind_int", "join_request", _pack({"v": 1, "kind": 3}),
             "join_request.kind"),
    MustFail("join_reply_ok_no_id", "join_reply", _pack({"v": 1, "ok": True, "kind": "x"}),
             "join_reply.id: required when ok is true"),
    MustFail("join_reply_refused_no_error", "join_reply", _pack({"v": 1, "ok": False}),
             "join_reply.error"),
    MustFail("senses_ends_short", "senses", _pack({
        "v": 1, "tick": 1, "ids": _i32(3, 4), "ends": _i32(5), "data": bytes(5)}),
        "senses.ends"),
    MustFail("senses_ends_past_data", "senses", _pack({
        "v": 1, "tick": 1, "ids": _i32(3), "ends": _i32(9), "data": bytes(5)}),
        "senses.ends"),
    MustFail("state_pos_bytes", "state", _pack({
        "v": 1, "tick": 0, "time": 0.0, "n": 2, "kinds": ["a"], "kind": _i16(0, 0),
        "pos": _f64(0.0, 0.0, 0.0), "vel": _f64(*[0.0] * 6), "heading": _f64(0.0, 0.0),
        "battery": _f64(1.0, 1.0), "alive": bytes(2), "emitting": bytes(2)}), "state.pos"),
    MustFail("state_slick_radius_bytes", "state", _pack({
        "v": 1, "tick": 0, "time": 0.0, "n": 1, "kinds": ["a"], "kind": _i16(0),
        "pos": _f64(0.0, 0.0, 0.0), "vel": _f64(0.0, 0.0, 0.0), "heading": _f64(0.0),
        "battery": _f64(1.0), "alive": bytes(1), "emitting": bytes(1),
        "slick": _f64(1.0, 1.0, 1e-6), "slick_radius": _f64(1.0, 2.0)}), "state.slick_radius"),
    MustFail("terrain_heights_bytes", "terrain", _pack({
        "v": 1, "nx": 3, "ny": 2, "origin": [0.0, 0.0], "spacing": [1.0, 1.0],
        "heights": _f64(0.0, 0.0)}), "terrain.heights"),
    MustFail("ctl_unknown_cmd", "ctl_request", _pack({"v": 1, "cmd": "explode"}),
             "ctl_request.cmd"),
    MustFail("ctl_set_no_param", "ctl_request", _pack({"v": 1, "cmd": "set", "value": 1.0}),
             "ctl_request.param"),
    MustFail("tx_bad_medium", "tx", _pack({"v": 1, "id": 1, "frame": 0, "medium": "radio",
                                           "dst": -1, "data": b""}), "tx.medium"),
    MustFail("tx_data_too_long", "tx", _pack({"v": 1, "id": 1, "frame": 0, "medium": "acoustic",
                                              "dst": -1, "data": bytes(4097)}),
             "tx.data: 4097 bytes exceed"),
    MustFail("tx_tick_negative", "tx", _pack({"v": 1, "id": 1, "frame": 0, "medium": "acoustic",
                                              "dst": -1, "data": b"", "tick": -1}), "tx.tick"),
    MustFail("tx_data_str", "tx", _pack({"v": 1, "id": 1, "frame": 0, "medium": "acoustic",
                                         "dst": -1, "data": "text"}), "tx.data"),
    MustFail("eval_nested", "eval", _pack({"v": 1, "id": 1, "tick": 0,
                                           "params": {"a": {"b": 1}}}), "eval.params.a"),
    MustFail("eval_nan", "eval", _pack({"v": 1, "id": 1, "tick": 0, "params": {"r": _NAN}}),
             "eval.params.r"),
    MustFail("error_no_reason", "error", _pack({"v": 1, "id": 1, "tick": 0, "key": "k"}),
             "error.reason: required"),
    MustFail("clock_bad_mode", "clock", _pack({"v": 1, "tick": 0, "time": 0.0, "dt": 0.01,
                                               "mode": "fast", "running": True}), "clock.mode"),
    MustFail("metrics_inf", "metrics", _pack({"v": 1, "tick": 0, "time": 0.0,
                                              "values": {"x": _INF}}), "metrics.values.x"),
    MustFail("links_length_mismatch", "links", _pack({
        "v": 1, "tick": 0, "time": 0.0, "src": _i32(0), "dst": _i32(1, 2),
        "snr_db": _f64(1.0), "delivered": bytes(1)}), "links.dst"),
)
