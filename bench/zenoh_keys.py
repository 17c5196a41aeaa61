"""Zenoh's cost per declared key at 10 and 10,000 keys: what a 10,000-agent run pays for its keys.

A shoal run declares a key per agent and stream: the world a publisher per ``sense/<id>`` and
an ``act/<id>`` key behind one ``act/*`` subscriber, each host the same for its agents, each
agent a liveliness token. This bench measures those costs on their own, between two Python
processes on loopback (multicast scouting off), for K keys:

- declaring: K publishers (sender), K subscribers or K ``declare_keyexpr`` (receiver), K
  liveliness tokens and how long until a liveliness subscriber in the other process saw all K;
- matching: the first put on each key (its route computed) against a later pass (cached);
- putting: puts per second received with the K keys put round robin (64-byte payloads,
  ``CongestionControl.BLOCK`` as the per-tick streams), and the sender's wall time per put,
  for three ways the receiver can listen: one wildcard with the exact keys declared beside it
  (what the world does for ``act/*``), one bare wildcard (every sample's route walked afresh),
  and K exact subscribers (what a host does for its agents' ``sense/<id>``); and the
  receiver's CPU per put sent.

With ``--share S`` the receiver is one of S hosts: it holds only the first K/S keys (its
exact subscribers, its declared keys, the tokens), while the sender still puts to all K, as the
world puts every agent's sense. A wildcard then brings it every put, its own or not; exact
subscribers only its own.

    .venv/bin/python bench/zenoh_keys.py                 # K = 10 and 10,000 (about a minute)
    .venv/bin/python bench/zenoh_keys.py --keys 10 1000 --puts 50000
    .venv/bin/python bench/zenoh_keys.py --keys 10000 --share 4   # a host of 2500 of 10,000

Figures taken while other jobs load the machine say so (the load average is printed).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import zenoh
from cycle import COUNTING_PEER
from cycle_rust import reap

from shoal.argtypes import count
from shoal.bus import net

PY = sys.executable
WAYS = ("declared", "wildcard", "exact")
"""How the receiver listens: wildcard + declared exact keys, bare wildcard, K subscribers."""

RECEIVER = COUNTING_PEER + r"""
way, keys, own = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
held = [] if way == "exact" else [s.declare_subscriber("bench/k/*", on)]
t0 = time.perf_counter()
if way == "exact":
    held += [s.declare_subscriber(f"bench/k/{k}", on) for k in range(own)]
elif way == "declared":
    held += [s.declare_keyexpr(f"bench/k/{k}") for k in range(own)]
declared = time.perf_counter() - t0
cpu0 = time.process_time()
alive = [0, 0.0]
def on_token(sample):
    if sample.kind == zenoh.SampleKind.PUT:
        alive[0] += 1; alive[1] = time.perf_counter()
tokens = s.liveliness().declare_subscriber("bench/alive/*", on_token)
marks = []
mark = s.declare_subscriber("bench/mark", lambda smp: marks.append(n[0]))
print("ready", declared, flush=True)
quiet = time.perf_counter() + 60.0  # a lost mark: stop a minute after the last sample
while not marks and time.perf_counter() < quiet:
    time.sleep(0.005)
    quiet = max(quiet, t[1] + 60.0)
