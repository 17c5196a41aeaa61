"""Link evaluation and scheduling: loss grows with distance, interference, half-duplex, order."""

import numpy as np
import pytest

from shoal.router import keyed, links
from shoal.router.corrupt import error_count, flip_bits
from shoal.router.los import LineOfSight
from shoal.router.media import Surroundings
from shoal.router.media import acoustic as ac
from shoal.router.media import optical as op
from shoal.router.media.acoustic import AcousticConfig
from shoal.router.media.optical import OpticalConfig
from shoal.router.schedule import MediumSchedule
from shoal.router.sound import SoundSpeed
from shoal.world.terrain import Terrain

WORD = keyed.seed_word(11)


def around(los, sound=None):
    return Surroundings(los, sound or SoundSpeed.fixed(1500.0), WORD, 11)


def receptions(medium, cfg, los, tx, pos, alive):
    """``medium.evaluate`` of the batch ``tx`` sent from ``pos``, as the router's core calls it."""
    return medium.evaluate(cfg, around(los), links.Candidates.of(tx, pos, alive, WORD))


def flat(size=8000.0, depth=-200.0):
    return LineOfSight.from_terrain(
        Terrain(heights=np.full((9, 9), depth), origin=(0.0, 0.0), spacing=(size / 8, size / 8))
    )


def ridge():
    x = np.linspace(0.0, 100.0, 101)
    heights = np.tile(np.where(np.abs(x - 50.0) < 3.0, -5.0, -30.0), (51, 1))
    return LineOfSight.from_terrain(Terrain(heights=heights, origin=(0, 0), spacing=(1.0, 1.0)))


def one_to_many(distances, frames=1):
    """Agent 0 at the origin, receivers along x at ``distances``; ``frames`` broadcasts."""
    pos = np.zeros((len(distances) + 1, 3))
    pos[:, 2] = -50.0
    pos[1:, 0] = distances
    tx = links.Transmissions(
        src=np.zeros(frames, np.int64), frame=np.arange(frames), dst=np.full(frames, -1),
        bits=np.full(frames, 288), start_s=np.zeros(frames),
    )  # fmt: skip
    return pos, tx


def per_at(cfg, rec):
    sinr = rec.snr_db
    return np.where(
        sinr < cfg.threshold_db,
        1.0,
        1 - (1 - ac.ber_of(cfg, sinr)) ** rec.bits,
    )


def test_per_rises_with_distance_and_falls_with_source_level():
    d = np.linspace(500.0, 12000.0, 60)
    pos, tx = one_to_many(d)
    alive = np.ones(pos.shape[0], bool)
    pers = []
    for sl in (160.0, 170.0, 180.0):
        cfg = AcousticConfig(source_level_db=sl, threshold_db=-100.0)
        rec = receptions(ac, cfg, flat(), tx, pos, alive)
        per = per_at(cfg, rec)[np.argsort(rec.distance_m)]
        assert np.all(np.diff(per) >= 0) and per[0] < 1e-6 and per[-1] > 0.99
        pers.append(per)
    assert np.all(pers[0] >= pers[1]) and np.all(pers[1] >= pers[2])
    assert np.any(pers[0] > pers[1] + 0.1)


def test_graded_loss_matches_per_statistically():
    # many frames at a distance where PER is about one half: the delivered share follows PER
    cfg = AcousticConfig(threshold_db=-100.0)
    dist = np.linspace(4000, 9000, 200)
    pos, _ = one_to_many(dist)
    rec0 = receptions(ac, cfg, flat(), one_to_many(dist)[1], pos, np.ones(pos.shape[0], bool))
    target = np.argmin(np.abs(per_at(cfg, rec0) - 0.5))
    pos, tx = one_to_many([dist[target]], frames=4000)
    rec = receptions(ac, cfg, flat(), tx, pos, np.ones(2, bool))
    outcome, _ = ac.decide(cfg, rec)
    per = per_at(cfg, rec)[0]
    lost = np.mean(outcome == links.BIT_ERRORS)
    assert 0.2 < per < 0.8
    assert lost == pytest.approx(per, abs=0.04)


