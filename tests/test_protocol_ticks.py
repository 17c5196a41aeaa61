"""TickFollower: ticks move forward only, by a bounded step; a real jump needs a run of them."""

import time

from shoal.protocol.ticks import TickFollower


def test_forward_within_the_step_only():
    f = TickFollower(5, start=10)
    assert f.check(11) is None and f.tick == 11
    assert "not after" in f.check(11)
    assert "not after" in f.check(3)
    assert "ahead" in f.check(2**62)
    assert f.tick == 11
    assert f.check(16) is None and f.horizon(2) == 18


def test_one_forged_tick_cannot_move_it_but_the_real_stream_can_resync():
    f = TickFollower(5, confirm=3, settle=0.2)
    assert f.check(2**62) is None  # a forged first message is taken (nothing to compare)...
    time.sleep(0.25)
    for t in (100, 101):
        assert f.check(t) is not None
    assert f.check(102) is None  # ...until, nothing taken for a while, three in a row agree
    assert f.tick == 102
    assert f.check(2**62) is not None and f.check(103) is None


def test_a_run_of_forgeries_cannot_move_it_while_the_real_stream_flows():
    f = TickFollower(5, confirm=3, settle=0.2, start=0)
    for t in range(1, 40):
        for k in range(5):
            assert f.check(2**40 + 10 * t + k) is not None
        assert f.check(t) is None
        time.sleep(0.01)
    assert f.tick == 39


def test_interleaved_forgeries_do_not_stall_the_real_stream():
    f = TickFollower(5, start=0)
    for t in range(1, 50):
        assert f.check(2**40 + t) is not None
        assert f.check(t) is None
    assert f.tick == 49