time.sleep(0.2)
print(n[0], t[1] - t[0], alive[0], alive[1], time.process_time() - cpu0, flush=True)
"""


def measure(keys: int, way: str, puts: int, share: int = 1) -> dict[str, float]:
    """Every figure of the module text for ``keys`` keys, the receiver listening ``way``.

    The receiver holds the first ``keys // share`` keys, as one of ``share`` hosts: its exact
    subscribers or declared keys and the sender's liveliness tokens are that many.
    """
    own = max(1, keys // share)
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    proc = subprocess.Popen([PY, "-c", RECEIVER, endpoint, way, str(keys), str(own)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        declared_rx = float(proc.stdout.readline().split()[1])
        session = net.open_session({"connect": [endpoint], "sim": "bench"})
        block = zenoh.CongestionControl.BLOCK
        t0 = time.perf_counter()
        pubs = [session.declare_publisher(f"bench/k/{k}", congestion_control=block)
                for k in range(keys)]
        t1 = time.perf_counter()
        tokens = [session.liveliness().declare_token(f"bench/alive/{k}") for k in range(own)]
        t2 = time.perf_counter()
        time.sleep(0.5)  # routes and tokens settle
        payload = b"x" * 64
        first = _pass(pubs, payload)  # each key's first put: its route computed
        again = _pass(pubs, payload)
        t3 = time.perf_counter()
        for i in range(puts):
            pubs[i % keys].put(payload)
        t4 = time.perf_counter()
        for _ in range(3):  # the end mark (three: one lost under load must not hang the bench)
            session.put("bench/mark", b"", congestion_control=block)
            time.sleep(0.05)
        line = _result_line(proc.stdout)
        received, elapsed, alive, alive_at, rx_cpu = int(line[0]), float(line[1]), \
            int(line[2]), float(line[3]), float(line[4])
        for token in tokens:
            token.undeclare()
        session.close()
    finally:
        reap(proc, 20)
    heard = own if way == "exact" else keys  # keys whose samples reach the receiver
    expected = 2 * heard + (puts * own // keys if way == "exact" else puts)
    steady = received - 2 * heard
    return {"declare_pub": (t1 - t0) / keys,
            "declare_rx": declared_rx / own if way != "wildcard" else float("nan"),
            "declare_token": (t2 - t1) / own,
            "tokens_seen": (alive_at - t1) if alive == own else float("nan"),
            "rx_cpu": rx_cpu / (puts + 2 * keys),
            "first_put": first / keys, "again_put": again / keys, "send_put": (t4 - t3) / puts,
            "rate": steady / max(elapsed, 1e-9) if steady > 0 else float("nan"),
            "lost": expected - received}


def _result_line(stdout) -> list[str]:
    """The receiver's result line, past any line Zenoh logged to its stdout under load."""
    for line in stdout:
        fields = line.split()
        if fields and fields[0].isdigit():
            return fields
    raise SystemExit("the receiver ended without its result line")


def _pass(pubs: list, payload: bytes) -> float:
    """Seconds to put once on every publisher."""
    t0 = time.perf_counter()
    for pub in pubs:
        pub.put(payload)
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keys", type=count(1), nargs="+", default=[10, 10_000], metavar="K",
                        help="key counts to measure (default: 10 10000)")
    parser.add_argument("--puts", type=count(1), default=100_000,
                        help="puts per measured rate (default 100000)")
    parser.add_argument("--share", type=count(1), default=1, metavar="S",
                        help="the receiver holds 1/S of the keys, as one of S hosts (default 1)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
          f"{' (loaded: figures are not calm)' if os.getloadavg()[0] > 1.5 else ''}")
    rows = []
    for keys in args.keys:
        for way in WAYS:
            print(f"  K={keys} receiver {way} ...", flush=True)
            rows.append((keys, way, measure(keys, way, args.puts, args.share)))
    print(f"\n{'K':>6} {'receiver':>9} {'pub µs':>7} {'rx µs':>6} {'token µs':>9} "
          f"{'tokens seen':>12} {'1st put µs':>11} {'2nd put µs':>11} {'put µs':>7} "
          f"{'puts/s rx':>10} {'rx CPU µs':>10} {'lost':>5}")
    for keys, way, r in rows:
        print(f"{keys:>6} {way:>9} {1e6 * r['declare_pub']:7.1f} {1e6 * r['declare_rx']:6.1f} "
              f"{1e6 * r['declare_token']:9.1f} {r['tokens_seen']:10.2f} s "
              f"{1e6 * r['first_put']:11.2f} {1e6 * r['again_put']:11.2f} "
              f"{1e6 * r['send_put']:7.2f} {r['rate']:10,.0f} {1e6 * r['rx_cpu']:10.2f} "
              f"{r['lost']:5d}")
    print("pub / rx / token µs: declaring one publisher (sender), one exact subscriber or "
          "declared key (receiver; its wildcard subscriber apart), one liveliness token; "
          "tokens seen: from the first token declared to the "
          "other process seeing the last; 1st / 2nd put: a put on each key, first (route "
          "computed) and second pass; put µs: the sender's wall time per put in the steady "
          "round robin; puts/s rx: received per second in it; rx CPU µs: the receiver's CPU "
          "per put sent, from its declarations done to the end.")
    if args.share > 1:
        print(f"--share {args.share}: the receiver holds {1 / args.share:.0%} of the keys; its "
              "wildcard rows receive every put, its exact subscribers only its own.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
