"""Micro-benchmark of the codec's hot paths against raw msgpack, measured in the same run.

    python -m shoal.protocol.bench [--n 20000]

Prints µs per message for the world's per-agent work (encode one sense, decode one act), the
validated general paths, and the cost of one 1000-agent cycle of both, beside raw
``msgpack.packb``/``unpackb`` of the same maps (the floor any validating codec sits on).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

import msgpack

from shoal.protocol.codec import decode, decode_act, encode
from shoal.protocol.conform_checks import SENSOR_SUITE, synthetic_sensors


def per_call(fn: Callable[[], object], n: int) -> float:
    """Best of three runs of ``n`` calls, in µs per call."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="calls per measurement")
    n = parser.parse_args(argv).n
    sensors = synthetic_sensors(SENSOR_SUITE, 1)
    sensors.pop("conformance_unknown_sensor")
    sense_msg = {"v": 1, "id": 3, "tick": 10, "time": 0.1, "sensors": sensors}
    sense = encode("sense", sense_msg)
    act_msg = {"v": 1, "id": 3, "tick": 10, "thrust": [1.0, 0.0, -0.25], "fins": [0.5, 0.0],
               "emit": True, "dock": -1}
    act = encode("act", act_msg)
    rows = [
        ("raw packb sense", per_call(lambda: msgpack.packb(sense_msg), n)),
        ("encode('sense') validated", per_call(lambda: encode("sense", sense_msg), n)),
        ("raw unpackb sense", per_call(lambda: msgpack.unpackb(sense), n)),
        ("decode('sense') validated", per_call(lambda: decode("sense", sense), n)),
        ("raw unpackb act", per_call(lambda: msgpack.unpackb(act), n)),
        ("decode_act (world fast path)", per_call(lambda: decode_act(act, 3), n)),
        ("encode('act') validated", per_call(lambda: encode("act", act_msg), n)),
    ]
    print(f"sense {len(sense)} bytes ({len(sensors)} keys), act {len(act)} bytes; best of 3 x {n}")
    for name, us in rows:
        print(f"  {name:34s} {us:7.2f} µs")
    table = dict(rows)
    world = table["encode('sense') validated"] + table["decode_act (world fast path)"]
    raw = table["raw packb sense"] + table["raw unpackb act"]
    print(f"1000-agent cycle, world side with dicts (1000 senses out + 1000 acts in; the world "
          f"packs its senses from arrays instead, bench/world_step.py): {world:.2f} ms "
          f"(raw msgpack {raw:.2f} ms, codec/raw {world / raw:.2f}x)")
    agent = table["decode('sense') validated"] + table["encode('act') validated"]
    print(f"1000 agents in one process (decode sense + encode act each): {agent:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
