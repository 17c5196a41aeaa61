"""A tick's 1000 sense puts: zenoh-python's declared publishers against the native front.

A subscriber process (the agents' side, counting every sample of ``sense/*``) listens; this
process links two Zenoh peers to it, as the world links to its agents: a Python session (the
world's session without the native loop) and the native extension's front session
(``shoal.world.runtime._native``, built by ``make rust``, opened as ``open_front`` opens it,
without the act intake). Each round puts one tick's N messages of ``--size`` bytes,
alternating between

- ``python``: ``Publisher.put`` of each message's ``bytes`` (the Python path of
  ``world/runtime/publish.py``, its slicing of the packed buffer included), and
- ``native``: one ``WorldLink.put_senses`` call from the packed buffer and its offsets,

and prints, per path, the world thread's wall and CPU time per round and the whole process's
CPU time per round (Zenoh's own threads too), median and best of ``--rounds``, and what the
subscriber got.

    .venv/bin/python bench/native_puts.py               # N = 1000, 200-byte messages
    .venv/bin/python bench/native_puts.py --n 10000 --rounds 20

The load average is printed beside the figures: on a loaded machine they are ratios only.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import numpy as np
import zenoh
from cycle import COUNTING_PEER
from cycle_rust import reap

from shoal.argtypes import count
from shoal.bus import net
from shoal.world.runtime import native

PY = sys.executable
ROOT = "shoal/bench"
RECEIVER = COUNTING_PEER + r"""
sub = s.declare_subscriber("shoal/bench/sense/*", on)
keys = [s.declare_keyexpr(f"shoal/bench/sense/{k}") for k in range(int(sys.argv[2]))]
done = []
fin = s.declare_subscriber("shoal/bench/done", lambda smp: done.append(1))
print("ready", flush=True)
while not done: time.sleep(0.01)
time.sleep(0.5)
print(n[0], flush=True)
"""


def packed(n: int, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    bounds = np.arange(n + 1, dtype=np.int64) * size
    buffer = np.random.default_rng(0).integers(0, 256, n * size, dtype=np.uint8)
    return buffer, bounds, np.arange(n, dtype=np.int64)


def python_round(pubs: list, buffer: np.ndarray, bounds: np.ndarray) -> None:
    data = buffer.tobytes()
    edges = bounds.tolist()
    for k, pub in enumerate(pubs):
        pub.put(data[edges[k]:edges[k + 1]])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=count(1), default=1000, help="messages per round (agents)")
    parser.add_argument("--size", type=count(1), default=200, help="bytes per message")
    parser.add_argument("--rounds", type=count(1), default=60, help="rounds per path")
    args = parser.parse_args()
    module, why = native.load()
    if module is None:
        print(f"native_puts: the native message loop is {why}", file=sys.stderr)
        return 2
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores, shared: figures taken "
          "under load are ratios, not speeds)")
    outside = f"tcp/127.0.0.1:{net.free_port()}"
    receiver = subprocess.Popen([PY, "-c", RECEIVER, outside, str(args.n)],
                                stdout=subprocess.PIPE, text=True)
    try:
        assert receiver.stdout is not None
        receiver.stdout.readline()
        def world_config() -> zenoh.Config:
            return net.session_config({"connect": [outside], "sim": "bench",
                                       "listen": [f"tcp/127.0.0.1:{net.free_port()}"]},
                                      role="hub")

        session = zenoh.open(world_config())
        block = zenoh.CongestionControl.BLOCK
        pubs = [session.declare_publisher(f"{ROOT}/sense/{k}", congestion_control=block,
                                          encoding="application/msgpack")
                for k in range(args.n)]
        link = module.WorldLink(native.front_config(world_config(), None), ROOT, args.n, [],
                                f"{ROOT}/act/wake", acts=False)
        time.sleep(1.0)  # links and routes settle
        buffer, bounds, ids = packed(args.n, args.size)
        runs = {"python": lambda: python_round(pubs, buffer, bounds),
                "native": lambda: link.put_senses(buffer, bounds, ids)}
        figures: dict[str, list[tuple[float, float, float]]] = {name: [] for name in runs}
        for _ in range(2):  # warm: first puts compute the routes
            for put in runs.values():
                put()
        for _ in range(args.rounds):
            for name, put in runs.items():
                wall, thread, process = time.perf_counter(), time.thread_time(), time.process_time()
                put()
                figures[name].append((time.perf_counter() - wall, time.thread_time() - thread,
                                      time.process_time() - process))
                time.sleep(0.01)  # let the I/O threads drain before the next round
        session.put(f"{ROOT}/done", b"", congestion_control=block)
        got = int(receiver.stdout.readline())
        expected = (args.rounds + 2) * len(runs) * args.n
        print(f"{args.n} messages of {args.size} bytes per round, {args.rounds} rounds per path; "
              f"received {got} of {expected}")
        print("path     world thread wall ms   world thread CPU ms   process CPU ms  "
              "(median / best per round)")
        for name, rows in figures.items():
            cols = list(zip(*rows, strict=True))
            cells = "   ".join(f"{1e3 * statistics.median(c):7.3f} / {1e3 * min(c):7.3f}"
                               for c in cols)
            print(f"{name:7}  {cells}")
        ratio = (statistics.median(r[0] for r in figures["python"])
                 / statistics.median(r[0] for r in figures["native"]))
        print(f"native / python, world thread wall per round: {1 / ratio:.2f} ({ratio:.1f}x "
              f"faster); load average after: {os.getloadavg()[0]:.2f}")
        link.close()
        session.close()
    finally:
        reap(receiver, 10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
