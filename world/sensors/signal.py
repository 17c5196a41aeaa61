"""Signal: the direction and strength of every emitter in unobstructed view (DISCOVERY §3).

Emitters are the alive agents whose ``agent_emitting`` flag is set: the Explorer while it
emits, and anchored nodes acting as beacons. Receivers are the alive agents whose kind carries
the signal sensor. Each receiver–emitter pair (never an agent with itself) at distance ``d`` is
detected when

1. a uniform draw is below ``p_detect(d)``, ``exp(-(d / range_scale)^2)`` (``gaussian``) or
   ``1 / (1 + exp((d - range_scale) / width))`` (``logistic``), and 0 beyond ``max_range``;
2. the straight line between the two is not blocked by the seabed (or the sea surface):
   ``shoal.world.terrain.line_of_sight`` over all candidate pairs at once (the same test the
   router uses for optical links, so the two never disagree).

Detected pairs report the received level ``source_level - spreading * log10(d) - absorption *
d / 1000`` dB plus gaussian noise ``strength_sigma`` (quantised to ``strength_resolution``), and
the unit direction towards the emitter in the receiver's body frame, perturbed by a gaussian
angle ``angle_sigma + angle_sigma_per_m * d`` radians. What is perceived from afar is thus less
likely, weaker and less precise. Draws, in order: one uniform per pair (all N × E), then one
normal per detected pair (strength), then three per detected pair (direction).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from shoal.world.sensors.frames import world_to_body
from shoal.world.sensors.noise import quantise
from shoal.world.terrain import line_of_sight


def signal(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Detections as flat arrays sorted by receiver then emitter id.

    Keys: ``signal_receiver (M,)``, ``signal_emitter (M,)`` agent ids, ``signal_dir (M, 3)``
    body-frame unit vectors, ``signal_strength (M,)`` dB, ``signal_emitters (E,)`` the ids of
    all emitters this tick.
    """
    spec = model.sensors.signal
    b = state.bodies
    pos = b.agent_pos
    n = pos.shape[0]
    emitters = np.flatnonzero(b.agent_emitting & b.agent_alive)
    empty = np.zeros(0, dtype=np.int64)
    if emitters.size == 0 or n == 0:
        return {"signal_receiver": empty, "signal_emitter": empty,
                "signal_dir": np.zeros((0, 3)), "signal_strength": np.zeros(0),
                "signal_emitters": emitters.astype(np.int64)}
    vec = pos[emitters][None, :, :] - pos[:, None, :]  # (N, E, 3) receiver -> emitter
    dist = np.sqrt(np.einsum("nek,nek->ne", vec, vec))
    p = spec.p_detect(dist)
    p[dist <= 1e-9] = 0.0  # an emitter does not sense itself (nor one exactly in its place)
    p[~model.sensors.carriers(model, state, "signal")] = 0.0  # only carriers listen
    draw = rng.random(p.shape)
    recv, emit = np.nonzero(draw < p)
    if recv.size:
        step = spec.los_step if spec.los_step > 0 else min(model.terrain.spacing)
        seen = line_of_sight(model.terrain, pos[recv], pos[emitters[emit]], step=step,
                             surface=True)
        recv, emit = recv[seen], emit[seen]
    d = dist[recv, emit]
    strength = spec.strength(d)
    if spec.strength_sigma > 0.0:
        strength = strength + rng.normal(0.0, spec.strength_sigma, size=d.shape)
    if spec.strength_resolution > 0.0:
        strength = quantise(np.array(strength, dtype=np.float64), spec.strength_resolution)
    unit = vec[recv, emit] / d[:, None]
    sigma = spec.angle_sigma + spec.angle_sigma_per_m * d
    if recv.size and np.any(sigma > 0.0):
        jitter = rng.normal(size=unit.shape) * sigma[:, None]
        jitter -= np.einsum("mk,mk->m", jitter, unit)[:, None] * unit
        unit = unit + jitter
        unit /= np.linalg.norm(unit, axis=1)[:, None]
    body = world_to_body(unit, b.agent_heading[recv], b.agent_pitch[recv])
    return {
        "signal_receiver": recv.astype(np.int64),
        "signal_emitter": emitters[emit].astype(np.int64),
        "signal_dir": body,
        "signal_strength": np.asarray(strength, dtype=np.float64),
        "signal_emitters": emitters.astype(np.int64),
    }
