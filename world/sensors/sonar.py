"""Sonar: ranges along a few body-fixed beams to the seabed and to other bodies.

Computed for the alive agents whose kind carries a sonar (the others read ``max_range``).
Beams are ``[sensors.sonar] beams = [[azimuth, elevation], ...]`` in degrees in the body frame
(azimuth CCW from forward towards the left, elevation up from the body's x–y plane). Each beam
starts on the hull (the body's centre plus ``radius`` along the beam), so a body resting on a
flat seabed reads 0 straight down and a body at depth ``d`` over a flat seabed at ``-h`` reads
``h - d - radius``. Ranges in metres; a beam with no echo within ``max_range`` (or a lost
echo, with probability ``dropout``) reads ``max_range``.

One compiled kernel does every beam of every carrier: the terrain echo is the first seabed hit
of the beam's segment (``shoal.world.terrain.geometry``, the definition of
``shoal.world.terrain.ray_terrain_distance``: samples every ``step`` metres, skipped where
clearly above the seabed, then the crossing), and the body echo an exact ray–sphere test
against the agent's ``neighbours`` nearest bodies within reach (``shoal.world.sensors.nearby``,
a uniform grid), so the cost stays linear in the number of agents even in a crowd.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from shoal.world.sensors.frames import body_trig
from shoal.world.sensors.nearby import nearest_bodies
from shoal.world.sensors.plan import plan_for
from shoal.world.sensors.warmup import kernel_array
from shoal.world.terrain.geometry import sonar_ranges, tables


@numba.njit(cache=True, nogil=True)
def _silence(measured, echo, max_range):
    """``max_range`` where there is no echo or the echo was lost (NaN)."""
    for i in range(measured.shape[0]):
        for b in range(measured.shape[1]):
            if not echo[i, b] or measured[i, b] != measured[i, b]:
                measured[i, b] = max_range


def sonar(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    spec = model.sensors.sonar
    b = state.bodies
    beams = spec.beams
    n, nb = b.agent_pos.shape[0], beams.shape[0]
    max_range = float(spec.max_range)
    true = np.full((n, nb), max_range)
    echo = np.zeros((n, nb), dtype=np.bool_)
    plan = plan_for(model.sensors, model.bodies)
    rows = plan.rows("sonar", b.agent_alive)
    if rows.size:
        terrain = model.terrain
        step = spec.step if spec.step > 0 else 0.5 * min(terrain.spacing)
        pos = kernel_array(b.agent_pos)
        k = min(spec.neighbours, n - 1) if spec.bodies else 0
        near = nearest_bodies(pos, rows, k, max_range + 2.0 * plan.radius_max)
        t = tables(terrain)
        sonar_ranges(t.cells, t.coarse, t.fine, t.geometry, pos,
                     body_trig(b.agent_heading, b.agent_pitch), plan.radius, rows, plan.beams,
                     max_range, float(step), near, true, echo)
    # one reading per beam: a lost echo is one beam's
    measured = model.sensors.noise["sonar"].apply(true.reshape(-1), rng, low=0.0,
                                                  high=max_range).reshape(n, nb)
    _silence(measured, echo, max_range)
    return {"sonar": measured}
