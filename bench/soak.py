"""Soak: a steady stream of malformed messages at a running simulation; each process's RSS.

Starts a world (realtime, the default scenario), a router, an analyzer (with a run log) and one
SDK host for all 11 agents as separate processes on loopback, then puts malformed messages
from this process at ``--rate`` messages per second for ``--minutes`` (bounded: at most
``rate x 60 x minutes`` messages). The mix covers every inbound path of every role (see
:data:`MIX`): garbage and oversized acts, acts on keys with no valid id or unknown ids, junk
``world/join`` and ``world/ctl`` queries, ``world/terrain`` queries, forged and malformed
senses, states, clocks and events, evals with unknown ids and invented parameter names, bad tx.
Keys with a new id on every message (``act/<n>``, ``eval/<n>``) are part of it: per-key state
anywhere would grow with them.

Every ``--every`` seconds it prints the RSS (MiB, from /proc/<pid>/status) of each process,
then per process the growth after the warm-up (the first ``--warmup`` seconds): last minus
first sample, the largest sample minus the first, and a least-squares slope in MiB per 10 000
messages, beside the same figures for a quiet baseline measured first in the same run (the
same processes, no malformed messages).

    .venv/bin/python bench/soak.py [--minutes 3] [--rate 400] [--every 10] [--warmup 30]
    .venv/bin/python bench/soak.py --only terrain --no-terrain-limit   # what the limit prevents

``--only`` keeps the entries of the mix whose key contains the word; ``--no-terrain-limit``
starts the world with its ``world/terrain`` token bucket opened wide (as before issue 17), to
show what an unlimited queryable costs beside the limited one.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import msgpack
import numpy as np

from shoal.bus.net import free_port
from shoal.protocol import keys

PYTHON = sys.executable
SIM = "soak"


def rss_mib(pid: int) -> float:
    """Resident set size of ``pid`` in MiB (0 when it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


UNLIMITED_WORLD = ("import sys; import shoal.world.runtime.queries as q; "
                   "q.TERRAIN_BURST = 10**9; q.TERRAIN_PER_S = 1e9; "
                   "from shoal.cli import main; sys.exit(main(sys.argv[1:]))")


def start_roles(endpoint: str, folder: Path,
                terrain_limit: bool = True) -> dict[str, subprocess.Popen]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    shoal = [PYTHON, "-m", "shoal.cli"]
    net = ["--sim", SIM]
    world = shoal if terrain_limit else [PYTHON, "-c", UNLIMITED_WORLD]

    def run(name: str, argv: list[str]) -> subprocess.Popen:
        log = open(folder / f"{name}.log", "wb")  # noqa: SIM115 - closed with the process
        return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)

    procs = {"world": run("world", [*world, "world", *net, "--listen", endpoint, "--mode",
                                    "realtime", "--ticks", str(10**9)])}
    time.sleep(1.0)
    procs["router"] = run("router", [*shoal, "router", *net, "--connect", endpoint])
    procs["analyzer"] = run("analyzer", [*shoal, "analyze", *net, "--connect", endpoint,
                                         "--run-dir", str(folder / "run")])
    procs["explorer"] = run("explorer", [*shoal, "agent", "explorer", "--id", "0", *net,
                                         "--connect", endpoint])
    procs["supporters"] = run("supporters", [*shoal, "agent", "supporter", "--id", "1",
                                             "--count", "10", *net, "--connect", endpoint])
    return procs


def wait_ready(folder: Path, timeout: float = 180.0) -> None:
    needles = {"router": "channel", "analyzer": "ready", "supporters": "joined"}
    deadline = time.monotonic() + timeout
    for name, needle in needles.items():
        while needle not in (folder / f"{name}.log").read_text(errors="replace"):
            if time.monotonic() > deadline:
                raise SystemExit(f"soak: the {name} never got ready ({folder})")
            time.sleep(0.2)


