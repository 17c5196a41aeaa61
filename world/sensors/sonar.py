"""Sonar: ranges along a few body-fixed beams to the seabed and to other bodies.

Computed for the alive agents whose kind carries a sonar (the others read ``max_range``).
Beams are ``[sensors.sonar] beams = [[azimuth, elevation], ...]`` in degrees in the body frame
(azimuth CCW from forward towards the left, elevation up from the body's x–y plane). Each beam
starts on the hull (the body's centre plus ``radius`` along the beam), so a body resting on a
flat seabed reads 0 straight down and a body at depth ``d`` over a flat seabed at ``-h`` reads
``h - d - radius``. Ranges in metres; a beam with no echo within ``max_range`` (or a lost
echo, with probability ``dropout``) reads ``max_range``.

The sonar is also an actuator (:mod:`shoal.world.sensors.sonar_command`): an agent that pings
(act ``sonar_ping``) reads only on the sense after each ping, ``max_range`` on every beam in
between, and pays ``ping_energy`` J per ping; ``sonar_steer`` turns the fan by up to
``steer_max = [yaw, pitch]`` degrees. Only those agents' rows change: the noise is drawn for
every row as before, so a run without pings draws and reads exactly what it did.

One compiled kernel does every carrier, row by row: its nearest bodies, then its beams. The
terrain echo is the first seabed hit of the beam's segment (``shoal.world.terrain.geometry``,
the definition of ``shoal.world.terrain.ray_terrain_distance``: samples every ``step``
metres, skipped where clearly above the seabed, then the crossing), and the body echo an
exact ray–sphere test against the agent's ``neighbours`` nearest bodies within reach
(``shoal.world.sensors.nearby``, a uniform grid), so the cost stays linear in the number of
agents even in a crowd. Each agent's nearest are taken from candidates kept from earlier
ticks while they provably still are the nearest (``shoal.world.sensors.kept``), else from the
grid. From 128 carriers on the kernel runs in the two lanes of :mod:`shoal.world.lanes` (the
world's thread and a helper, one call each, the same readings either way); the noise is drawn
after them, on the world's thread, in the order it always was. The kernel inlines the grid
query (``nearby.nearest_row``), the kept candidates (``kept.kept_row``, ``kept.keep_row``) and
the beams (``geometry.beam_row``) from their own files: numba's cache sees changes only in this
file, so clear it after changing those.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numba
import numpy as np

from shoal.errors import ScenarioError
from shoal.world import lanes
from shoal.world.physics.kernel import kernel_array
from shoal.world.sensors.frames import beam_vectors, body_trig
from shoal.world.sensors.kept import (
    KEEP_FROM,
    REACH_MARGIN,
    KeptNeighbours,
    keep_row,
    kept_row,
)
from shoal.world.sensors.nearby import BodyGrid, bin_columns, first_rings, nearest_row
from shoal.world.sensors.noise import NoiseSpec, check_finite, read_bool, read_float
from shoal.world.sensors.plan import plan_for
from shoal.world.sensors.sensor import SenseKey, Sensor
from shoal.world.sensors.sonar_command import SonarCommand
from shoal.world.terrain.geometry import beam_row, tables

DEFAULT_BEAMS: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, -45.0), (0.0, -90.0))
"""Default sonar beams, (azimuth, elevation) degrees: ahead, ahead-down and down (altimeter)."""
DEFAULT_PING_ENERGY = 1.0
"""J per ping: a small multibeam's ~10 W at 10 pings/s, twice the default kind's 5 W hotel load."""
DEFAULT_STEER_MAX: tuple[float, float] = (90.0, 45.0)
"""Degrees the fan may turn: yaw either way (to abeam), pitch up or down (a pan-tilt head)."""


@dataclass(frozen=True)
class SonarSpec:
    """Sonar beams ``(B, 3)`` unit vectors in the body frame; ranges in metres from the hull."""

    beams_deg: tuple[tuple[float, float], ...] = DEFAULT_BEAMS
    max_range: float = 50.0
    bodies: bool = True
    neighbours: int = 6
    """Other bodies tested per agent: its nearest ``neighbours`` within reach."""
    step: float = 0.0
    """Sampling step (m) near the seabed; 0 picks half the terrain's grid spacing."""
    ping_energy: float = DEFAULT_PING_ENERGY
    """J drawn from the battery per commanded ping (act ``sonar_ping``)."""
    steer_max: tuple[float, float] = DEFAULT_STEER_MAX
    """Degrees of yaw and pitch the fan turns at ``sonar_steer`` = ±1."""

    def __post_init__(self) -> None:
        check_finite(self, ("max_range", "step", "ping_energy"))
        yaw, pitch = self.steer_max
        if self.max_range <= 0 or self.step < 0 or not (
                isinstance(self.neighbours, int) and 0 <= self.neighbours <= 1024) or not (
                self.ping_energy >= 0 and 0 <= yaw <= 180 and 0 <= pitch <= 90):
            raise ValueError(f"sonar needs max_range > 0, step >= 0, neighbours in 0..1024, "
                             f"ping_energy >= 0, steer_max in [0, 180] x [0, 90]; got {self}")

    @cached_property
    def beams(self) -> np.ndarray:
        """``(B, 3)`` unit beam vectors in the body frame (computed once, read-only)."""
        az, el = np.array(self.beams_deg, dtype=np.float64).reshape(-1, 2).T
        beams = np.ascontiguousarray(beam_vectors(az, el))
        beams.setflags(write=False)
        return beams




