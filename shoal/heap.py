"""Keep Python's cyclic garbage collector off a long-running service's cycle.

A service builds its big, long-lived heap at start-up (the model, the terrain, imported
libraries, compiled kernels) and then allocates mostly short-lived objects per cycle, which
reference counting frees. The collector's older generations still rescan what survived
start-up: in the world process of the default scenario, collections of generation 1 during
the run took up to 0.86 ms (a tenth of a cycle budget of 1 ms at 1000 cycles/s), and full
collections at start-up 30-50 ms. :func:`freeze_startup_heap` collects once and moves every
surviving object into the permanent generation (:func:`gc.freeze`): the same run's generation
1 collections then took at most 0.05 ms.
"""

from __future__ import annotations

import gc


def freeze_startup_heap() -> int:
    """Collect, then freeze every object alive now; returns how many objects were frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
