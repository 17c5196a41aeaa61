"""Mutated and random payloads: decode either succeeds or raises ProtocolError, nothing else."""

import json
import math
from pathlib import Path

import msgpack
import numpy as np

from shoal.errors import ProtocolError
from shoal.protocol import SPECS, decode, encode
from shoal.rng import stream

VECTORS = Path(__file__).resolve().parents[1] / "protocol" / "vectors"
VALID = [(r["kind"], bytes.fromhex(r["hex"]))
         for p in sorted(VECTORS.glob("*.json")) for r in json.loads(p.read_text())
         if not r.get("must_fail")]


def finite_everywhere(value):
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(finite_everywhere(v) for v in value.values())
    if isinstance(value, list):
        return all(finite_everywhere(v) for v in value)
    return True


def outcome(kind, data):
    try:
        msg = decode(kind, data)
    except ProtocolError:
        return None
    assert finite_everywhere(msg)
    assert encode(kind, msg)  # whatever decodes re-encodes
    return msg


def test_byte_flips_truncations_and_insertions_never_escape():
    rng = stream(1, "fuzz")
    accepted = rejected = 0
    for kind, data in VALID:
        for _ in range(150):
            buf = bytearray(data)
            op = rng.integers(3)
            pos = int(rng.integers(len(buf)))
            if op == 0:
                buf[pos] = int(rng.integers(256))
            elif op == 1:
                del buf[pos:]
            else:
                buf[pos:pos] = bytes(rng.integers(0, 256, size=int(rng.integers(1, 9))).tolist())
            if outcome(kind, bytes(buf)) is None:
                rejected += 1
            else:
                accepted += 1
    assert rejected > 0 and accepted > 0


def test_random_bytes_are_rejected_for_every_kind():
    rng = stream(2, "fuzz")
    for kind in SPECS:
        for _ in range(50):
            data = bytes(rng.integers(0, 256, size=int(rng.integers(0, 64))).tolist())
            assert outcome(kind, data) is None


def test_wrong_typed_values_in_every_field_are_rejected_or_canonicalised():
    odd_values = [None, True, -1, 2**70, 1.5, math.nan, "x", b"\x00", [], {}, [math.inf]]
    for kind, data in VALID:
        base = msgpack.unpackb(data)
        for key in base:
            for value in odd_values:
                mutated = dict(base)
                mutated[key] = value
                try:
                    packed = msgpack.packb(mutated, use_bin_type=True)
                except OverflowError:
                    continue
                outcome(kind, packed)


def test_a_value_nested_a_thousand_lists_deep_is_a_protocol_error():
    """msgpack unpacks up to 1024 levels; the error text once ran repr() into RecursionError."""
    deep = b"\x91" * 1000 + b"\xc0"
    cases = [(kind, field, b"\x82\xa1v\x01" + msgpack.packb(field) + deep)
             for kind, field in (("join_request", "kind"), ("act", "thrust"), ("eval", "params"),
                                 ("tx", "medium"), ("ctl_request", "cmd"))]
    cases += [(kind, "v", b"\x81\xa1v" + deep) for kind in ("state", "events", "clock", "eval")]
    act = b"\x84\xa1v\x01\xa2id\x01\xa4tick\x01"
    cases += [("act", field, act + msgpack.packb(field) + b"\x91" * 980 + b"\xc0")
              for field in ("emit", "dock")]
    for kind, _field, data in cases:
        try:
            decode(kind, data)
        except ProtocolError as exc:
            assert str(exc).startswith(f"{kind}."), exc  # a field path (SPEC §6)
            assert len(str(exc)) < 200
        else:
            raise AssertionError(f"{kind}: a nested value was accepted")


def test_numpy_random_floats_round_trip_exactly():
    rng = np.random.default_rng(3)
    for x, y, z in rng.normal(scale=1e3, size=(200, 3)).tolist():
        msg = {"id": 1, "tick": 2, "thrust": [x, y, z]}
        assert decode("act", encode("act", msg))["thrust"] == [x, y, z]
