"""Test agents: one process hosting several agents (joins, tokens, sense -> act).

Each agent answers every sense with an act whose thrust is a known function of (tick, id)
and records the ticks of the senses it received. On SIGTERM (or when world/events says
stop) it writes a JSON summary to --out.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path

import msgpack
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent))

from runtime_world_support import peer_config  # noqa: E402


def thrust_for(tick: int, agent_id: int) -> list[float]:
    """The known thrust agent ``agent_id`` sends for ``tick`` (exact in float64)."""
    return [((tick * 7 + agent_id * 3) % 21 - 10) / 10.0, ((tick + agent_id) % 5 - 2) / 4.0,
            ((tick * 3 + agent_id) % 9 - 4) / 8.0]


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--sim", default="t")
    p.add_argument("--ids", type=int, nargs="+", required=True)
    p.add_argument("--kind", nargs="+", default=None)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    T0 = time.monotonic()
    zenoh.init_log_from_env_or("error")
    s = zenoh.open(peer_config(connect=a.connect))
    pre = f"shoal/{a.sim}"
    done = threading.Event()
    ticks: dict[int, list[int]] = {i: [] for i in a.ids}
    kinds = a.kind or ["explorer" if i == 0 else "supporter" for i in a.ids]
    keep = []
    for n_joined, (agent_id, kind) in enumerate(zip(a.ids, kinds, strict=True)):
        if n_joined % 100 == 0:
            print("joining", n_joined, time.monotonic() - T0, flush=True)
        reply = None
        for _ in range(100):
            for r in s.get(f"{pre}/world/join", payload=msgpack.packb(
                    {"v": 1, "kind": kind, "id": agent_id}), timeout=2.0):
                reply = msgpack.unpackb(r.ok.payload.to_bytes()) if r.ok else None
            if reply is not None:
                break
            threading.Event().wait(0.1)
        assert reply and reply["ok"], reply
        pub = s.declare_publisher(f"{pre}/act/{agent_id}",
                                  congestion_control=zenoh.CongestionControl.BLOCK)

        def on_sense(sample, agent_id=agent_id, pub=pub):
            msg = msgpack.unpackb(sample.payload.to_bytes())
            t = msg["tick"]
            ticks[agent_id].append(t)
            pub.put(msgpack.packb({"v": 1, "id": agent_id, "tick": t,
                                   "thrust": thrust_for(t, agent_id)}))

        keep.append(s.declare_subscriber(f"{pre}/sense/{agent_id}",
                                         zenoh.handlers.Callback(on_sense, indirect=False)))
        keep.append(pub)
    tokens = [s.liveliness().declare_token(f"{pre}/alive/{i}") for i in a.ids]

    def on_events(sample):
        events = msgpack.unpackb(sample.payload.to_bytes())["events"]
        if any(e.get("type") == "stop" for e in events):
            done.set()

    keep.append(s.declare_subscriber(f"{pre}/world/events", on_events))
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    print("ready", time.monotonic() - T0, flush=True)
    done.wait(300)
    threading.Event().wait(0.3)  # let callbacks still running on zenoh threads finish
    Path(a.out).write_text(json.dumps({str(k): v for k, v in ticks.items()}))
    for t in tokens:
        t.undeclare()
    s.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