@numba.njit(cache=True, nogil=True)
def _silence(measured, echo, max_range):
    """``max_range`` where there is no echo or the echo was lost (NaN)."""
    for i in range(measured.shape[0]):
        for b in range(measured.shape[1]):
            if not echo[i, b] or measured[i, b] != measured[i, b]:
                measured[i, b] = max_range


@numba.njit(cache=True, nogil=True, inline="always")
def _rows(frame, shape, cell, start, items, sorted_pos, cells, coarse, fine, geometry, pos, trig,
          radius, rows, beams, max_range, step, k, reach, out, echo, near, now, progress, lane):
    """Lane ``lane`` of the sonar: each row's ``k`` nearest bodies, then its beams.

    One pass per row (the bodies a row's beams test are found just before, in the same call),
    so each lane is one numba call and a late helper joins both passes at once. The nearest
    come from the row's kept candidates when they provably are the nearest
    (:mod:`shoal.world.sensors.kept`), else from the grid; a rebuilding tick asks the grid for
    every row's candidates. ``near`` is ``(kept, bound, built, ref, missed)`` and ``now``
    ``(epoch, slack, rebuild)`` of :class:`KeptNeighbours` (tuples: CPython passes a call of
    more than 30 arguments as ``*args``, which numba cannot inline).
    """
    kept, bound, built, ref, missed = near
    epoch, slack, rebuild = now
    box = first_rings(frame, shape, start, k, reach) if shape[0] else 1
    best = np.empty(k)
    found = np.empty(k, dtype=np.int64)
    m = kept.shape[1] if k else 0
    best_m = np.empty(m)
    found_m = np.empty(m, dtype=np.int64)
    far = REACH_MARGIN * reach
    q = lanes.first(progress, lane)
    while lanes.claim(progress, lane, q):
        i = rows[q]
        if rebuild and m:
            nearest_row(frame, shape, cell, start, items, sorted_pos, pos, i, far, box, best_m,
                        found_m)
            keep_row(kept, bound, built, epoch, i, reach, far, best_m, found_m, best, found)
        elif not kept_row(kept, bound, built, ref, epoch, pos, i, slack, reach, best, found):
            nearest_row(frame, shape, cell, start, items, sorted_pos, pos, i, reach, box, best,
                        found)
            missed[i] = True
        else:
            missed[i] = False
        beam_row(cells, coarse, fine, geometry, pos, trig, radius, i, beams, max_range, step,
                 found, out, echo)
        q = lanes.finished(progress, lane, q)


@numba.njit(cache=True, nogil=True)
def _sonar_lane(frame, shape, cell, start, items, sorted_pos, cells, coarse, fine, geometry,
                pos, trig, radius, rows, beams, max_range, step, k, reach, out, echo, near, now,
                progress, lane):
    """:func:`_rows` over a grid both lanes share (:class:`BodyGrid`)."""
    _rows(frame, shape, cell, start, items, sorted_pos, cells, coarse, fine, geometry, pos,
          trig, radius, rows, beams, max_range, step, k, reach, out, echo, near, now, progress,
          lane)


@numba.njit(cache=True, nogil=True)
def _sonar_alone(cells, coarse, fine, geometry, pos, trig, radius, rows, beams, max_range,
                 step, k, reach, out, echo, near, now):
    """Bin and sense in one call, one lane: a small swarm's grid is not boxed for Python."""
    frame, shape, (cell, start, items, sorted_pos) = bin_columns(pos, reach)
    progress = np.zeros(2, np.int64)
    progress[1] = rows.shape[0]
    _rows(frame, shape, cell, start, items, sorted_pos, cells, coarse, fine, geometry, pos,
          trig, radius, rows, beams, max_range, step, k, reach, out, echo, near, now, progress,
          0)


