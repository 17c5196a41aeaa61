"""Keep Python's cyclic garbage collector off a long-running service's cycle.

A service builds its big, long-lived heap at start-up (the model, the terrain, imported
libraries, compiled kernels) and then allocates mostly short-lived objects per cycle, which
reference counting frees. The collector's older generations still rescan what survived
start-up, and such a collection can take a sizeable share of a 1 ms cycle (figures in
bench/README.md). :func:`freeze_startup_heap` collects once and moves every surviving object
into the permanent generation (:func:`gc.freeze`), so later collections skip it.
"""

from __future__ import annotations

import gc


def freeze_startup_heap() -> int:
    """Collect, then freeze every object alive now; returns how many objects were frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
