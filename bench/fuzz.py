"""Fuzz: 100 000 hostile messages on every inbound key of world, router and analyzer in lockstep.

Starts a world (lockstep, the default scenario, ``--ticks`` far away), a router, an analyzer
(with a run log) and the scenario's 11 agents (the real SDK and behaviours, two hosts) as
separate processes on loopback, then sends ``--count`` messages drawn by ``bench/hostile.py``
(seeded ``numpy.random.Generator``; its docstring lists the targets and families) at up to
``--rate`` a second while the agents run. Then it stops the world (``ctl stop``, as an
operator does), every role stops on its own, and it checks what issue 15 asks:

- **zero crashes**: every process runs through the flood and exits with status 0, no
  traceback in any log;
- **zero non-finite values** in every ``world/state`` the world put (the hostile peer's own
  states, which this process also receives, are told apart by their bytes);
- **every message answered or counted**: each query got a reply (``ok`` or an error); the
  world's rejected + late counters grew by the acts sent plus its refused queries, the
  router's rejected + bad states + bad clocks by the txs, states and clocks sent, the
  analyzer's rejected + dropped by the evals, states, events and links sent;
- **no lockstep tick missed**: no ``lockstep_timeout`` event, no ``death``, every state tick
  after the one before, and every agent alive at the end;
- **flat memory**: each process's RSS (``/proc/<pid>/status``) before and after the flood,
  within ``--rss-bound`` MiB.

    .venv/bin/python bench/fuzz.py                  # 100 000 messages
    .venv/bin/python bench/fuzz.py --count 5000     # what CI runs (tests/integration/test_fuzz.py)

The machine is shared: rates and RSS hold only for the load printed beside them.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hostile import Hostile, Message  # noqa: E402 - this folder's generator
from soak import rss_mib  # noqa: E402 - the soak's memory probe

from shoal import protocol  # noqa: E402
from shoal.bus import net  # noqa: E402
from shoal.protocol import keys  # noqa: E402

PY = sys.executable
SIM = "fuzz"
N = 11
KINDS = ["explorer", "supporter"]
ROUTER_STOP = re.compile(r"(\d+) rejected messages, (\d+) bad states, (\d+) bad clocks")
ANALYZER_STOP = re.compile(r"stopped after (\d+) ticks, (\d+) rejected messages(?: \(([^)]*)\))?, "
                           r"(\d+) dropped")
READY = {"router": "channel", "analyzer": "ready", "explorer": "joined", "supporters": "joined"}


def start_roles(endpoint: str, folder: Path) -> dict[str, subprocess.Popen]:
    """World, router, analyzer and the two agent hosts, each logging to ``<folder>/<name>.log``."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", RUST_LOG="error")
    net_args = ["--sim", SIM, "--connect", endpoint]

    def run(name: str, *argv: str) -> subprocess.Popen:
        log = open(folder / f"{name}.log", "wb")  # noqa: SIM115 - closed with the process
        return subprocess.Popen([PY, "-m", "shoal.cli", *argv], stdout=log,
                                stderr=subprocess.STDOUT, env=env)

    procs = {"world": run("world", "world", "--sim", SIM, "--listen", endpoint, "--mode",
                          "lockstep", "--ticks", str(10**9), "--join-timeout", "300")}
    deadline = time.monotonic() + 300.0  # a loaded machine builds the model slowly
    while "waiting for" not in (folder / "world.log").read_text(errors="replace"):
        if procs["world"].poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"fuzz: the world never got ready ({folder})")
        time.sleep(0.2)
    agents = [*net_args, "--join-timeout", "300"]
    procs["router"] = run("router", "router", *net_args)
    procs["analyzer"] = run("analyzer", "analyze", *net_args, "--run-dir", str(folder / "run"))
    procs["explorer"] = run("explorer", "agent", "explorer", "--id", "0", *agents)
    procs["supporters"] = run("supporters", "agent", "supporter", "--id", "1", "--count",
                              str(N - 1), *agents)
    return procs