def sonar(model: Any, state: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return launch(model, state)(rng)


def launch(model: Any, state: Any) -> Callable[[np.random.Generator], dict[str, np.ndarray]]:
    """Start the casts of ``state``; the call returned finishes them and draws the noise.

    With two lanes the helper's lane starts now, while the caller computes the sensors ahead of
    the sonar in the order (``compute_sensors``); the caller's lane runs in the finish, then
    the noise, at the sonar's place in the draws. One lane casts in the finish.
    """
    spec = model.sensors.sonar
    b = state.bodies
    beams = spec.beams
    n, nb = b.agent_pos.shape[0], beams.shape[0]
    max_range = float(spec.max_range)
    noise = model.sensors.noise["sonar"]
    true = np.full((n, nb), max_range)
    echo = np.zeros((n, nb), dtype=np.bool_)
    plan = plan_for(model.sensors, model.bodies)
    rows = plan.rows("sonar", b.agent_alive)
    command: SonarCommand | None = getattr(state, "sonar", None)
    if command is not None:
        rows = rows[command.listening()[rows]]
    cast_rest: Callable[[], None] = _nothing
    near: KeptNeighbours | None = None
    if rows.size:
        terrain = model.terrain
        step = float(spec.step if spec.step > 0 else 0.5 * min(terrain.spacing))
        pos = kernel_array(b.agent_pos)
        k = min(spec.neighbours, n - 1) if spec.bodies else 0
        reach = max_range + 2.0 * plan.radius_max
        t = tables(terrain)
        trig = _fan_trig(b, command, rows)
        near = _kept(plan, n, k) if rows.size >= KEEP_FROM else None
        rebuild, arrays, now = _kept_arguments(near, plan, pos)
        cast = (t.cells, t.coarse, t.fine, t.geometry, pos, trig, plan.radius, rows,
                plan.beams, max_range, step, k, reach, true, echo, arrays,
                now)  # the kernels' arguments
        if lanes.enabled(rows.size):
            grid = BodyGrid(pos, reach)
            progress = lanes.progress(rows.size)
            cast_rest = lanes.start(lambda lane: _sonar_lane(
                grid.frame, grid.shape, *grid.arrays, *cast, progress, lane), rows.size)
        else:
            cast_rest = lambda: _sonar_alone(*cast)  # noqa: E731

    def finish(rng: np.random.Generator) -> dict[str, np.ndarray]:
        try:
            cast_rest()
            if near is not None:
                near.end(rows, rebuild)
        finally:
            if near is not None:
                near.lock.release()
        # one reading per beam: a lost echo is one beam's
        measured = noise.apply(true.reshape(-1), rng, low=0.0, high=max_range).reshape(n, nb)
        _silence(measured, echo, max_range)
        return {"sonar": measured}

    return finish


def _nothing() -> None:
    return None


def _kept(plan: Any, n: int, k: int) -> KeptNeighbours:
    """The plan's kept candidates for ``k`` nearest of ``n`` bodies (new when ``k`` changed).

    A helper lane still finishing the last tick's row is waited for first: this tick may
    rewrite that row's candidates. The candidates are held (``lock``) until the finish; a
    computation in another thread meanwhile gets fresh ones of its own.
    """
    lanes.settle()
    near = plan.scratch.get("sonar")
    if near is None or (near.n, near.k) != (n, k):
        near = plan.scratch["sonar"] = KeptNeighbours(n, k)
    if not near.lock.acquire(blocking=False):  # another thread's sensing (a ctl set's check)
        near = KeptNeighbours(n, k)
        near.lock.acquire()
    return near


def _kept_arguments(near: KeptNeighbours | None, plan: Any,
                    pos: np.ndarray) -> tuple[bool, tuple[np.ndarray, ...], tuple[Any, ...]]:
    """``(rebuild, arrays, now)`` of the kernels for this tick's ``pos`` (None: keep nothing)."""
    if near is None:
        return False, _unkept(plan, pos.shape[0]), (0, 0.0, False)
    rebuild, slack = near.begin(pos)
    return rebuild, near.arrays, (near.epoch, slack, rebuild)


def _unkept(plan: Any, n: int) -> tuple[np.ndarray, ...]:
    """Kept candidates that hold none (every row asks the grid), for ``n`` bodies."""
    arrays = plan.scratch.get("sonar_unkept")
    if arrays is None or arrays[2].shape[0] != n:
        arrays = plan.scratch["sonar_unkept"] = (
            np.full((1, 1), -1, np.int64), np.zeros(1), np.full(n, -1, np.int64),
            np.full((1, 3), np.nan), np.zeros(n, np.bool_))
    return arrays


def _fan_trig(b: Any, command: SonarCommand | None, rows: np.ndarray) -> np.ndarray:
    """``(N, 4)`` trigonometry of each fan: the body's, turned by the agents' ``sonar_steer``.

    Unsteered, the bodies' own (cached) trigonometry; steered, the fan's yaw is ``heading +
    yaw`` and its pitch ``pitch + pitch`` (computed apart, so the cache the other sensors share
    keeps the bodies' angles).
    """
    if command is None or not command.steer[rows].any():
        return body_trig(b.agent_heading, b.agent_pitch)
    heading = np.asarray(b.agent_heading, dtype=np.float64) + command.steer[:, 0]
    pitch = np.asarray(b.agent_pitch, dtype=np.float64) + command.steer[:, 1]
    return np.ascontiguousarray(np.column_stack(
        [np.cos(heading), np.sin(heading), np.cos(pitch), np.sin(pitch)]))


def parse(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    return {"sonar": _sonar(table, where)}


def _sonar(sub: Mapping[str, Any], where: str) -> SonarSpec:
    beams = sub.get("beams", DEFAULT_BEAMS)
    if not isinstance(beams, (list, tuple)) or not beams:
        raise ScenarioError(f"{where}.beams", "expected a non-empty list of [azimuth, elevation]"
                            f" pairs in degrees, got {beams!r}")
    parsed = []
    for i, beam in enumerate(beams):
        ok = isinstance(beam, (list, tuple)) and len(beam) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
            and abs(v) <= 360.0 for v in beam)
        if not ok:
            raise ScenarioError(f"{where}.beams[{i}]", "expected [azimuth, elevation] in "
                                f"degrees (finite, |value| <= 360), got {beam!r}")
        parsed.append((float(beam[0]), float(beam[1])))
    return SonarSpec(
        beams_deg=tuple(parsed),
        max_range=read_float(sub, "max_range", 50.0, where=where, low=0.0, strict_low=True),
        bodies=read_bool(sub, "bodies", True, where=where),
        neighbours=_count(sub, "neighbours", 6, where),
        step=read_float(sub, "step", 0.0, where=where, low=0.0),
        ping_energy=read_float(sub, "ping_energy", DEFAULT_PING_ENERGY, where=where, low=0.0),
        steer_max=_steer_max(sub, where),
    )


def _steer_max(sub: Mapping[str, Any], where: str) -> tuple[float, float]:
    value = sub.get("steer_max", DEFAULT_STEER_MAX)
    ok = isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
        for v in value)
    if not ok or not (0 <= value[0] <= 180 and 0 <= value[1] <= 90):
        raise ScenarioError(f"{where}.steer_max", "expected [yaw, pitch] degrees with yaw in "
                            f"[0, 180] and pitch in [0, 90], got {value!r}")
    return float(value[0]), float(value[1])