def _state(tick: int, n: int) -> bytes:
    return msgpack.packb({"v": 1, "tick": tick, "time": 0.0, "n": n, "kinds": ["x"],
                          "kind": b"\0\0" * n, "pos": b"\0" * 24 * n, "vel": b"\0" * 24 * n,
                          "heading": b"\0" * 8 * n, "battery": b"\0" * 8 * n,
                          "alive": b"\1" * n, "emitting": b"\0" * n})


MIX = (
    ("act/3", lambda k: b"\xc1" * 40),
    ("act/3", lambda k: b"\x93" * 2000),
    ("act/{k}", lambda k: msgpack.packb({"v": 1, "id": k, "tick": 0})),  # a new key each time
    ("act/abc", lambda k: msgpack.packb({"v": 1, "id": 3, "tick": 0})),
    ("sense/3", lambda k: msgpack.packb(7)),
    ("sense/4", lambda k: msgpack.packb({"v": 1, "id": 4, "tick": 2**62, "time": 0.0,
                                         "sensors": {}})),
    ("world/state", lambda k: _state(2**62, 11)),
    ("world/state", lambda k: b"\x81\xa1v\x01"),
    ("world/clock", lambda k: msgpack.packb({"v": 1, "tick": 2**62})),
    ("world/events", lambda k: msgpack.packb({"v": 1, "tick": k, "time": 0.0,
                                              "events": [{"type": "death", "id": k}]})),
    ("eval/{k}", lambda k: msgpack.packb({"v": 1, "id": k, "tick": 1,
                                          "params": {f"p{k}": 1.0}})),
    ("eval/5", lambda k: msgpack.packb({"v": 1, "id": 5, "tick": 1,
                                        "params": {f"name{k}": 1.0}})),  # invented names
    ("tx/2", lambda k: msgpack.packb({"v": 1, "id": 2, "frame": k, "medium": "carrier pigeon",
                                      "dst": -1, "data": b"x" * 64})),
    ("tx/{k}", lambda k: b"\xc1"),
    ("?join", lambda k: msgpack.packb({"v": 1, "kind": "kraken", "id": k})),
    ("?ctl", lambda k: msgpack.packb({"v": 1, "cmd": "set", "param": f"x{k}", "value": 1})),
    ("?terrain", lambda k: b""),
)
"""(key under ``shoal/<sim>/`` or ``?query``, payload of message number k)."""


class Flooder:
    """Puts the mix in a fixed order at a steady rate; counts what it sent."""

    def __init__(self, session, sim: str, only: str | None = None) -> None:
        self.session = session
        self.sim = sim
        self.p = keys.prefix(sim)  # the flood's keys are raw on purpose: keys.* refuses "act/abc"
        self.sent = 0
        self.mix = [m for m in MIX if only is None or only in m[0]]
        if not self.mix:
            raise SystemExit(f"soak: no entry of the mix has {only!r} in its key")

    def send(self, k: int) -> None:
        key, make = self.mix[k % len(self.mix)]
        payload = make(1000 + k)
        if key.startswith("?"):
            target = {"?join": keys.join, "?ctl": keys.ctl, "?terrain": keys.terrain}[key]
            # replies are read in the background: the world answers, nobody waits here
            self.session.get(target(self.sim), payload=payload or None, timeout=1.0)
        else:
            self.session.put(f"{self.p}/{key.format(k=1000 + k)}", payload)
        self.sent += 1


