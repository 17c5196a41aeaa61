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
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from shoal.errors import ScenarioError
from shoal.world.physics.kernel import kernel_array
from shoal.world.sensors.frames import body_trig
from shoal.world.sensors.noise import check_finite, quantise, read_float
from shoal.world.sensors.plan import plan_for
from shoal.world.sensors.sensor import SenseKey, Sensor
from shoal.world.terrain.geometry import detect_pairs, tables

SIGNAL_KEYS: tuple[str, ...] = (
    "source_level", "spreading", "absorption", "detection", "range_scale", "width",
    "max_range", "strength_sigma", "strength_resolution", "angle_sigma", "angle_sigma_per_m",
    "los_step",
)
DETECTION_LAWS: tuple[str, ...] = ("gaussian", "logistic")


@dataclass(frozen=True)
class SignalSpec:
    """How an emitter's signal is perceived: strength, detection and direction noise."""

    source_level: float = 170.0
    """dB re 1 µPa at 1 m."""
    spreading: float = 20.0
    """Spreading loss in dB per decade of range: 20 spherical, 10 cylindrical."""
    absorption: float = 1.0
    """dB per km (≈ 1 dB/km near 10 kHz, Thorp)."""
    detection: str = "gaussian"
    """``gaussian``: p = exp(-(d/range_scale)^2); ``logistic``: 1/(1+exp((d-range_scale)/width))."""
    range_scale: float = 300.0
    width: float = 30.0
    max_range: float = 1000.0
    strength_sigma: float = 1.0
    strength_resolution: float = 0.1
    angle_sigma: float = 0.01
    """Direction noise (rad) at zero range; grows by ``angle_sigma_per_m`` per metre."""
    angle_sigma_per_m: float = 0.0005
    los_step: float = 0.0
    """Line-of-sight sampling step (m); 0 picks the terrain's grid spacing."""

    def __post_init__(self) -> None:
        numbers = ("source_level", "spreading", "absorption", "range_scale", "width",
                   "max_range", "strength_sigma", "strength_resolution", "angle_sigma",
                   "angle_sigma_per_m", "los_step")
        check_finite(self, numbers)
        if self.detection not in DETECTION_LAWS:
            raise ValueError(f"signal detection must be one of {DETECTION_LAWS}, "
                             f"got {self.detection!r}")
        if min(self.range_scale, self.width, self.max_range) <= 0 or min(
                getattr(self, n) for n in numbers[1:] if n != "source_level") < 0:
            raise ValueError(f"signal parameters out of range: {self}")

    def p_detect(self, distance: np.ndarray) -> np.ndarray:
        """Probability of detecting an unobstructed emitter at ``distance`` metres."""
        if self.detection == "gaussian":
            p = np.exp(-np.square(distance / self.range_scale))
        else:
            p = 1.0 / (1.0 + np.exp(np.clip((distance - self.range_scale) / self.width, -60, 60)))
        return np.where(distance <= self.max_range, p, 0.0)

    def strength(self, distance: np.ndarray) -> np.ndarray:
        """Noise-free received level (dB) at ``distance`` metres (1 m minimum)."""
        d = np.maximum(distance, 1.0)
        return self.source_level - self.spreading * np.log10(d) - self.absorption * d / 1000.0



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


def parse(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    return {"signal": _signal(table, where)}


def _signal(sub: Mapping[str, Any], where: str) -> SignalSpec:
    detection = sub.get("detection", "gaussian")
    if detection not in DETECTION_LAWS:
        raise ScenarioError(f"{where}.detection",
                            f"expected \"gaussian\" or \"logistic\", got {detection!r}")
    d = SignalSpec()

    def num(key: str, **bounds: Any) -> float:
        return read_float(sub, key, getattr(d, key), where=where, **bounds)

    return SignalSpec(
        source_level=num("source_level"),
        spreading=num("spreading", low=0.0),
        absorption=num("absorption", low=0.0),
        detection=detection,
        range_scale=num("range_scale", low=0.0, strict_low=True),
        width=num("width", low=0.0, strict_low=True),
        max_range=num("max_range", low=0.0, strict_low=True),
        strength_sigma=num("strength_sigma", low=0.0),
        strength_resolution=num("strength_resolution", low=0.0),
        angle_sigma=num("angle_sigma", low=0.0),
        angle_sigma_per_m=num("angle_sigma_per_m", low=0.0),
        los_step=num("los_step", low=0.0),
    )


def warm_up() -> None:
    """Compile the detection kernel (both laws) and the perception kernel (with, without noise)."""
    from shoal.world.terrain import Terrain

    t = tables(Terrain(np.full((3, 3), -10.0), spacing=(1.0, 1.0)))
    pos = np.array([[0.5, 0.5, -5.0], [1.5, 1.5, -5.0]])
    rows = np.arange(2, dtype=np.int64)
    recv, emit, dist = np.empty(4, dtype=np.int64), np.empty(4, dtype=np.int64), np.empty(4)
    for logistic in (False, True):
        detect_pairs(t.cells, t.coarse, t.fine, t.geometry, pos, rows, np.ones(2, np.bool_),
                     np.zeros((2, 2)), logistic, 1.0, 1.0, 10.0, 1.0, recv, emit, dist)
    trig = body_trig(np.zeros(2), np.zeros(2))
    for jitter in (np.zeros((0, 3)), np.zeros((1, 3))):
        _perceive(pos, trig, rows, recv[:1].copy(), emit[:1].copy(), np.ones(1), jitter, 0.1,
                  0.0, 170.0, 20.0, 1.0, np.empty((1, 3)), np.empty(1))


def example(tick: int) -> dict[str, Any]:
    if tick % 4 == 0:
        return {"signal_id": [], "signal_dir": [], "signal_strength": []}
    angle = 0.1 * tick
    return {"signal_id": [0], "signal_dir": [[math.cos(angle), math.sin(angle), 0.0]],
            "signal_strength": [-40.0 - tick % 5]}


SENSOR = Sensor(
    name="signal",
    keys=(SenseKey("signal_id", "[int] (≤ 4096)", "—",
                   "ids of the emitters detected this tick, ascending"),
          SenseKey("signal_dir", "[[float; 3]]", "unit, body frame",
                   "direction towards each detected emitter (same order)"),
          SenseKey("signal_strength", "[float]", "dB re 1 µPa",
                   "received level of each detected emitter (same order)")),
    compute=signal,
    noise=None,
    noise_keys=(),
    option_keys=SIGNAL_KEYS,
    parse=parse,
    model_fields=True,
    warm_up=warm_up,
    example=example,
    join_params=lambda sensors: {"signal_max_range": float(sensors.signal.max_range)},
    detections=True,
)