def test_fading_grades_threshold_losses():
    pos, tx = one_to_many([3000.0], frames=2000)
    base = AcousticConfig()
    rec = receptions(ac, base, flat(), tx, pos, np.ones(2, bool))
    threshold = float(rec.snr_db[0])  # at the mean SNR: fading decides
    faded = AcousticConfig(rician_k=2.0, threshold_db=threshold)
    outcome, sinr = ac.decide(faded, rec)
    share = np.mean(outcome == links.BELOW_THRESHOLD)
    assert 0.3 < share < 0.8
    assert np.std(sinr) > 1.0


def test_delay_and_duration():
    pos, tx = one_to_many([3000.0])
    cfg = AcousticConfig(bit_rate=1000.0)
    rec = receptions(ac, cfg, flat(), tx, pos, np.ones(2, bool))
    assert rec.start_s[0] == pytest.approx(2.0)
    assert rec.end_s[0] - rec.start_s[0] == pytest.approx(288 / 1000.0)


def test_gsw_profile_travel_time_between_fixed_bounds():
    speed = SoundSpeed.profile(lambda z: 1480.0 + 0.1 * z, 200.0)  # slower with depth
    t = speed.travel_time_s(np.array([100.0, 100.0]), np.array([-10.0, -10.0]),
                            np.array([-10.0, -110.0]))
    assert t[0] == pytest.approx(100.0 / 1479.0, rel=1e-6)
    assert 100.0 / 1479.0 < t[1] < 100.0 / 1469.0


def test_ridge_blocks_optical_and_shadows_acoustic():
    los = ridge()
    pos = np.array([[40.0, 25.0, -25.0], [60.0, 25.0, -25.0], [40.0, 45.0, -2.0],
                    [60.0, 45.0, -2.0]])
    alive = np.ones(4, bool)
    tx = links.Transmissions(np.array([0, 2]), np.array([0, 0]), np.array([1, 3]),
                             np.array([288, 288]), np.zeros(2))
    ocfg = OpticalConfig()
    orec = receptions(op, ocfg, los, tx, pos, alive)
    pick = orec.addressed
    oout, _ = op.decide(ocfg, orec.take(np.flatnonzero(pick)))
    assert list(oout) == [links.NO_LINE_OF_SIGHT, links.DELIVERED]
    acfg = AcousticConfig(shadowing_db=25.0)
    arec = receptions(ac, acfg, los, tx, pos, alive)
    arec = arec.take(np.flatnonzero(arec.addressed))
    assert list(arec.clear) == [False, True]
    assert arec.snr_db[1] - arec.snr_db[0] == pytest.approx(25.0)
    aout, _ = ac.decide(acfg, arec)
    assert list(aout) == [links.DELIVERED, links.DELIVERED]


def schedule(cfg, los, **kw):
    def evaluate(tx, pos, alive):
        return receptions(ac, cfg, los, tx, pos, alive)

    def decide(rec, interference):
        return ac.decide(cfg, rec, interference)

    opts = dict(interference=cfg.interference, half_duplex=cfg.half_duplex, longest_s=1.0)
    opts.update(kw)
    return MediumSchedule(cfg.bit_rate, evaluate, decide, **opts)