def _count(sub: Mapping[str, Any], key: str, default: int, where: str) -> int:
    value = sub.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 1024:
        raise ScenarioError(f"{where}.{key}", f"expected an integer in 0..1024, got {value!r}")
    return value


def warm_up() -> None:
    """Compile the sonar's kernels (two lanes' and one lane's, on a tiny seabed), the silencing."""
    from shoal.world.terrain import Terrain

    t = tables(Terrain(np.full((3, 3), -10.0), spacing=(1.0, 1.0)))
    pos = np.array([[0.5, 0.5, -5.0], [1.5, 1.5, -5.0]])
    rows = np.arange(2, dtype=np.int64)
    true = np.full((2, 2), 5.0)
    echo = np.zeros((2, 2), dtype=np.bool_)
    trig = body_trig(np.zeros(2), np.zeros(2))
    near = KeptNeighbours(2, 1)
    cast = (t.cells, t.coarse, t.fine, t.geometry, pos, trig, np.full(2, 0.1), rows,
            np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), 5.0, 1.0, 1, 5.0, true, echo,
            near.arrays, (near.epoch, 0.0, True))
    _sonar_alone(*cast)
    grid = BodyGrid(pos, 5.0)
    _sonar_lane(grid.frame, grid.shape, *grid.arrays, *cast, lanes.progress(2), 0)
    _silence(true, echo, 5.0)


SENSOR = Sensor(
    name="sonar",
    keys=(SenseKey("sonar", "[float] (≤ 1024)", "m, from the hull",
                   "range along each beam to the first echo (terrain or another body's "
                   "sphere); `max_range` when nothing echoes, or when an agent commanding its "
                   "sonar did not ping"),),
    compute=sonar,
    launch=launch,
    noise=NoiseSpec(sigma=0.05, resolution=0.01, dropout=0.01),  # centimetres, a lost echo
    option_keys=("beams", "max_range", "bodies", "neighbours", "step", "ping_energy", "steer_max"),
    parse=parse,
    model_fields=True,
    warm_up=warm_up,
    example=lambda tick: {"sonar": [50.0, 21.5, 12.25, 50.0, 50.0]},
    join_params=lambda sensors: {
        "sonar_beams": [[float(az), float(el)] for az, el in sensors.sonar.beams_deg],
        "sonar_max_range": float(sensors.sonar.max_range),
        "sonar_ping_energy": float(sensors.sonar.ping_energy),
        "sonar_steer_max": [float(x) for x in sensors.sonar.steer_max]},
    summary="m per beam",
)
