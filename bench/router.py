"""Router link evaluations per second: every agent broadcasts one frame, every pair is evaluated.

A link evaluation is one sender–receiver pair: line of sight over the 257 × 257 heightfield,
transmission loss (+ shadowing), noise, SNR, fading, BER/PER and the keyed error draw
(the acoustic medium's ``evaluate`` + ``decide``, :mod:`shoal.router.media.acoustic`).
Optical rows: Beer–Lambert power, LOS only for pairs within optical range. The baseline,
measured in the same run on a sample of the same pairs, is the naive path:
``shoal.world.terrain.line_of_sight`` per directed pair plus one ``shoal.rng.stream``
Generator per link for the draws. The ``los`` column says which
line-of-sight kernel answered (``[channel] los_engine``: the world's ``terrain`` kernel, the
default, or the router's own).

The whole-core rows run ``RouterCore`` on a trace of every agent broadcasting a 16-byte frame
once per simulated second (dt = 10 ms): once with the timeline's prefix sums and once, as the
baseline on the same trace, with the pairwise schedule of ``tests/reference/pairwise_schedule.py``
(the router before the timeline). Each row prints simulated seconds per wall second, the CPU
time per tick and the wall milliseconds per tick of each stage (tx decode and checks, link
evaluation, the interference timeline, decide, rx messages and tallies, the rest), and whether
the timeline path decided exactly as the pairwise one (``same``: links, outcomes, rx arrivals).

    .venv/bin/python bench/router.py [--agents 10 100 1000] [--repeat 3] [--seconds 2]
                                     [--core-only] [--no-pairwise] [--threads K]

Line of sight and the interference queries run in chunks on up to ``--threads`` threads, and a
tick's new frames are evaluated on a worker thread while the due receptions are decided
(:mod:`shoal.router.parallel`); the pairwise baseline shares the line of sight (the same
evaluation) but evaluates and decides one after the other.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from shoal.rng import stream
from shoal.router import keyed, links, parallel
from shoal.router.los import ENGINES, LineOfSight
from shoal.router.media import Surroundings
from shoal.router.media import acoustic as ac
from shoal.router.media import optical as op
from shoal.router.sound import SoundSpeed
from shoal.world.terrain import line_of_sight, random_terrain

SIZE_M = 1000.0


def scene(n: int, rng: np.random.Generator, terrain) -> np.ndarray:
    xy = rng.uniform(0.0, SIZE_M, (n, 2))
    z = terrain.height_at(xy) + rng.uniform(1.0, 10.0, n)
    return np.column_stack([xy, z])


def broadcast(n: int, round_: int) -> links.Transmissions:
    return links.Transmissions(
        src=np.arange(n), frame=np.full(n, round_), dst=np.full(n, -1),
        bits=np.full(n, 8 * 32 + 32), start_s=np.zeros(n),
    )  # fmt: skip


def best_of(repeat: int, fn) -> float:
    times = []
    for r in range(repeat):
        t = time.perf_counter()
        fn(r)
        times.append(time.perf_counter() - t)
    return min(times)


def naive_per_link_s(terrain, pos: np.ndarray, pairs: int, rng: np.random.Generator) -> float:
    n = pos.shape[0]
    i = rng.integers(0, n, pairs)
    j = (i + rng.integers(1, n, pairs)) % n
    line_of_sight(terrain, pos[i[:2]], pos[j[:2]], step=1.0)  # compile outside the timing
    t = time.perf_counter()
    line_of_sight(terrain, pos[i], pos[j], step=1.0)
    for k in range(pairs):
        g = stream(1, "router", int(i[k]), int(j[k]), 0)
        g.random(3)
    return (time.perf_counter() - t) / pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[10, 100, 1000])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=2.0,
                        help="simulated seconds of the whole-core rows (default 2)")
    parser.add_argument("--no-pairwise", dest="pairwise", action="store_false",
                        help="skip the pairwise baseline rows of the whole core")
    parser.add_argument("--core-only", action="store_true",
                        help="only the whole-core rows (skip the link-evaluation table)")
    parser.add_argument("--moving", action="store_true",
                        help="every agent drifts 1 m/s in its own direction in the whole-core "
                             "rows, so no line-of-sight answer can be kept between ticks "
                             "(default: the agents keep still, as seabed nodes do)")
    parser.add_argument("--threads", type=int, default=None,
                        help="threads the router's passes may use (SHOAL_ROUTER_THREADS; "
                             "default: the cores this process may run on)")
    args = parser.parse_args()
    if args.threads is not None:
        if args.threads < 1:
            parser.error(f"--threads: expected at least 1, got {args.threads}")
        os.environ["SHOAL_ROUTER_THREADS"] = str(args.threads)
    rng = np.random.default_rng(7)
    terrain = random_terrain(257, SIZE_M, SIZE_M, 0.6, stream(7, "terrain"), depth=30, relief=20)
    engines = {e: LineOfSight.from_terrain(terrain, step=1.0, engine=e) for e in ENGINES}
    acoustic = ac.AcousticConfig(rician_k=4.0)
    optical = op.OpticalConfig(attenuation_per_m=0.15)
    sound = SoundSpeed.fixed(1500.0)
    word = keyed.seed_word(1)
    print(f"terrain 257 x 257 over {SIZE_M:.0f} m x {SIZE_M:.0f} m, agents 1-10 m above the seabed")
    print(f"{'agents':>7} {'medium':>8} {'los':>8} {'links':>9} {'visible':>8} {'seconds':>8} "
          f"{'links/s':>11} {'naive/s':>9} {'ratio':>6}")  # fmt: skip
    for n in [] if args.core_only else args.agents:
        pos = scene(n, rng, terrain)
        alive = np.ones(n, dtype=bool)
        naive = naive_per_link_s(terrain, pos, min(2000, n * (n - 1)), rng)
        for engine, los in engines.items():
            los.clear(pos[:2], pos[1:3])  # compile / load the kernel outside the timing
            out: dict[str, links.Receptions] = {}

            def run_acoustic(r: int, n=n, pos=pos, alive=alive, out=out, los=los) -> None:
                batch = links.Candidates.of(broadcast(n, r), pos, alive, word)
                rec = ac.evaluate(acoustic, Surroundings(los, sound, word, 1), batch)
                ac.decide(acoustic, rec)
                out["acoustic"] = rec

            def run_optical(r: int, n=n, pos=pos, alive=alive, out=out, los=los) -> None:
                batch = links.Candidates.of(broadcast(n, r), pos, alive, word)
                rec = op.evaluate(optical, Surroundings(los, sound, word, 1), batch)
                op.decide(optical, rec)
                out["optical"] = rec

            for medium, fn in (("acoustic", run_acoustic), ("optical", run_optical)):
                seconds = best_of(args.repeat, fn)
                rec = out[medium]
                rate = rec.size / seconds
                print(f"{n:>7} {medium:>8} {engine:>8} {rec.size:>9} {rec.clear.mean():>8.3f} "
                      f"{seconds:>8.4f} {rate:>11.0f} {1 / naive:>9.0f} {rate * naive:>6.0f}",
                      flush=True)  # fmt: skip
    print(f"\nwhole router core, every agent broadcasting 1 frame/s (16 bytes), dt = 10 ms, "
          f"{args.seconds:g} simulated s, agents {'drifting 1 m/s' if args.moving else 'still'}, "
          f"{parallel.threads()} thread(s); load average "
          f"{os.getloadavg()[0]:.1f}")
    print("evaluate runs on a worker thread beside the decisions when a tick's frames are many "
          "(its time overlaps the other stages; 'other' is the rest of the main thread's)")
    print(f"{'agents':>7} {'path':>9} {'sim s/wall s':>12} {'links':>9} {'rx':>6} "
          f"{'links/s':>9} {'ratio':>6} {'same':>5} {'cpu ms':>7} {'main':>6}  wall ms per tick: "
          + " ".join(f"{s[:6]:>6}" for s in STAGES))
    warm = broadcast_trace(10, terrain, rng, 0.5)  # compile (or load) the kernels untimed
    pipeline(warm, terrain, pairwise=False)
    pipeline(warm, terrain, pairwise=True)
    for n in args.agents:
        trace = broadcast_trace(n, terrain, rng, args.seconds, moving=args.moving)
        fast = pipeline(trace, terrain, pairwise=False)
        slow = pipeline(trace, terrain, pairwise=True) if args.pairwise else None
        for row in (fast, slow):
            if row is None:
                continue
            ratio = f"{row['rate'] / slow['rate']:>6.2f}" if slow else f"{'-':>6}"
            same = ("-" if slow is None or row is slow else
                    "yes" if row["decided"] == slow["decided"] else "NO")
            print(f"{n:>7} {row['path']:>9} {row['rate']:>12.2f} {row['links']:>9} "
                  f"{row['rx']:>6} {row['links'] / row['wall']:>9.0f} {ratio} {same:>5} "
                  f"{row['cpu_ms']:>7.2f} {row['main_ms']:>6.2f}  {'':11}"
                  + " ".join(f"{row['stages'][s]:>6.2f}" for s in STAGES), flush=True)
    print(f"load average at the end {os.getloadavg()[0]:.1f} (2 cores): figures under load are "
          "no speed claim; the ratio is to the pairwise path on the same trace, same run "
          "('same': every decision's link and outcome and every rx arrival equal to its); "
          "cpu ms is the process's CPU time per tick and main its main thread's (less disturbed "
          "by load than wall time: on 2 free cores a tick's wall time is at least main and at "
          "least half of cpu ms)")


STAGES = ("tx", "evaluate", "interference", "decide", "deliver", "other")


def broadcast_trace(n: int, terrain, rng: np.random.Generator, seconds: float, *,
                    moving: bool = False):
    """Positions per tick and the tx payloads per tick: every agent once a simulated second.

    ``moving``: every agent drifts 1 m/s horizontally in a direction of its own.
    """
    import msgpack

    pos = scene(n, rng, terrain)
    ticks = int(seconds / 0.01)
    positions = [pos] * ticks
    if moving:
        heading = rng.uniform(0.0, 2.0 * np.pi, n)
        drift = np.column_stack([np.cos(heading), np.sin(heading), np.zeros(n)]) * 0.01
        positions = [pos + t * drift for t in range(ticks)]
    payloads = [[] for _ in range(ticks)]
    for src in range(n):
        for t in range(src * 100 // n, ticks, 100):
            payloads[t].append((src, msgpack.packb({
                "v": 1, "id": src, "frame": t // 100, "medium": "acoustic", "dst": -1,
                "data": bytes(16), "tick": t})))  # fmt: skip
    return positions, payloads


class _Clock:
    """Wall time per stage, added up by wrapping the stage's callables.

    ``aside`` is the part spent on the router's worker thread (a tick's new frames are
    evaluated there while the due receptions are decided), which overlaps the other stages.
    """

    def __init__(self) -> None:
        self.spent = dict.fromkeys(STAGES, 0.0)
        self.aside = 0.0

    def wrap(self, stage: str, fn):
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent[stage] += time.perf_counter() - t
                if threading.current_thread() is not threading.main_thread():
                    self.aside += time.perf_counter() - t
        return timed


def pipeline(trace, terrain, *, pairwise: bool) -> dict:
    """The whole router core (decode, batch, evaluate, interference, decide, rx messages).

    ``pairwise``: with the schedule that sums interference pairwise
    (``tests/reference/pairwise_schedule.py``, the router before the timeline) as the baseline.
    """
    from shoal import protocol
    from shoal.router.config import ChannelConfig
    from shoal.router.core import RouterCore

    positions, payloads = trace
    n = positions[0].shape[0]
    core = RouterCore(ChannelConfig.from_config({"model": "acoustic"}, where="bench"), seed=1,
                      los=LineOfSight.from_terrain(terrain))
    core.on_clock({"dt": 0.01})
    clock = _Clock()
    for medium, sched in list(core.schedules.items()):
        if pairwise:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
            from reference.pairwise_schedule import PairwiseSchedule

            sched = core.schedules[medium] = PairwiseSchedule(
                sched.bit_rate, sched.evaluate, sched.decide, interference=sched.interference,
                half_duplex=sched.half_duplex, longest_s=sched.longest_s)  # fmt: skip
        else:
            for name in ("add", "advance", "overlap", "forget"):
                setattr(sched.heard, name, clock.wrap("interference", getattr(sched.heard, name)))
        sched.evaluate = clock.wrap("evaluate", sched.evaluate)
        sched.decide = clock.wrap("decide", sched.decide)
    core._deliver = clock.wrap("deliver", core._deliver)
    on_tx = clock.wrap("tx", core.on_tx)
    packed = {id(p): protocol.pack_array(p, "<f8") for p in positions}  # untimed
    alive = protocol.pack_array(np.ones(n), "u1")
    rx = 0
    decided = hashlib.blake2b()  # every decision's link and outcome, every rx's arrival
    start, cpu, main = time.perf_counter(), time.process_time(), time.thread_time()
    for t, sends in enumerate(payloads):
        out = core.on_state({"tick": t, "time": t * 0.01, "n": n, "pos": packed[id(positions[t])],
                             "alive": alive})
        rx += len(out.rx)
        if out.links is not None:
            for k in ("src", "dst", "delivered"):
                decided.update(out.links[k])
        decided.update(repr([(r, m["src"], m["frame"], m["time"]) for r, m in out.rx]).encode())
        for src, payload in sends:
            on_tx(f"b/tx/{src}", src, payload)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    main = time.thread_time() - main
    ticks = len(payloads)
    stages = {k: 1e3 * v / ticks for k, v in clock.spent.items()}
    stages["other"] = 1e3 * (wall - sum(clock.spent.values()) + clock.aside) / ticks
    if pairwise:
        stages = dict.fromkeys(STAGES, float("nan")) | {"other": 1e3 * wall / ticks}
    return {"path": "pairwise" if pairwise else "timeline", "rate": ticks * 0.01 / wall,
            "wall": wall, "cpu_ms": 1e3 * cpu / ticks,
            "main_ms": 1e3 * main / ticks, "rx": rx, "stages": stages,
            "links": int(core.tally.table()[2].sum()), "decided": decided.hexdigest()}


if __name__ == "__main__":
    main()
