"""Compile (or load from numba's on-disk cache) every kernel of the world's tick before the first.

Numba compiles a kernel the first time it is called with a new combination of argument types,
which takes seconds; with ``cache=True`` later processes load the machine code from disk in
milliseconds. :func:`warm_up` calls every kernel once through the model's own public API (so
with the argument types of a real tick: float64, int64 or bool, C-contiguous, the tables
read-only where the model's are), so the world's first cycle never stalls on a compilation.
:func:`shoal.world.build.build_model` calls it; the runtime warms its sense writer itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def warm_up(model: Any) -> None:
    """Compile or load the kernels of the sensors, the terrain, the water and the dynamics."""
    from shoal.world.physics import kernel
    from shoal.world.physics.narrowing import SeabedNarrowing
    from shoal.world.sensors import warm_up as warm_sensors
    from shoal.world.terrain import Terrain, line_of_sight, segment_terrain_hit

    warm_sensors(model.sensors.catalog)
    terrain = Terrain(np.full((3, 3), -10.0), spacing=(1.0, 1.0))
    pos = np.array([[0.5, 0.5, -5.0], [1.5, 1.5, -5.0]])
    terrain.mesh_height_at(pos[:, :2])  # the collision phase's mesh queries and narrowing
    terrain.normal_at(pos[:, :2])
    SeabedNarrowing.build(terrain).candidates(pos, pos, np.full(2, 0.1))
    line_of_sight(terrain, pos, pos[::-1], 1.0)
    segment_terrain_hit(terrain, pos, pos[::-1], 1.0)
    model.water.temperature_at(np.array([-0.05, -1.0]))  # the depth tables' interpolation
    kernel.warm_up()  # the step's dynamics kernel
