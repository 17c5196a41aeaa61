"""Compile (or load from numba's on-disk cache) every sensor kernel before the first tick.

Numba compiles a kernel the first time it is called with a new combination of argument types,
which takes seconds; with ``cache=True`` later processes load the machine code from disk in
milliseconds. :func:`warm_up` calls every kernel once on a tiny world, with the argument types
the sensors always pass (:func:`kernel_array`: float64, int64 or bool, C-contiguous and
writable), so the world's first cycle never stalls on a compilation.
:func:`shoal.world.build.build_model` calls it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import DTypeLike, NDArray

_WARM = False


def kernel_array(values: object, dtype: DTypeLike = np.float64) -> NDArray:
    """``values`` as the one array type the kernels are compiled for (a copy only if needed).

    Read-only, strided or differently typed arrays would each make numba compile a new
    version of a kernel, mid-run.
    """
    if (type(values) is np.ndarray and values.dtype == dtype and values.flags.c_contiguous
            and values.flags.writeable):
        return values
    return np.array(values, dtype=dtype, order="C")


def warm_up() -> None:
    """Compile or load every sensor kernel (and the step's dynamics kernel) once per process.

    Idempotent; ~0.1–0.4 s when numba's cache is on disk, seconds the first time.
    """
    global _WARM
    if _WARM:
        return
    from shoal.world.sensors import frames, motion, nearby, noise, signal, sonar
    from shoal.world.terrain import Terrain, geometry, line_of_sight, segment_terrain_hit

    terrain = Terrain(np.full((3, 3), -10.0), spacing=(1.0, 1.0))
    t = geometry.tables(terrain)
    pos = np.array([[0.5, 0.5, -5.0], [1.5, 1.5, -5.0]])
    angles = np.zeros(2)
    rows = np.arange(2, dtype=np.int64)
    beams = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    near = nearby.nearest_bodies(pos, rows, 1, 5.0)
    true = np.full((2, 2), 5.0)
    echo = np.zeros((2, 2), dtype=np.bool_)
    trig = frames.body_trig(angles, angles)
    frames.body_trig(angles, angles)  # compiles the comparison
    geometry.sonar_ranges(t.cells, t.coarse, t.fine, t.geometry, pos, trig,
                          np.full(2, 0.1), rows, beams, 5.0, 1.0, near, true, echo)
    sonar._silence(true, echo, 5.0)
    recv = np.empty(4, dtype=np.int64)
    emit = np.empty(4, dtype=np.int64)
    dist = np.empty(4)
    for logistic in (False, True):
        geometry.detect_pairs(t.cells, t.coarse, t.fine, t.geometry, pos, rows,
                              np.ones(2, np.bool_), np.zeros((2, 2)), logistic, 1.0, 1.0, 10.0,
                              1.0, recv, emit, dist)
    body = np.empty((1, 3))
    for jitter in (np.zeros((0, 3)), np.zeros((1, 3))):
        signal._perceive(pos, trig, rows, recv[:1].copy(), emit[:1].copy(),
                         np.ones(1), jitter, 0.1, 0.0, 170.0, 20.0, 1.0, body, np.empty(1))
    for noisy, lost in ((noise._NO_NOISE, noise._NO_LOSS), (np.zeros((2, 2)), np.ones(2, bool))):
        noise._finish(np.zeros((2, 2)), noisy, lost, 0.0, 0.1, 1, 0.0, 1.0)
    frames.world_to_body(pos, angles, angles)
    motion._wrap_compass(np.zeros((2, 2)), np.empty(2), np.empty(2))
    terrain.mesh_height_at(pos[:, :2])  # the collision phase's mesh queries and narrowing
    terrain.normal_at(pos[:, :2])
    from shoal.world.physics.narrowing import SeabedNarrowing

    SeabedNarrowing.build(terrain).candidates(pos, pos, np.full(2, 0.1))
    line_of_sight(terrain, pos, pos[::-1], 1.0)
    segment_terrain_hit(terrain, pos, pos[::-1], 1.0)
    from shoal.world import water

    table = np.arange(3.0)
    table.setflags(write=False)  # the water model's tables are read-only: that is the signature
    water._interpolate(table, 10.0, np.array([-0.05, 1.0]), np.empty(2))
    from shoal.world.sensors.readings import SensorReadings
    from shoal.world.sensors.wire import sense_messages

    suite = frozenset({"pressure", "flow", "collision", "signal"})
    sense_messages(SensorReadings(
        tick=0, time=0.0, agent_kind=np.zeros(2, np.int64), kind_suites=(suite,),
        computed=suite, fields={"pressure": np.ones(2), "flow": np.ones((2, 3)),
                                "collision": np.zeros(2, bool),
                                "collision_normal": np.zeros((2, 3))},
        signal={"signal_receiver": np.array([0]), "signal_emitter": np.array([1]),
                "signal_dir": np.ones((1, 3)), "signal_strength": np.ones(1),
                "signal_emitters": np.array([1])}), [0, 1], 1, 0.01)
    from shoal.world.physics import kernel

    kernel.warm_up()  # the step's dynamics kernel too: build_model calls this one function
    _WARM = True