def test_interferer_lowers_delivery():
    # 0 -> 1 at 3 km; agent 2, 3 km beyond 1, sends at the same time (same arrival)
    pos = np.array([[0.0, 0, -50], [3000.0, 0, -50], [6000.0, 0, -50]])
    alive = np.ones(3, bool)
    cfg = AcousticConfig(threshold_db=5.0)
    results = {}
    for label, senders in (("alone", [0]), ("jammed", [0, 2])):
        s = schedule(cfg, flat())
        n = len(senders)
        s.transmit(links.Transmissions(np.array(senders), np.zeros(n, np.int64),
                                       np.array([1] * n), np.full(n, 288), np.zeros(n)),
                   pos, alive)
        d = s.settle(10.0)
        results[label] = d
    alone = results["alone"]
    jammed = results["jammed"]
    mine = jammed.src == 0
    assert alone.outcome[0] == links.DELIVERED
    assert jammed.snr_db[mine][0] < alone.snr_db[0] - 5.0
    assert jammed.outcome[mine][0] == links.BELOW_THRESHOLD
    # frames apart in time do not interfere
    s = schedule(cfg, flat())
    s.transmit(links.Transmissions(np.array([0, 2]), np.zeros(2, np.int64), np.array([1, 1]),
                                   np.full(2, 288), np.array([0.0, 5.0])), pos, alive)
    d = s.settle(20.0)
    assert list(d.outcome) == [links.DELIVERED, links.DELIVERED]


def test_half_duplex_and_modem_queue():
    pos = np.array([[0.0, 0, -50], [1500.0, 0, -50]])
    alive = np.ones(2, bool)
    cfg = AcousticConfig(bit_rate=100.0)  # 288 bits -> 2.88 s on the air
    s = schedule(cfg, flat())
    # 1 transmits (2 .. 4.88 s) while 0's frame arrives (1 .. 3.88 s): 1 hears nothing;
    # 1's frame reaches 0 (3 .. 5.88 s) after 0 stopped sending (2.88 s): 0 hears it
    s.transmit(links.Transmissions(np.array([0, 1]), np.array([0, 0]), np.array([1, 0]),
                                   np.full(2, 288), np.array([0.0, 2.0])), pos, alive)
    d = s.settle(100.0)
    assert list(zip(d.src.tolist(), d.outcome.tolist(), strict=True)) == [
        (0, links.HALF_DUPLEX), (1, links.DELIVERED)]  # fmt: skip
    # two frames from the same modem queue one after the other
    s = schedule(cfg, flat(), half_duplex=False, interference=False)
    s.transmit(links.Transmissions(np.array([0, 0]), np.array([0, 1]), np.array([1, 1]),
                                   np.full(2, 288), np.zeros(2)), pos, alive)
    d = s.settle(100.0)
    assert d.time_sent.tolist() == pytest.approx([0.0, 2.88])
    assert d.time.tolist() == pytest.approx([1.0 + 2.88, 1.0 + 5.76])


def test_settle_waits_for_the_last_bit_and_is_order_independent():
    rng = np.random.default_rng(4)
    pos = np.column_stack([rng.uniform(0, 6000, (12, 2)), np.full(12, -60.0)])
    alive = np.ones(12, bool)
    cfg = AcousticConfig(rician_k=3.0, threshold_db=3.0)
    frames = links.Transmissions(
        src=rng.integers(0, 12, 30), frame=np.arange(30), dst=rng.integers(-1, 12, 30),
        bits=np.full(30, 288), start_s=np.sort(rng.uniform(0, 4, 30)),
    )  # fmt: skip

    def run(batches, settle_times):
        s = schedule(cfg, flat())
        out = []
        for idx in batches:
            s.transmit(links.Transmissions(*(getattr(frames, f)[idx] for f in
                       ("src", "frame", "dst", "bits", "start_s"))), pos, alive)
        for t in settle_times:
            d = s.settle(t)
            assert np.all(d.time <= t)
            out += list(zip(d.src.tolist(), d.dst.tolist(), d.frame.tolist(),
                            d.outcome.tolist(), np.round(d.snr_db, 9).tolist(), strict=True))
        return sorted(out)

    all_at_once = run([np.arange(30)], [100.0])
    one_by_one = run([np.array([k]) for k in range(30)], np.arange(0.5, 100, 0.5))
    assert all_at_once == one_by_one
    assert len({o[3] for o in all_at_once}) > 1  # a mix of outcomes


