"""The router compiles every kernel before it says it is up, not on the run's first frames."""

import numpy as np
from numba.core.registry import CPUDispatcher

from shoal.router import intervals, keyed, tally, timeline_kernels
from shoal.router.config import ChannelConfig
from shoal.router.los import LineOfSight
from shoal.router.precompile import warm_up
from shoal.world.terrain import Terrain, geometry


def _kernels():
    for module in (intervals, keyed, timeline_kernels, tally, geometry):
        for name, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == module.__name__:
                yield f"{module.__name__}.{name}", value


def test_warm_up_compiles_the_router_kernels():
    los = LineOfSight.from_terrain(Terrain(np.full((17, 17), -40.0), spacing=(4.0, 4.0)))
    channel = ChannelConfig.from_config({"model": "acoustic+optical"}, where="test")
    warm_up(channel, seed=3, los=los, sound=None)
    compiled = {name for name, kernel in _kernels() if kernel.signatures}
    wanted = {"shoal.router.intervals._overlap_kernel", "shoal.router.keyed._mix64_kernel",
              "shoal.router.tally._count", "shoal.router.timeline_kernels.overlap_queries",
              "shoal.router.timeline_kernels.take_before",
              "shoal.router.timeline_kernels.add_by_node"}
    assert wanted <= compiled
    assert any("geometry" in name for name in compiled)