def wait_ready(folder: Path, procs: dict[str, subprocess.Popen], timeout: float = 300.0) -> None:
    deadline = time.monotonic() + timeout
    for name, needle in READY.items():
        while needle not in (folder / f"{name}.log").read_text(errors="replace"):
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead or time.monotonic() > deadline:
                raise SystemExit(f"fuzz: {', '.join(dead) or name} never got ready ({folder})")
            time.sleep(0.2)


@dataclass
class Tally:
    """What was sent, what came back, and what the world's real states held."""

    sent: Counter = field(default_factory=Counter)  # reader -> messages it must count
    by_kind: Counter = field(default_factory=Counter)  # (reader, kind) -> the same
    families: Counter = field(default_factory=Counter)
    queries: dict[int, list[bool]] = field(default_factory=dict)  # query -> [replied, refused]
    world_refusals_expected: int = 0
    hostile_states: set[bytes] = field(default_factory=set)
    states: int = 0
    non_finite: int = 0
    ticks: list[int] = field(default_factory=list)
    events: Counter = field(default_factory=Counter)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_state(self, sample) -> None:
        data = sample.payload.to_bytes()
        if hashlib.blake2b(data, digest_size=16).digest() in self.hostile_states:
            return
        msg = protocol.decode("state", data)
        bad = sum(int((~np.isfinite(np.frombuffer(msg[name], "<f8"))).sum())
                  for name in ("pos", "vel", "heading", "battery"))
        with self.lock:
            self.states += 1
            self.non_finite += bad
            self.ticks.append(int(msg["tick"]))

    def on_events(self, sample) -> None:
        data = sample.payload.to_bytes()
        if hashlib.blake2b(data, digest_size=16).digest() in self.hostile_states:
            return
        try:
            msg = protocol.decode("events", data)
        except protocol.ProtocolError:
            return  # one of ours
        with self.lock:
            for event in msg["events"]:
                if event.get("source") is None:
                    self.events[str(event.get("type"))] += 1


class Flooder:
    """Sends hostile messages from one session; follows each query's replies."""

    def __init__(self, session, hostile: Hostile, tally: Tally) -> None:
        self.session, self.hostile, self.tally = session, hostile, tally
        self.p = keys.prefix(SIM)  # raw keys on purpose: keys.* refuses "act/abc"
        import zenoh

        self.block = zenoh.CongestionControl.BLOCK

    def send(self, k: int, msg: Message) -> None:
        t = self.tally
        t.families[msg.family] += 1
        if msg.target.key in ("world/state", "world/events"):
            t.hostile_states.add(hashlib.blake2b(msg.payload, digest_size=16).digest())
        if msg.target.how == "query":
            t.queries[k] = [False, False]
            self.session.get(f"{self.p}/{msg.key}", self._on_reply(k, msg),
                             payload=msg.payload or None, timeout=10.0)
            return
        for reader in msg.target.readers:
            t.sent[reader] += 1
            t.by_kind[reader, msg.target.kind] += 1
        self.session.put(f"{self.p}/{msg.key}", msg.payload, congestion_control=self.block)

    def _on_reply(self, k: int, msg: Message):
        world = "world" in msg.target.readers

        def on_reply(reply) -> None:
            refused = reply.ok is None
            if not refused and msg.target.key in ("world/join", "world/ctl"):
                kind = "join_reply" if msg.target.key == "world/join" else "ctl_reply"
                refused = not protocol.decode(kind, reply.ok.payload.to_bytes())["ok"]
            with self.tally.lock:
                entry = self.tally.queries[k]
                if not entry[0] and refused and world:
                    self.tally.world_refusals_expected += 1
                entry[0], entry[1] = True, refused

        return on_reply


def world_ctl(session, cmd: str) -> dict:
    """The world's ``ctl_reply`` to ``cmd`` (retried: a flood may delay one reply)."""
    from shoal.world.runtime.ctlclient import query

    for _ in range(10):
        reply = query(session, SIM, {"v": 1, "cmd": cmd}, timeout=5.0)
        if reply is not None:
            return reply
    raise SystemExit(f"fuzz: the world never answered ctl {cmd}")


