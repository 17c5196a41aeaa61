"""The router keeps a frame's payload exactly while some addressed reception of it is undecided."""

import numpy as np

from shoal.router.payloads import Payloads


def test_a_payload_lives_until_its_last_addressed_reception_is_decided():
    store = Payloads()
    store.file("acoustic", np.array([0, 1, 2]), np.array([3, 0, 1]), [b"a", b"b", b"c"])
    assert len(store) == 2  # serial 1 has nothing to decide: not kept
    store.decided("acoustic", np.array([0, 2, 0]))
    assert store.get("acoustic", 0) == b"a" and len(store) == 1
    store.decided("acoustic", np.array([0]))
    assert len(store) == 0


def test_counts_survive_growth_and_compaction_over_many_serials():
    """Thousands of frames filed and decided out of order, as a long run does."""
    rng = np.random.default_rng(5)
    store, left, serial = Payloads(), {}, 0
    for step in range(400):
        counts = rng.integers(0, 6, 10)
        serials = serial + np.arange(10)
        serial += 10
        store.file("optical", serials, counts, [bytes([s % 256]) for s in serials.tolist()])
        left.update({s: c for s, c in zip(serials.tolist(), counts.tolist(), strict=True) if c})
        open_ = [s for s, c in left.items() for _ in range(c)]
        size = 12 if step % 2 else 40  # a few in Python, more in array passes
        due = rng.choice(open_, size=min(len(open_), size), replace=False)
        store.decided("optical", np.asarray(due, np.int64))
        for s in due.tolist():
            left[s] -= 1
            if not left[s]:
                del left[s]
        assert set(store.data) == {("optical", s) for s in left}
    assert all(store.get("optical", s) == bytes([s % 256]) for s in left)