def test_corruption_flips_bits_deterministically():
    data = bytes(range(64))
    a = flip_bits(data, 32, 0.01, 1, 2, 3, 4)
    assert a == flip_bits(data, 32, 0.01, 1, 2, 3, 4)
    assert len(a) == len(data)
    assert error_count(10_000, 1e-6, 0.5) == 1
    assert 40 < error_count(100, 0.5, 0.5) < 60


def test_core_holds_a_frame_until_its_tick_and_stamps_that_tick():
    import msgpack

    from shoal import protocol
    from shoal.router.config import ChannelConfig
    from shoal.router.core import RouterCore

    core = RouterCore(ChannelConfig.from_config({"model": "acoustic"}, where="w"), seed=1,
                      los=flat())
    pos = np.array([[0.0, 0, -50], [1500.0, 0, -50]])

    def state(t):
        return {"tick": t, "time": t * 0.5, "n": 2, "pos": protocol.pack_array(pos, "<f8"),
                "alive": protocol.pack_array(np.ones(2), "u1")}

    tx = msgpack.packb({"v": 1, "id": 0, "frame": 3, "medium": "acoustic", "dst": 1,
                        "data": b"abc", "tick": 4})
    assert core.on_tx("s/tx/0", 0, tx).rx == []  # before any state: kept
    rx = []
    for t in range(12):
        rx += core.on_state(state(t)).rx
    (got,) = rx
    assert got[1]["time_sent"] == 2.0  # tick 4, not the tick at which it arrived
    assert got[1]["time"] == pytest.approx(2.0 + 1.0 + (32 + 24) / 1000.0)


def test_sound_speed_defaults_to_the_water_columns_harmonic_mean_along_the_path():
    from types import SimpleNamespace

    from scipy.integrate import quad

    from shoal.router.config import ChannelConfig
    from shoal.router.process import sound_speed_for
    from shoal.world.water import WaterModel

    scenario = SimpleNamespace(water={}, where=lambda key: f"x.toml: {key}")
    speed = sound_speed_for(ChannelConfig.from_config({"acoustic": {}}, where="w"), scenario,
                            -120.0)
    column = WaterModel.from_config({}, where="x", deepest=120.0)
    c = speed.speed_m_s(np.array([-5.0, -100.0]))
    assert c == pytest.approx(column.sound_speed_at(np.array([-5.0, -100.0])), rel=1e-5)
    assert np.all((c > 1450.0) & (c < 1550.0))  # sea water, TEOS-10
    # a 1 km path from 5 m to 100 m deep: length × the mean slowness over the depths crossed
    slowness = quad(lambda z: 1.0 / float(column.sound_speed_at(np.array([z]))[0]), -100.0, -5.0)
    t = speed.travel_time_s(np.array([1000.0]), np.array([-5.0]), np.array([-100.0]))
    assert t[0] == pytest.approx(1000.0 * slowness[0] / 95.0, rel=1e-6)
    alias = sound_speed_for(ChannelConfig.from_config({"acoustic": {"sound_speed": "gsw"}},
                                                      where="w"), scenario, -120.0)
    assert alias.travel_time_s(1000.0, -5.0, -100.0) == pytest.approx(t[0], rel=1e-15)
    fixed = sound_speed_for(ChannelConfig.from_config({"acoustic": {"sound_speed": 1500}},
                                                      where="w"), scenario, -1)
    assert fixed.travel_time_s(1500.0, -1.0, -2.0) == pytest.approx(1.0)