def flood(session, tally: Tally, count: int, rate: float, seed: int, procs,
          mid: dict[str, float]) -> float:
    """Send ``count`` messages at up to ``rate`` a second; the seconds it took.

    ``mid`` gets each process's RSS after the first tenth: Zenoh sizes its buffers to the
    largest messages seen, once, so growth is measured from there to the end (flat memory)
    beside the whole flood's."""
    hostile = Hostile(np.random.default_rng(seed), N, KINDS)
    flooder = Flooder(session, hostile, tally)
    t0 = time.monotonic()
    for k in range(count):
        if k % 500 == 0:
            hostile.tick = max(1, tally.ticks[-1] if tally.ticks else 1)
            due = t0 + k / rate
            time.sleep(max(0.0, due - time.monotonic()))
            if k % 10_000 == 0:
                dead = [n for n, p in procs.items() if p.poll() is not None]
                print(f"fuzz: {k} sent, {time.monotonic() - t0:.0f} s"
                      f"{', EXITED: ' + ', '.join(dead) if dead else ''}", flush=True)
        if k == count // 10:
            mid.update({name: rss_mib(p.pid) for name, p in procs.items()})
        flooder.send(k, hostile.draw())
    return time.monotonic() - t0


@dataclass
class Result:
    """The figures of one fuzz run (see :func:`run`)."""

    count: int
    seconds: float
    tally: Tally
    before: dict[str, float]
    mid: dict[str, float]
    after: dict[str, float]
    exits: dict[str, int | None]
    alive_during: bool
    status0: dict
    status1: dict
    router: tuple[int, ...]
    analyzer: tuple[int, ...]
    analyzer_kinds: dict[str, int]
    tracebacks: list[str]
    folder: Path


def run(count: int = 100_000, rate: float = 2000.0, seed: int = 1, warmup: float = 5.0,
        folder: Path | None = None) -> Result:
    """Start the roles, flood them, stop the world, collect everything :class:`Result` holds."""
    folder = Path(folder or tempfile.mkdtemp(prefix="shoal-fuzz-"))
    folder.mkdir(parents=True, exist_ok=True)
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    procs = start_roles(endpoint, folder)
    session = None
    tally = Tally()
    try:
        wait_ready(folder, procs)
        session = net.open_session({"connect": [endpoint], "sim": SIM})
        session.declare_subscriber(keys.state(SIM), tally.on_state)
        session.declare_subscriber(keys.events(SIM), tally.on_events)
        time.sleep(warmup)
        status0 = world_ctl(session, "status")["status"]
        before = {name: rss_mib(p.pid) for name, p in procs.items()}
        mid: dict[str, float] = {}
        seconds = flood(session, tally, count, rate, seed, procs, mid)
        time.sleep(3.0)  # the last replies and counts
        alive_during = all(p.poll() is None for p in procs.values())
        after = {name: rss_mib(p.pid) for name, p in procs.items()}
        status1 = world_ctl(session, "status")["status"]
        world_ctl(session, "stop")
        exits = {}
        for name, proc in procs.items():
            try:
                exits[name] = proc.wait(60)
            except subprocess.TimeoutExpired:
                exits[name] = None
    finally:
        if session is not None:
            session.close()
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
    logs = {name: (folder / f"{name}.log").read_text(errors="replace") for name in procs}
    router = ROUTER_STOP.search(logs["router"])
    analyzer = ANALYZER_STOP.search(logs["analyzer"])
    return Result(
        count, seconds, tally, before, mid, after, exits, alive_during, status0, status1,
        tuple(int(x) for x in router.groups()) if router else (),
        (int(analyzer.group(2)), int(analyzer.group(4))) if analyzer else (),
        {k: int(v) for k, v in (p.split() for p in (analyzer.group(3) or "").split(", ") if p)}
        if analyzer else {},
        [name for name, text in logs.items() if "Traceback" in text], folder)


