"""Interference by prefix sums decides exactly as the pairwise sums did, on a recorded trace.

:mod:`shoal.router.timeline` replaces the pairwise interval sums of the router's schedule;
``tests/reference/pairwise_schedule.py`` keeps the pairwise schedule. A trace of a swarm
broadcasting and unicasting (frames on time and frames later than the settle delay, moving
agents, deaths) drives two router cores, one with each, and every decision must agree:
outcome, receiver, time, and the SINR to rounding.
"""

import msgpack
import numpy as np
import pytest
from reference.intervals import overlap_sums_numpy
from reference.pairwise_schedule import PairwiseSchedule

from shoal import protocol
from shoal.rng import stream
from shoal.router import links, openqueue, parallel
from shoal.router.config import ChannelConfig
from shoal.router.core import RouterCore
from shoal.router.los import LineOfSight
from shoal.router.schedule import _decision_order
from shoal.router.timeline import Timeline
from shoal.world.terrain import random_terrain


def test_timeline_sums_equal_the_pairwise_definition_as_intervals_arrive():
    rng = np.random.default_rng(11)
    tl = Timeline()
    seen = {k: [] for k in ("node", "start", "end", "w", "id", "late")}
    now, ident, checked = 0.0, 0, 0
    for _ in range(700):
        k = int(rng.integers(0, 30))
        sent = now + 0.01 if rng.random() > 0.05 else now - rng.uniform(0, 1)  # some late
        start = np.round(sent + rng.uniform(0, 0.7, k), 3)  # ties and touching intervals
        end = start + rng.choice([0.0, 1e-10, 0.1, 0.16, 0.5], k)  # zero-length ones too
        node, w = rng.integers(0, 12, k), 10 ** rng.uniform(-5, 6, k)
        ids = np.arange(ident, ident + k)
        ident += k
        late = tl.add(node, start, end, w, ids)
        for key, v in zip(seen, (node, start, end, w, ids, late), strict=True):
            seen[key].append(v)
        now += 0.01
        tl.advance(now)
        a = {key: np.concatenate(v) for key, v in seen.items()}
        q = np.flatnonzero((a["end"] <= now) & (a["end"] > now - 0.01))
        got = tl.overlap(a["node"][q], a["start"][q], a["end"][q], a["id"][q],
                         np.where(a["late"][q], 0.0, a["w"][q]))
        want = overlap_sums_numpy(a["node"], a["start"], a["end"], a["w"], a["id"],
                                  a["node"][q], a["start"][q], a["end"][q], a["id"][q])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        checked += q.size
        tl.forget(now - 3.0)  # older than any query still to come
    assert checked > 3000
    assert tl.runs.size < 600  # runs before the horizon were dropped



def test_timeline_sums_at_crowded_receivers():
    """Hundreds of a receiver's intervals in one run: more than a query gathers in its buffers."""
    rng = np.random.default_rng(12)
    tl = Timeline()
    seen = {k: [] for k in ("node", "start", "end", "w", "id")}
    now, ident, checked = 0.0, 0, 0
    for _ in range(60):
        k = int(rng.integers(100, 400))
        start = now + 0.01 + rng.uniform(0, 0.01, k)  # all in the next run, at 3 nodes
        end = start + rng.uniform(0.02, 0.2, k)
        node, w = rng.integers(0, 3, k), 10 ** rng.uniform(-5, 6, k)
        ids = np.arange(ident, ident + k)
        ident += k
        assert not tl.add(node, start, end, w, ids).any()
        for key, v in zip(seen, (node, start, end, w, ids), strict=True):
            seen[key].append(v)
        now += 0.01
        tl.advance(now)
        a = {key: np.concatenate(v) for key, v in seen.items()}
        q = np.flatnonzero((a["end"] <= now) & (a["end"] > now - 0.01))
        got = tl.overlap(a["node"][q], a["start"][q], a["end"][q], a["id"][q], a["w"][q])
        want = overlap_sums_numpy(a["node"], a["start"], a["end"], a["w"], a["id"],
                                  a["node"][q], a["start"][q], a["end"][q], a["id"][q])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        checked += q.size
    assert checked > 3000


N, DT, TICKS = 150, 0.01, 400


