"""The world's sense bundles (SPEC §4.16): who is in which, and what one tick's bundle holds."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from shoal.errors import ProtocolError
from shoal.protocol import decode, keys
from shoal.world.runtime.bundles import SenseBundles, _bin_header, bundle_messages


def packed(messages: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    bounds = np.concatenate([[0], np.cumsum([len(m) for m in messages])]).astype(np.int64)
    return np.frombuffer(b"".join(messages), np.uint8), bounds


def joined(parts: list[tuple[bytes, np.ndarray]]) -> list[bytes]:
    """The payloads as they go on the wire: each header, then its senses."""
    return [header + data.tobytes() for header, data in parts]


def senses_of(parts: list[tuple[bytes, np.ndarray]]) -> list[tuple[int, bytes]]:
    """Every (id, sense bytes) of the payloads, each checked as a ``senses`` message."""
    out = []
    for payload in joined(parts):
        msg = decode("senses", payload)
        ids = np.frombuffer(msg["ids"], "<i4").tolist()
        ends = [0, *np.frombuffer(msg["ends"], "<i4").tolist()]
        out += [(i, msg["data"][a:b]) for i, a, b in zip(ids, ends[:-1], ends[1:], strict=True)]
    return out


MESSAGES = [bytes([k]) * (10 + 7 * k) for k in range(6)]  # agents 10..15, sizes 10..45 bytes
IDS = np.arange(10, 16, dtype=np.int64)


@pytest.mark.parametrize("positions", [[0, 1, 2, 3, 4, 5], [1, 3, 4], [5]])
def test_a_bundle_holds_exactly_its_agents_senses_in_order(positions):
    buffer, bounds = packed(MESSAGES)
    payloads = bundle_messages(7, IDS, buffer, bounds, np.array(positions))
    assert len(payloads) == 1 and decode("senses", joined(payloads)[0])["tick"] == 7
    assert senses_of(payloads) == [(int(IDS[k]), MESSAGES[k]) for k in positions]


def test_a_large_bundle_is_cut_into_messages_of_whole_senses_under_the_limit():
    buffer, bounds = packed(MESSAGES)
    payloads = bundle_messages(7, IDS, buffer, bounds, np.arange(6), limit=60)
    assert len(payloads) > 1
    assert all(len(decode("senses", p)["data"]) <= 60 for p in joined(payloads))
    assert senses_of(payloads) == list(zip(IDS.tolist(), MESSAGES, strict=True))
    # one sense larger than the limit still goes, alone
    alone = bundle_messages(7, IDS, buffer, bounds, np.arange(6), limit=5)
    assert senses_of(alone) == list(zip(IDS.tolist(), MESSAGES, strict=True))


def test_joins_put_slots_in_bundles_and_a_join_without_one_takes_it_back():
    bundles = SenseBundles("demo", 6, allowed=True)
    assert bundles.assign(1, "host-a") == "host-a"
    assert bundles.assign(2, "host-a") == "host-a"
    assert bundles.assign(4, "host-b") == "host-b"
    own, groups = bundles.route(np.arange(6, dtype=np.int64))
    assert own.tolist() == [0, -1, -1, 3, -1, 5]
    assert [(key, pos.tolist()) for key, pos in groups] == [
        (keys.senses("demo", "host-a"), [1, 2]), (keys.senses("demo", "host-b"), [4])]
    assert bundles.held() == {"host-a": 2, "host-b": 1}
    assert bundles.assign(2, None) is None  # slot 2 joined again, without a bundle
    assert bundles.held() == {"host-a": 1, "host-b": 1}
    own, _ = bundles.route(np.array([2, 4], np.int64))  # only the sensing agents count
    assert own.tolist() == [2, -1]
    own, groups = bundles.route(np.array([1, 4], np.int64))  # every one bundled: none alone
    assert own is None and [pos.tolist() for _, pos in groups] == [[0], [1]]


@pytest.mark.parametrize("size", [0, 255, 256, 65535, 65536, 300_000])
def test_the_header_frames_data_of_any_size_as_one_msgpack_map(size):
    sense = msgpack.packb({"v": 1, "id": 1, "tick": 3, "time": 0.0,
                           "sensors": {"sonar": [1.0] * 8}}, use_bin_type=True)
    buffer, bounds = packed([sense])
    (header, data), = bundle_messages(3, np.array([1]), buffer, bounds, np.array([0]))
    assert msgpack.unpackb(header + data.tobytes())["data"] == sense
    # the bin header alone, at each msgpack size class
    blob = bytes(size)
    assert msgpack.unpackb(_bin_header(size) + blob) == blob


def test_a_secured_world_grants_no_bundle():
    bundles = SenseBundles("demo", 3, allowed=False)
    assert bundles.assign(1, "host-a") is None
    own, groups = bundles.route(np.arange(3, dtype=np.int64))
    assert own.tolist() == [0, 1, 2] and groups == [] and bundles.held() == {}


@pytest.mark.parametrize("name", ["", "a/b", "a*", "x" * 65, 7, "$"])
def test_a_bundle_name_that_is_no_key_chunk_is_refused_with_the_field(name):
    problem = keys.bundle_problem(name)
    assert problem is not None and problem.startswith("join_request.bundle:")
    with pytest.raises(ProtocolError, match="join_request.bundle"):
        keys.senses("demo", name)