def checks(r: Result, rss_bound: float) -> list[tuple[str, bool, str]]:
    """``(what, held, figures)`` of each acceptance point."""
    t, s0, s1 = r.tally, r.status0, r.status1
    out = [("no crash: every process ran through the flood and exited 0, no traceback",
            r.alive_during and all(c == 0 for c in r.exits.values()) and not r.tracebacks,
            f"exits {r.exits}; tracebacks in {r.tracebacks or 'none'}")]
    out.append(("zero non-finite values in the world's states", t.non_finite == 0 and t.states > 0,
                f"{t.non_finite} in {t.states} states"))
    unanswered = sum(1 for replied, _ in t.queries.values() if not replied)
    out.append(("every query answered", unanswered == 0,
                f"{len(t.queries) - unanswered} of {len(t.queries)} "
                f"({sum(1 for _, refused in t.queries.values() if refused)} refusals)"))
    world = (s1["rejected"] - s0["rejected"]) + (s1["late_acts"] - s0["late_acts"])
    want = t.sent["world"] + t.world_refusals_expected
    out.append(("world counted every act and refused query (rejected + late)", world == want,
                f"{world} counted, {t.sent['world']} acts + {t.world_refusals_expected} "
                "refused queries sent"))
    router = sum(r.router) if r.router else -1
    out.append(("router counted every tx, state, clock (rejected + bad states + bad clocks)",
                router == t.sent["router"], f"{router} counted of {t.sent['router']} sent "
                f"{r.router}"))
    analyzer = sum(r.analyzer) if r.analyzer else -1
    kinds = ", ".join(f"{k} {r.analyzer_kinds.get(k, 0)}/{t.by_kind['analyzer', k]}"
                      for k in ("eval", "state", "events", "links"))
    out.append(("analyzer counted every eval, state, events, links (rejected + dropped)",
                analyzer == t.sent["analyzer"], f"{analyzer} counted of "
                f"{t.sent['analyzer']} sent (counted/sent: {kinds})"))
    ticks = np.array(t.ticks)
    gaps = int((np.diff(ticks) != 1).sum()) if len(ticks) > 1 else -1
    out.append(("no lockstep tick missed: no timeout, no death, states tick by tick, all alive",
                s1["lockstep_timeouts"] == 0 and not t.events["lockstep_timeout"]
                and not t.events["death"] and gaps == 0 and s1["alive"] == N,
                f"{s1['lockstep_timeouts']} timeouts, {t.events['death']} deaths, {gaps} gaps in "
                f"{len(ticks)} states, {s1['alive']}/{N} alive, ticks {s0['tick']}->{s1['tick']}"))
    grown = {name: r.after[name] - r.mid[name] for name in r.before}
    out.append((f"RSS from the first tenth of the flood to its end within {rss_bound:g} MiB for "
                "every process (MiB before -> after a tenth -> after all)",
                all(g <= rss_bound for g in grown.values()),
                ", ".join(f"{n} {r.before[n]:.0f}->{r.mid[n]:.0f}->{r.after[n]:.0f}"
                          for n in grown)))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=100_000)
    parser.add_argument("--rate", type=float, default=2000.0, help="messages a second at most")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--rss-bound", type=float, default=32.0,
                        help="MiB each process may grow over the flood (default 32)")
    parser.add_argument("--folder", type=Path, default=None)
    args = parser.parse_args(argv)
    load0 = os.getloadavg()[0]
    r = run(args.count, args.rate, args.seed, folder=args.folder)
    print(f"fuzz: {r.count} hostile messages in {r.seconds:.1f} s "
          f"({r.count / max(r.seconds, 1e-9):.0f}/s) while {N} agents ran in lockstep; load "
          f"average before {load0:.2f}, after {os.getloadavg()[0]:.2f} (2 cores, shared)")
    print("  families: " + ", ".join(f"{k} {v}" for k, v in sorted(r.tally.families.items())))
    print("  sent to each reader: " + ", ".join(f"{k} {v}" for k, v in r.tally.sent.items()))
    ok = True
    for what, held, figures in checks(r, args.rss_bound):
        ok = ok and held
        print(f"  {'ok ' if held else 'BAD'} {what}: {figures}")
    print(f"  logs in {r.folder}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