def _trace(seed: int):
    """Per tick: positions, alive flags and the tx payloads that reach the router."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, 1000, (N, 2)), rng.uniform(-28, -12, N)])
    vel = rng.normal(0, 1.0, (N, 3)) * [1, 1, 0]
    vel[rng.random(N) < 0.5] = 0.0  # half keep still: their line of sight is kept, not retested
    alive = np.ones(N, bool)
    ticks = []
    for t in range(TICKS):
        pos = pos + vel * DT
        if t == 200:
            alive[rng.choice(N, 10, replace=False)] = False
        sends = []
        for src in np.flatnonzero(rng.random(N) < 0.004):  # ~0.4 frames per agent per second
            dst = -1 if rng.random() < 0.7 else int(rng.integers(0, N))
            if dst == src:
                dst = -1
            tick = t if rng.random() > 0.05 else max(t - int(rng.integers(2, 40)), 0)  # late
            data = bytes(rng.integers(0, 256, int(rng.integers(1, 16)), dtype=np.uint8))
            sends.append((int(src), msgpack.packb({
                "v": 1, "id": int(src), "frame": t, "medium": "acoustic", "dst": dst,
                "data": data, "tick": tick})))  # fmt: skip
        ticks.append((pos.copy(), alive.copy(), sends))
    return ticks


def _run(trace, los, pairwise: bool):
    core = RouterCore(ChannelConfig.from_config({"model": "acoustic", "acoustic": {
        "rician_k": 4.0, "threshold_db": 0.0}}, where="test"), seed=5, los=los)  # fmt: skip
    core.on_clock({"dt": DT})
    if pairwise:
        core.around.sight.max_agents = 0  # every pair's line of sight tested afresh
        for medium, s in core.schedules.items():
            core.schedules[medium] = PairwiseSchedule(
                s.bit_rate, s.evaluate, s.decide, interference=s.interference,
                half_duplex=s.half_duplex, longest_s=s.longest_s)  # fmt: skip
    decided, rx, late = [], [], 0
    for t, (pos, alive, sends) in enumerate(trace):
        out = core.on_state({"tick": t, "time": t * DT, "n": N,
                             "pos": protocol.pack_array(pos, "<f8"),
                             "alive": protocol.pack_array(alive.astype(np.uint8), "u1")})
        if out.links is not None:
            decided.append({k: protocol.unpack_array(out.links[k], d, (-1,), k) for k, d in
                            (("src", "<i4"), ("dst", "<i4"), ("snr_db", "<f8"),
                             ("delivered", "u1"))})  # fmt: skip
        rx += [(r, m["src"], m["frame"], m["data"], m["time"], m["corrupted"]) for r, m in out.rx]
        for src, payload in sends:
            core.on_tx(f"t/tx/{src}", src, payload)
        if not pairwise:
            late = max(late, core.schedules["acoustic"].heard.late.size)
    assert pairwise or late > 0  # some frames came too late for the runs: summed pairwise
    sight = core.around.sight  # the still agents' pairs were answered from the table
    assert sight.tested > 0 and (sight.reused == 0 if pairwise else sight.reused > 1000)
    return decided, rx, core.tally.table()


@pytest.fixture(scope="module")
def runs():
    terrain = random_terrain(65, 1000.0, 1000.0, 0.6, stream(3, "terrain"), depth=30, relief=20)
    los = LineOfSight.from_terrain(terrain)
    trace = _trace(8)
    return _run(trace, los, pairwise=False), _run(trace, los, pairwise=True)


@pytest.fixture
def on_threads(monkeypatch):
    """Every pass chunked on threads and every tick's frames evaluated (and their open block
    sorted) beside the decisions, as at 1000 agents."""
    monkeypatch.setenv("SHOAL_ROUTER_THREADS", "3")
    monkeypatch.setattr(parallel, "MIN_CHUNK", 8)
    monkeypatch.setattr(openqueue.OpenReceptions, "MERGE_BELOW", 1)


def test_prefix_sums_decide_every_reception_as_the_pairwise_sums(runs):
    (fast, fast_rx, fast_tally), (slow, slow_rx, slow_tally) = runs
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow, strict=True):
        for k in ("src", "dst", "delivered"):
            assert np.array_equal(a[k], b[k])
        np.testing.assert_allclose(a["snr_db"], b["snr_db"], rtol=1e-9, atol=1e-9)
    assert fast_rx == slow_rx  # same frames, same payload bits, same arrival times
    for x, y in zip(fast_tally, slow_tally, strict=True):
        assert np.array_equal(x, y)
    # the trace exercises what the sums decide: every loss to interference or half-duplex
    counts = dict(zip(links.OUTCOMES, fast_tally[2].sum(axis=0).tolist(), strict=True))
    assert counts["delivered"] > 300 and counts["below_threshold"] > 1000
    assert counts["half_duplex"] > 100 and counts["bit_errors"] > 50
    assert counts["receiver_dead"] > 0


def test_prefix_sum_decisions_repeat_exactly(runs):
    terrain = random_terrain(65, 1000.0, 1000.0, 0.6, stream(3, "terrain"), depth=30, relief=20)
    again, again_rx, _ = _run(_trace(8), LineOfSight.from_terrain(terrain), pairwise=False)
    first, first_rx, _ = runs[0]
    assert first_rx == again_rx
    for a, b in zip(first, again, strict=True):
        assert all(np.array_equal(a[k], b[k]) for k in a)


def test_decisions_are_ordered_as_lexsort_orders_them():
    """Ties of end (two agents sending to each other in one tick) are sorted by the other keys."""
    rng = np.random.default_rng(1)
    for _ in range(500):
        n = int(rng.integers(1, 60))
        d = links.Receptions(*(np.zeros(n, np.int64),) * 13)
        d.end_s = rng.integers(0, 8, n) * 0.1
        d.dst, d.src, d.frame = (rng.integers(0, 4, n) for _ in range(3))
        want = np.lexsort((d.frame, d.src, d.dst, d.end_s))
        assert np.array_equal(_decision_order(d), want)


def test_threads_and_the_worker_decide_as_one_thread(runs, on_threads):
    terrain = random_terrain(65, 1000.0, 1000.0, 0.6, stream(3, "terrain"), depth=30, relief=20)
    threaded, threaded_rx, tally = _run(_trace(8), LineOfSight.from_terrain(terrain), False)
    first, first_rx, first_tally = runs[0]
    assert threaded_rx == first_rx
    for a, b in zip(first, threaded, strict=True):
        assert all(np.array_equal(a[k], b[k]) for k in a)
    assert all(np.array_equal(x, y) for x, y in zip(tally, first_tally, strict=True))


def _run_late(trace, los, settle: int, delay_seed: int | None):
    """The rx of a core deciding ``settle`` ticks late, each on-time frame reaching it up to
    ``settle`` ticks after its tick's state (``None``: every frame at once)."""
    rng = np.random.default_rng(delay_seed)
    core = RouterCore(ChannelConfig.from_config({"model": "acoustic", "settle_ticks": settle,
                                                 "acoustic": {"rician_k": 4.0}}, where="test"),
                      seed=5, los=los)
    core.on_clock({"dt": DT})
    rx, pending = [], []
    for t, (pos, alive, sends) in enumerate(trace):
        out = core.on_state({"tick": t, "time": t * DT, "n": N,
                             "pos": protocol.pack_array(pos, "<f8"),
                             "alive": protocol.pack_array(alive.astype(np.uint8), "u1")})
        rx += [(r, m["src"], m["frame"], m["time"], m["corrupted"]) for r, m in out.rx]
        for src, payload in sends:
            on_time = msgpack.unpackb(payload)["tick"] == t
            lag = int(rng.integers(0, settle + 1)) if on_time and delay_seed is not None else 0
            pending.append((t + lag, src, payload))
        for due, src, payload in sorted(pending, key=lambda p: p[0]):
            if due <= t:
                core.on_tx(f"t/tx/{src}", src, payload)
        pending = [p for p in pending if p[0] > t]
    return sorted(rx)


def test_frames_up_to_settle_ticks_late_are_decided_as_if_on_time():
    """Across hosts a frame may reach the router after later states: within ``[channel]
    settle_ticks`` the decisions do not depend on that timing (docs/router.md, Determinism)."""
    terrain = random_terrain(65, 1000.0, 1000.0, 0.6, stream(3, "terrain"), depth=30, relief=20)
    los = LineOfSight.from_terrain(terrain)
    trace = _trace(8)
    on_time = _run_late(trace, los, 3, None)
    assert len(on_time) > 300
    assert _run_late(trace, los, 3, 1) == on_time
