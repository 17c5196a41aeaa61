"""The router compiles every kernel before it says it is up, not on the run's first frames.

A kernel first compiled on a run's first decided frames (seconds on a cold numba cache) made the
router fall behind a lockstep world that does not wait for it: in test_analyzer_links' 11-agent
run it decided 1 of 133 deliveries. That was the loss blamed on the merging of open-reception
blocks (reverted in 4e0d1fa): the revert decided 1 of 133 too with those kernels not cached, and
the merging all 133 with them cached.
"""

import subprocess
import sys
import textwrap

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


WANTED = {"shoal.router.intervals._overlap_kernel", "shoal.router.keyed._mix64_kernel",
          "shoal.router.tally._count", "shoal.router.timeline_kernels.overlap_queries",
          "shoal.router.timeline_kernels.commit_grouped",
          "shoal.router.timeline_kernels.add_by_node", "shoal.router.timeline_kernels.by_node"}


def test_warm_up_compiles_the_router_kernels():
    los = LineOfSight.from_terrain(Terrain(np.full((17, 17), -40.0), spacing=(4.0, 4.0)))
    channel = ChannelConfig.from_config({"model": "acoustic+optical"}, where="test")
    warm_up(channel, seed=3, los=los, sound=None)
    compiled = {name for name, kernel in _kernels() if kernel.signatures}
    assert WANTED <= compiled
    assert any("geometry" in name for name in compiled)


def test_warm_up_alone_compiles_the_decision_kernels():
    """In a fresh process (the router's), not after other tests compiled the kernels here."""
    script = textwrap.dedent("""
        import numpy as np
        from numba.core.registry import CPUDispatcher
        from shoal.router import intervals, keyed, tally, timeline_kernels
        from shoal.router.config import ChannelConfig
        from shoal.router.los import LineOfSight
        from shoal.router.precompile import warm_up
        from shoal.world.terrain import Terrain
        los = LineOfSight.from_terrain(Terrain(np.full((17, 17), -40.0), spacing=(4.0, 4.0)))
        warm_up(ChannelConfig.from_config({"model": "acoustic"}, where="test"), seed=3,
                los=los, sound=None)
        for module in (intervals, keyed, tally, timeline_kernels):
            for name, value in vars(module).items():
                if isinstance(value, CPUDispatcher) and value.signatures:
                    print(f"{module.__name__}.{name}")
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600, check=True)
    assert WANTED <= set(done.stdout.split())