def sample_loop(procs, seconds: float, every: float, flood=None, rate: float = 0.0,
                label: str = "") -> list[tuple[float, int, dict[str, float]]]:
    """RSS of every process every ``every`` s for ``seconds``; floods meanwhile if asked."""
    samples = []
    t0 = time.monotonic()
    next_sample = t0
    k = 0
    while True:
        now = time.monotonic()
        if now >= next_sample:
            rss = {name: rss_mib(p.pid) for name, p in procs.items()}
            sent = flood.sent if flood else 0
            samples.append((now - t0, sent, rss))
            cells = " ".join(f"{rss[n]:9.1f}" for n in procs)
            print(f"{label:8s} {now - t0:7.1f} {sent:9d} {cells}", flush=True)
            next_sample += every
            if now - t0 >= seconds:
                return samples
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                raise SystemExit(f"soak: {', '.join(dead)} exited")
        if flood is None:
            time.sleep(min(0.05, max(0.0, next_sample - now)))
            continue
        due = int((now - t0) * rate)
        while k < due:
            flood.send(k)
            k += 1
        time.sleep(0.002)


def growth(samples, names, warmup: float) -> dict[str, tuple[float, float, float]]:
    """Per process: (last - first, max - first, slope MiB per 10 000 messages) after warm-up."""
    kept = [s for s in samples if s[0] >= warmup] or samples[-2:]
    out = {}
    for name in names:
        rss = np.array([s[2][name] for s in kept])
        x = np.array([s[1] for s in kept], dtype=float)
        if np.ptp(x) == 0:
            x = np.array([s[0] for s in kept])  # the baseline: per 10 000 "seconds" unused
        slope = float(np.polyfit(x, rss, 1)[0]) * 1e4 if len(kept) > 2 and np.ptp(x) else 0.0
        out[name] = (rss[-1] - rss[0], rss.max() - rss[0], slope)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--rate", type=float, default=400.0, help="malformed messages per second")
    ap.add_argument("--every", type=float, default=10.0, help="seconds between RSS samples")
    ap.add_argument("--warmup", type=float, default=30.0)
    ap.add_argument("--baseline", type=float, default=60.0,
                    help="seconds of a quiet run first (same processes), for comparison")
    ap.add_argument("--only", default=None, metavar="WORD",
                    help="only the mix entries whose key contains WORD (e.g. terrain, act)")
    ap.add_argument("--no-terrain-limit", action="store_true",
                    help="open the world's world/terrain rate limit wide (to compare)")
    args = ap.parse_args(argv)
    import zenoh

    from shoal.bus import net

    folder = Path(tempfile.mkdtemp(prefix="shoal-soak-"))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs = start_roles(endpoint, folder, terrain_limit=not args.no_terrain_limit)
    session = None
    try:
        wait_ready(folder)
        session = zenoh.open(net.session_config(net.NetworkOptions(sim=SIM,
                                                                   connect=(endpoint,))))
        names = list(procs)
        print(f"soak: logs in {folder}; RSS in MiB", flush=True)
        print(f"{'phase':8s} {'t (s)':>7s} {'sent':>9s} " + " ".join(f"{n:>9s}" for n in names))
        quiet = sample_loop(procs, args.baseline, args.every, label="quiet")
        flood = Flooder(session, SIM, args.only)
        loud = sample_loop(procs, 60.0 * args.minutes, args.every, flood, args.rate,
                           label="flood")
        print(f"\nsoak: {flood.sent} malformed messages in {args.minutes:g} min "
              f"({args.rate:g}/s); growth after {args.warmup:g} s of warm-up:")
        g_quiet = growth(quiet, names, min(args.warmup, args.baseline / 2))
        g_loud = growth(loud, names, args.warmup)
        print(f"{'process':12s} {'quiet last-first':>17s} {'flood last-first':>17s} "
              f"{'flood max-first':>16s} {'MiB/10k msgs':>13s}")
        for name in names:
            q, f = g_quiet[name], g_loud[name]
            print(f"{name:12s} {q[0]:17.1f} {f[0]:17.1f} {f[1]:16.1f} {f[2]:13.2f}")
        status = [p.poll() for p in procs.values()]
        print(f"every process still running: {all(s is None for s in status)}")
    finally:
        if session is not None:
            session.close()
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
    return 0


if __name__ == "__main__":
    sys.exit(main())