def test_compiled_overlap_sums_equal_the_numpy_reference():
    from reference.intervals import overlap_sums_numpy

    from shoal.router.intervals import overlap_sums

    rng = np.random.default_rng(5)
    n = 3000
    group = rng.integers(0, 20, n)
    start = np.round(rng.uniform(0, 50, n), 2)  # many exact ties and touching intervals
    end = start + rng.choice([0.1, 0.25, 0.5], n)
    weight = rng.uniform(0, 10, n)
    ident = rng.integers(0, 500, n)
    q = rng.integers(0, n, 400)
    args = (group, start, end, weight, ident, group[q], start[q], end[q], ident[q])
    assert np.allclose(overlap_sums(*args), overlap_sums_numpy(*args), rtol=1e-12, atol=0)
    assert np.any(overlap_sums(*args) > 0)


def test_link_tally_dense_and_sparse_agree():
    from shoal.router.tally import LinkTally

    rng = np.random.default_rng(8)
    src, dst, outcome = rng.integers(0, 30, 5000), rng.integers(0, 30, 5000), rng.integers(0, 7,
                                                                                           5000)
    dense, sparse = LinkTally(7), LinkTally(7)
    for k in range(0, 5000, 1000):
        dense.add(30, src[k:k + 1000], dst[k:k + 1000], outcome[k:k + 1000])
        sparse.add(5000, src[k:k + 1000], dst[k:k + 1000], outcome[k:k + 1000])  # too many
    assert dense.dense is not None and sparse.dense is None
    for a, b in zip(dense.table(), sparse.table(), strict=True):
        assert np.array_equal(a, b)
    s, d, c = dense.table()
    assert c.sum() == 5000
    expected = np.zeros(7, int)
    np.add.at(expected, outcome[(src == s[0]) & (dst == d[0])], 1)
    assert np.array_equal(c[0], expected)


def test_ideal_channel_delivers_every_frame_at_once_on_both_media():
    import msgpack

    from shoal import protocol
    from shoal.router.config import ChannelConfig
    from shoal.router.core import IDEAL_SNR_DB, RouterCore

    core = RouterCore(ChannelConfig.from_config({}, where="w"), seed=1, los=None)
    pos = np.array([[0.0, 0, -50], [5000.0, 0, -50], [9000.0, 0, -50]])
    core.on_state({"tick": 3, "time": 0.03, "n": 3, "pos": protocol.pack_array(pos, "<f8"),
                   "alive": protocol.pack_array(np.ones(3), "u1")})
    out = core.on_tx("s/tx/0", 0, msgpack.packb({"v": 1, "id": 0, "frame": 1,
                                                 "medium": "optical", "dst": -1, "data": b"a"}))
    assert sorted(r for r, _ in out.rx) == [1, 2]
    for _, m in out.rx:
        assert m["time"] == m["time_sent"] == 0.03 and m["snr_db"] == IDEAL_SNR_DB
        protocol.encode("rx", m)  # a valid rx message
    out = core.on_tx("s/tx/2", 2, msgpack.packb({"v": 1, "id": 2, "frame": 0,
                                                 "medium": "acoustic", "dst": 0, "data": b"b"}))
    assert [(r, m["src"], m["data"]) for r, m in out.rx] == [(0, 2, b"b")]


