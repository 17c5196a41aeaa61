"""The codec: canonical order, float widening, limits, fast paths equal to the general path."""

import math

import msgpack
import numpy as np
import pytest

from shoal.errors import ProtocolError
from shoal.protocol import (
    SPECS,
    decode,
    decode_act,
    decode_sense,
    encode,
    pack_array,
    unpack_array,
    validate,
)


def test_encode_orders_keys_as_the_spec_and_fills_version():
    data = encode("act", {"dock": 2, "tick": 5, "id": 1})
    assert list(msgpack.unpackb(data)) == ["v", "id", "tick", "dock"]
    assert msgpack.unpackb(data)["v"] == 1


def test_integers_widen_to_float64_on_float_fields():
    data = encode("act", {"id": 1, "tick": 5, "thrust": [1, 0, 0]})
    assert data.count(b"\xcb") == 3  # three float64 markers
    assert decode("act", data)["thrust"] == [1.0, 0.0, 0.0]
    assert decode("act", msgpack.packb({"v": 1, "id": 1, "tick": 5, "thrust": [1, 0, 0]})
                  )["thrust"] == [1.0, 0.0, 0.0]


def test_numpy_scalars_are_accepted_on_encode():
    data = encode("clock", {"tick": np.int64(3), "time": np.float64(0.03), "dt": 0.01,
                            "mode": "lockstep", "running": np.bool_(True)})
    assert decode("clock", data) == {"v": 1, "tick": 3, "time": 0.03, "dt": 0.01,
                                     "mode": "lockstep", "running": True}


def test_nil_optional_field_means_absent():
    data = msgpack.packb({"v": 1, "id": 1, "tick": 2, "thrust": None})
    assert decode("act", data) == {"v": 1, "id": 1, "tick": 2}


def test_unknown_keys_are_dropped():
    data = msgpack.packb({"v": 1, "id": 1, "tick": 2, "future": {"x": 1}})
    assert decode("act", data) == {"v": 1, "id": 1, "tick": 2}


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_floats_are_rejected_everywhere(value):
    with pytest.raises(ProtocolError, match=r"act\.fins\[0\]: expected a finite number"):
        decode("act", msgpack.packb({"v": 1, "id": 1, "tick": 2, "fins": [value, 0.0]}))
    with pytest.raises(ProtocolError, match="clock.time"):
        encode("clock", {"tick": 0, "time": value, "dt": 0.01, "mode": "lockstep",
                         "running": True})


def test_size_limit_is_checked_before_unpacking():
    limit = SPECS["act"].max_size
    with pytest.raises(ProtocolError, match=f"exceed the limit of {limit}"):
        decode("act", b"\x80" * (limit + 1))


def test_bool_is_not_an_integer_and_integer_is_not_a_bool():
    with pytest.raises(ProtocolError, match="act.dock"):
        decode("act", msgpack.packb({"v": 1, "id": 1, "tick": 2, "dock": True}))
    with pytest.raises(ProtocolError, match="act.emit"):
        decode("act", msgpack.packb({"v": 1, "id": 1, "tick": 2, "emit": 0}))


def test_decode_act_checks_the_key_id():
    data = encode("act", {"id": 4, "tick": 1})
    assert decode_act(data, 4)["id"] == 4
    with pytest.raises(ProtocolError, match="act.id: 4 does not match the key's id 3"):
        decode_act(data, 3)


def test_decode_act_fast_path_agrees_with_the_general_validator():
    cases = [
        {"v": 1, "id": 1, "tick": 2, "thrust": [0.5, -0.5, 1.0], "fins": [0.0, 1.0]},
        {"v": 1, "id": 1, "tick": 2, "thrust": [1, 2, 3]},
        {"v": 1, "id": 1, "tick": 2, "thrust": [1e308, 1e308, 1e308]},  # finite, sum overflows
    ]
    for msg in cases:
        assert decode_act(msgpack.packb(msg)) == validate("act", msg)


def test_sense_passes_unknown_sensor_keys_through():
    msg = {"id": 0, "tick": 0, "time": 0.0, "sensors": {"new_sensor": [1, 2, {"a": "b"}]}}
    assert decode("sense", encode("sense", msg))["sensors"] == msg["sensors"]


def test_join_reply_rules_depend_on_ok():
    with pytest.raises(ProtocolError, match="join_reply.error: required when ok is false"):
        encode("join_reply", {"ok": False})
    assert decode("join_reply", encode("join_reply", {"ok": False, "error": "full"}))["error"]


def test_state_arrays_round_trip_through_bin_fields():
    pos = np.array([[1.0, 2.0, -3.0], [4.0, 5.0, -6.0]])
    msg = {"tick": 1, "time": 0.01, "n": 2, "kinds": ["a"],
           "kind": pack_array(np.zeros(2), "<i2"), "pos": pack_array(pos, "<f8"),
           "vel": pack_array(np.zeros((2, 3)), "<f8"), "heading": pack_array(np.zeros(2), "<f8"),
           "battery": pack_array(np.ones(2), "<f8"), "alive": pack_array([1, 1], "u1"),
           "emitting": pack_array([0, 1], "u1")}
    out = decode("state", encode("state", msg))
    assert np.array_equal(unpack_array(out["pos"], "<f8", (-1, 3), "state.pos"), pos)
    assert unpack_array(out["emitting"], "u1").tolist() == [0, 1]


def test_unpack_array_names_the_field_on_a_bad_length():
    with pytest.raises(ProtocolError, match="state.pos: 7 bytes"):
        unpack_array(b"\x00" * 7, "<f8", None, "state.pos")
    with pytest.raises(ProtocolError, match="state.pos: 4 elements do not fit"):
        unpack_array(b"\x00" * 32, "<f8", (-1, 3), "state.pos")


def test_pack_array_is_little_endian_whatever_the_input_order():
    big = np.array([1.0, 2.0], dtype=">f8")
    assert pack_array(big, "<f8") == np.array([1.0, 2.0], dtype="<f8").tobytes()


def test_unknown_message_kind_is_an_error():
    with pytest.raises(ProtocolError, match="unknown message kind 'nope'"):
        decode("nope", b"\x80")


def test_zenoh_style_payload_objects_are_accepted():
    class Payload:
        def __init__(self, data):
            self.data = data

        def to_bytes(self):
            return self.data

    assert decode("act", Payload(encode("act", {"id": 1, "tick": 2})))["tick"] == 2


JUNK = [b"", b"\xc1", b"\x91\x80", bytes(range(256)), b"\xdd\xff\xff\xff\xff"]


@pytest.mark.parametrize("junk", JUNK)
def test_garbage_never_escapes_as_another_exception(junk):
    for kind in SPECS:
        with pytest.raises(ProtocolError):
            decode(kind, junk)


def test_decode_sense_checks_the_id_and_can_skip_sensor_checks():
    data = encode("sense", {"id": 2, "tick": 7, "time": 0.07, "sensors": {"pressure": 1.0}})
    assert decode_sense(data, 2) == decode("sense", data)
    with pytest.raises(ProtocolError, match="sense.id: 2 does not match the key's id 3"):
        decode_sense(data, 3)
    odd = msgpack.packb({"v": 1, "id": 2, "tick": 7, "time": 0.0, "sensors": {"pressure": "x"}})
    with pytest.raises(ProtocolError, match="sense.sensors.pressure"):
        decode_sense(odd)
    assert decode_sense(odd, check=False)["sensors"] == {"pressure": "x"}
