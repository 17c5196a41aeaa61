"""Signal: the direction and strength of every emitter in unobstructed view (DISCOVERY §3).

Emitters are the alive agents whose ``agent_emitting`` flag is set: the Explorer while it
emits, and anchored nodes acting as beacons. Receivers are the alive agents whose kind carries
the signal sensor. Each receiver–emitter pair (never an agent with itself) at distance ``d`` is
detected when

1. a uniform draw is below ``p_detect(d)``, ``exp(-(d / range_scale)^2)`` (``gaussian``) or
   ``1 / (1 + exp((d - range_scale) / width))`` (``logistic``), and 0 beyond ``max_range``;
2. the straight line between the two is not blocked by the seabed (or the sea surface): the
   definition of ``shoal.world.terrain.line_of_sight`` (the test the router uses for optical
   links, so the two never disagree), evaluated by ``shoal.world.terrain.geometry``.

Detected pairs report the received level ``source_level - spreading * log10(d) - absorption *
d / 1000`` dB plus gaussian noise ``strength_sigma`` (quantised to ``strength_resolution``), and
the unit direction towards the emitter in the receiver's body frame, perturbed by a gaussian
angle ``angle_sigma + angle_sigma_per_m * d`` radians. What is perceived from afar is thus less
likely, weaker and less precise. Draws, in order: one uniform per pair (all N × E), then one
normal per detected pair (strength), then three per detected pair (direction). The draws are
made with numpy from the passed generator; two compiled kernels do the rest (detection with
line of sight, then strength and direction).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from shoal.world.sensors.frames import body_trig
from shoal.world.sensors.noise import quantise
from shoal.world.sensors.plan import plan_for
from shoal.world.sensors.warmup import kernel_array
from shoal.world.terrain.geometry import detect_pairs, tables

_EMPTY_IDS = np.zeros(0, dtype=np.int64)
_EMPTY_IDS.setflags(write=False)


@numba.njit(cache=True, nogil=True)
def _perceive(pos, trig, emitters, recv, emit, dist, jitter, angle_sigma,
              angle_per_m, source_level, spreading, absorption, body, strength):
    """Noise-free ``strength`` (dB) and noisy body-frame unit ``body`` of each detection."""
    for m in range(recv.shape[0]):
        i, j, d = recv[m], emitters[emit[m]], dist[m]
        ux = (pos[j, 0] - pos[i, 0]) / d
        uy = (pos[j, 1] - pos[i, 1]) / d
        uz = (pos[j, 2] - pos[i, 2]) / d
        if jitter.shape[0]:
            sigma = angle_sigma + angle_per_m * d
            jx, jy, jz = jitter[m, 0] * sigma, jitter[m, 1] * sigma, jitter[m, 2] * sigma
            along = jx * ux + jy * uy + jz * uz
            ux, uy, uz = ux + (jx - along * ux), uy + (jy - along * uy), uz + (jz - along * uz)
            norm = math.sqrt(ux * ux + uy * uy + uz * uz)
            ux, uy, uz = ux / norm, uy / norm, uz / norm
        ch, sh, cp, sp = trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3]
        xr = ch * ux + sh * uy
        body[m, 0] = cp * xr + sp * uz
        body[m, 1] = ch * uy - sh * ux
        body[m, 2] = cp * uz - sp * xr
        r = max(d, 1.0)
        strength[m] = source_level - spreading * math.log10(r) - absorption * r / 1000.0


def signal(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Detections as flat arrays sorted by receiver then emitter id.

    Keys: ``signal_receiver (M,)``, ``signal_emitter (M,)`` agent ids, ``signal_dir (M, 3)``
    body-frame unit vectors, ``signal_strength (M,)`` dB, ``signal_emitters (E,)`` the ids of
    all emitters this tick.
    """
    spec = model.sensors.signal
    b = state.bodies
    n = b.agent_pos.shape[0]
    emitting = b.agent_emitting & b.agent_alive
    emitters = np.flatnonzero(emitting) if emitting.any() else _EMPTY_IDS
    if emitters.size == 0 or n == 0:
        return {"signal_receiver": _EMPTY_IDS, "signal_emitter": _EMPTY_IDS,
                "signal_dir": np.zeros((0, 3)), "signal_strength": np.zeros(0),
                "signal_emitters": emitters.astype(np.int64)}
    pos = kernel_array(b.agent_pos)
    listen = kernel_array(plan_for(model.sensors, model.bodies).carriers("signal", b.agent_alive),
                          np.bool_)
    draw = rng.random((n, emitters.size))
    size = n * emitters.size
    recv = np.empty(size, dtype=np.int64)
    emit = np.empty(size, dtype=np.int64)
    dist = np.empty(size)
    step = spec.los_step if spec.los_step > 0 else min(model.terrain.spacing)
    t = tables(model.terrain)
    m = detect_pairs(t.cells, t.coarse, t.fine, t.geometry, pos, emitters, listen, draw,
                spec.detection == "logistic", float(spec.range_scale), float(spec.width),
                float(spec.max_range), float(step), recv, emit, dist)
    recv, emit, dist = recv[:m], emit[:m], dist[:m]
    noise = rng.normal(0.0, spec.strength_sigma, size=m) if spec.strength_sigma > 0.0 else None
    angled = m and (spec.angle_sigma > 0.0 or spec.angle_sigma_per_m > 0.0)
    jitter = rng.normal(size=(m, 3)) if angled else np.zeros((0, 3))
    body = np.empty((m, 3))
    strength = np.empty(m)
    _perceive(pos, body_trig(b.agent_heading, b.agent_pitch), emitters, recv, emit, dist,
              jitter, float(spec.angle_sigma), float(spec.angle_sigma_per_m),
              float(spec.source_level), float(spec.spreading), float(spec.absorption), body,
              strength)
    if noise is not None:
        strength += noise
    if spec.strength_resolution > 0.0:
        strength = quantise(strength, spec.strength_resolution)
    return {
        "signal_receiver": recv,
        "signal_emitter": emitters[emit],
        "signal_dir": body,
        "signal_strength": strength,
        "signal_emitters": emitters.astype(np.int64),
    }