@pytest.mark.parametrize("deliver_corrupted", [True, False])
def test_corrupted_frames_are_delivered_flipped_or_dropped(deliver_corrupted):
    import msgpack

    from shoal import protocol
    from shoal.router.config import ChannelConfig
    from shoal.router.core import RouterCore

    cfg = {"model": "acoustic", "threshold_db": -100.0, "deliver_corrupted": deliver_corrupted,
           "interference": False, "half_duplex": False}
    core = RouterCore(ChannelConfig.from_config(cfg, where="w"), seed=3, los=flat())
    pos = np.array([[0.0, 0, -50], [5640.0, 0, -50]])  # PER of a 64-byte frame ~ 0.5
    state = {"n": 2, "pos": protocol.pack_array(pos, "<f8"),
             "alive": protocol.pack_array(np.ones(2), "u1")}
    data = bytes(range(64))
    core.on_state({"tick": 0, "time": 0.0, **state})
    for frame in range(200):
        core.on_tx("s/tx/0", 0, msgpack.packb({"v": 1, "id": 0, "frame": frame, "tick": 0,
                                               "medium": "acoustic", "dst": 1, "data": data}))
    rx = []
    for t in range(1, 40):
        rx += [m for _, m in core.on_state({"tick": t, "time": 10.0 * t, **state}).rx]
    bad = [m for m in rx if m["corrupted"]]
    good = [m for m in rx if not m["corrupted"]]
    assert all(m["data"] == data for m in good) and 20 < len(good) < 180
    if deliver_corrupted:
        assert len(rx) == 200 and bad and all(len(m["data"]) == 64 for m in bad)
        assert sum(m["data"] != data for m in bad) >= len(bad) * 0.8  # most errors hit payload
    else:
        assert not bad and len(rx) < 200
    src, dst, counts = core.tally.table()
    assert counts.sum() == 200


def test_kept_line_of_sight_answers_equal_a_fresh_test_as_agents_move_and_stop():
    """router/sightlines.py: an answer is reused only while both agents keep every bit of
    their coordinates; the smallest move (one ulp, or 0.0 to -0.0) forgets it."""
    from shoal.rng import stream
    from shoal.router.sightlines import SightCache
    from shoal.world.terrain import random_terrain

    los = LineOfSight.from_terrain(random_terrain(65, 500.0, 500.0, 0.6, stream(2, "terrain"),
                                                 depth=30, relief=20))
    rng = np.random.default_rng(4)
    n = 40
    xy = rng.uniform(0, 500, (n, 2))
    pos = np.column_stack([xy, los.terrain.height_at(xy) + rng.uniform(0.5, 8, n)])
    pos[0, 0] = 0.0
    cache = SightCache()
    for step in range(60):
        moving = rng.random(n) < 0.3
        pos[moving] += rng.normal(0, 3.0, (int(moving.sum()), 3))
        pos[1, 2] = np.nextafter(pos[1, 2], 0.0)  # a move of one ulp
        pos[0, 0] = -pos[0, 0]  # 0.0 and -0.0: other bits, so a move
        src = rng.choice(n, 6, replace=False)
        f, r = links.candidates(links.Transmissions(src, src, np.full(6, -1), src, src * 0.0),
                                np.ones(n, bool))
        want = links.line_of_sight_pairs(los, pos, src[f], r, src)
        assert np.array_equal(cache.clear(los, pos, src[f], r, src), want), step
    assert cache.reused > 2000 and cache.tested > 2000
    assert SightCache(max_agents=n - 1).clear(los, pos, src[f], r).tolist() == want.tolist()


def test_candidates_and_keys_in_one_pass_equal_the_array_definition():
    """``Candidates.of``'s compiled pass: the pairs of ``candidates`` and their keyed words."""
    rng = np.random.default_rng(41)
    word = keyed.seed_word(9)
    for n, frames in ((1, 1), (2, 3), (30, 7), (200, 40)):
        pos = rng.uniform(0, 100, (n, 3))
        alive = rng.random(n) < 0.8
        src = rng.choice(n, frames, replace=True)
        tx = links.Transmissions(src, rng.integers(0, 2**40, frames), np.full(frames, -1),
                                 np.full(frames, 64), np.zeros(frames))
        got = links.Candidates.of(tx, pos, alive, word)
        f, r = links.candidates(tx, alive)
        fw = keyed.frame_words(word, tx.src, tx.frame)
        assert np.array_equal(got.index, f) and np.array_equal(got.dst, r)
        assert np.array_equal(got.src, tx.src[f])
        assert np.array_equal(got.key, keyed.reception_words(fw[f], keyed.receiver_words(r)))
        np.testing.assert_allclose(got.distance_m, np.linalg.norm(pos[r] - pos[tx.src[f]], axis=1))
