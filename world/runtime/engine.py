"""The world model as the runtime sees it: one small interface over build, step and sensors.

:class:`Engine` is everything the world process needs from the model library; the process never
touches ``Model``/``State`` fields itself. :class:`ModelEngine` implements it with
``shoal.world.build`` (scenario -> model and initial state), ``shoal.world.step.step`` and
``shoal.world.sensors.compute_sensors``; the random streams are ``shoal.rng.stream(seed,
"world")`` for the step and ``stream(seed, "sensors")`` for the readings, so a lockstep run with
the same seed and the same actions gives the same states.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from shoal.world.actions import Actions
from shoal.world.kindinfo import kind_params
from shoal.world.runtime import sense_writer
from shoal.world.sensors import sonar_command


@dataclass(frozen=True)
class ClockSettings:
    """The scenario's ``[simulation]`` and ``[clock]`` values the world process runs by."""

    sim: str
    seed: int
    mode: str  # "lockstep" | "realtime"
    cycle: float  # wall-clock seconds per cycle in realtime; also the simulated dt
    lockstep_timeout: float
    join_timeout: float
    max_ticks: int | None  # stop after this many ticks (the scenario's duration), None: never


class Engine(Protocol):
    """The model library behind one world process (see :class:`ModelEngine`)."""

    n_agents: int
    dt: float
    kind_names: tuple[str, ...]  # every kind, index = the kind code in world/state
    slot_kinds: tuple[str, ...]  # the kind name of each agent slot (N,)
    tick: int
    time: float

    def slot_info(self, agent_id: int) -> dict[str, Any]:
        """Join data for a slot: ``pos``, ``heading``, ``sensors``, ``params``."""

    def sense_messages(self, ids: Sequence[int]) -> list[bytes]:
        """The packed ``sense`` message of each of ``ids`` for the current state.

        Each holds only that agent's kind's sensors: the bytes of ``protocol.encode("sense")``
        of ``SensorReadings.for_agent``.
        """

    def packed_senses(self, ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The messages of :meth:`sense_messages` back to back: ``(buffer, bounds)``.

        Message ``k`` is ``buffer[bounds[k]:bounds[k + 1]]``
        (:func:`shoal.world.runtime.sense_writer.packed_senses`).
        """

    def step(self, actions: Actions) -> None:
        """Advance one tick with ``actions``."""

    def state_arrays(self) -> dict[str, np.ndarray | None]:
        """Arrays for ``world/state`` (``droplets``/``slick`` None when that feature is off).

        See :func:`shoal.world.runtime.publish.state_message` for the names and shapes.
        """

    def step_events(self) -> list[dict[str, Any]]:
        """Events of the last step: ``collision``, and ``dock``/``undock`` transitions."""

    def set_alive(self, ids: Sequence[int], alive: bool) -> None:
        """Mark bodies alive or dead (a dead body gets no actuation and drifts)."""

    def terrain_message(self) -> dict[str, Any]:
        """The ``world/terrain`` payload."""

    def check_param(self, path: str, value: Any) -> str | None:
        """Why ``path = value`` cannot be set (None if it can)."""

    def set_param(self, path: str, value: Any) -> None:
        """Set a model parameter by dotted path (checked first with :meth:`check_param`)."""

    def params(self) -> dict[str, Any]:
        """The model parameters ``ctl set`` accepts, with their current values."""


class ModelEngine:
    """:class:`Engine` over the real model library, built from a parsed scenario.

    The seed is the scenario's ``[simulation] seed`` (override it with ``dataclasses.replace``
    on ``scenario.simulation`` before building).
    """

    def __init__(self, scenario: Any) -> None:
        from shoal.rng import stream
        from shoal.world.build import build_initial_state, build_model
        from shoal.world.sensors import compute_sensors
        from shoal.world.step import step

        self.scenario = scenario
        self.seed = int(scenario.simulation.seed)
        self.model = build_model(scenario)
        sense_writer.warm_up()
        self.state = build_initial_state(self.model, scenario)  # placements: stream "placement"
        self._step = step
        self._compute_sensors = compute_sensors
        self._rng_step = stream(self.seed, "world")
        self._rng_sense = stream(self.seed, "sensors")
        bodies = self.model.bodies
        self.n_agents = self.model.num_agents
        self.dt = float(self.model.dt)
        self.kind_names = tuple(bodies.kind_names)
        self.slot_kinds = tuple(self.kind_names[k] for k in np.asarray(bodies.agent_kind))
        self._slot_params = _slot_params(scenario, self.n_agents)
        self._params: dict[str, Any] | None = None
        self._docked = np.asarray(self.state.bodies.agent_docked)  # for dock/undock events

    @property
    def tick(self) -> int:
        return int(self.state.tick)

    @property
    def time(self) -> float:
        return float(self.state.time)

    def slot_info(self, agent_id: int) -> dict[str, Any]:
        b = self.state.bodies
        kind = self.model.bodies.kinds[int(self.model.bodies.agent_kind[agent_id])]
        return {
            "pos": [float(x) for x in b.agent_pos[agent_id]],
            "heading": float(b.agent_heading[agent_id]),
            "sensors": list(kind.sensors),
            "params": self._slot_params[agent_id],
            "kind_params": kind_params(kind, self.model.sensors),
        }

    def sense_messages(self, ids: Sequence[int]) -> list[bytes]:
        if not len(ids):
            return []
        readings = self._compute_sensors(self.model, self.state, self._rng_sense)
        return sense_writer.sense_messages(readings, ids, self.tick, self.time)

    def packed_senses(self, ids: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not len(ids):
            return sense_writer.no_senses()
        readings = self._compute_sensors(self.model, self.state, self._rng_sense)
        return sense_writer.packed_senses(readings, ids, self.tick, self.time)

    def step(self, actions: Actions) -> None:
        self.state = self._step(self.model, self.state, actions, self._rng_step)

    def state_arrays(self) -> dict[str, np.ndarray | None]:
        b = self.state.bodies
        f = self.model.features
        return {
            "kind": self.model.bodies.agent_kind,
            "pos": b.agent_pos,
            "vel": b.agent_vel,
            "heading": b.agent_heading,
            "battery": b.agent_battery,
            "alive": b.agent_alive,
            "emitting": b.agent_emitting,
            "droplets": _droplets(self.state.particles) if f.contaminants else None,
            "slick": _slick_nodes(self.state.slick) if f.slick else None,
            "slick_radius": _slick_radii(self.state.slick) if f.slick else None,
            "oil": _oil_totals(self.state.slick) if f.slick else None,
        }

    def step_events(self) -> list[dict[str, Any]]:
        b = self.state.bodies
        hit = np.flatnonzero(np.asarray(b.agent_impact) & np.asarray(b.agent_alive))
        events = [
            {"type": "collision", "id": int(i),
             "normal": [float(x) for x in b.agent_impact_normal[i]],
             "with": int(b.agent_contact[i])}
            for i in hit
        ]
        docked = np.asarray(b.agent_docked)
        if docked is not self._docked:  # the step keeps the same array when nothing docks
            for i in np.flatnonzero(docked != self._docked).tolist():
                before, now = int(self._docked[i]), int(docked[i])
                if before >= 0:
                    events.append({"type": "undock", "id": i, "node": before})
                if now >= 0:
                    events.append({"type": "dock", "id": i, "node": now})
            self._docked = docked
        return events

    def set_alive(self, ids: Sequence[int], alive: bool) -> None:
        if not len(ids):
            return
        b = self.state.bodies
        mask = np.array(b.agent_alive, dtype=bool, copy=True)
        mask[list(ids)] = alive
        bodies = dataclasses.replace(b, agent_alive=mask)
        # whoever holds the slot next starts with the always-on sonar, as before any ping
        sonar = sonar_command.rejoined(self.state.sonar, ids)
        self.state = dataclasses.replace(self.state, bodies=bodies, sonar=sonar)

    def terrain_message(self) -> dict[str, Any]:
        t = self.model.terrain
        ny, nx = t.heights.shape
        return {
            "v": 1, "nx": int(nx), "ny": int(ny),
            "origin": [float(t.origin[0]), float(t.origin[1])],
            "spacing": [float(t.spacing[0]), float(t.spacing[1])],
            "heights": np.ascontiguousarray(t.heights, dtype="<f8").tobytes(),
        }

    def check_param(self, path: str, value: Any) -> str | None:
        """Why ``path = value`` cannot be set (None: it can).

        Refused: a path not declared settable, a value out of its range, or one with which the
        readings of the current state would not all be finite (computed once, as a probe).
        """
        from shoal.world.runtime.params import ParamError, get_path, replace_path, settable

        spec = settable(path) if path in self.params() else None
        if spec is None:
            try:
                get_path(self.model, path)
                what = f"{path[:80]!r} cannot change during a run"
            except ParamError:
                what = f"unknown parameter {path[:80]!r}"
            return f"{what} (status.params lists the {len(self.params())} that can)"
        problem = spec.check(path, value)
        if problem is not None:
            return problem
        try:
            model = replace_path(self.model, path, value)
            readings = self._compute_sensors(model, self.state, np.random.default_rng(0))
        except ParamError as exc:
            return str(exc)
        except Exception as exc:  # noqa: BLE001 - a sub-model's own check refused the value
            return f"{path}: {exc}"
        bad = _non_finite_reading(readings)
        if bad is not None:
            return f"{path} = {value!r} would make the {bad} readings non-finite"
        return None

    def set_param(self, path: str, value: Any) -> None:
        from shoal.world.runtime.params import replace_path

        self.model = replace_path(self.model, path, value)
        self._params = None

    def params(self) -> dict[str, Any]:
        if self._params is None:
            from shoal.world.runtime.params import scalar_leaves, settable

            leaves = scalar_leaves(self.model.sensors, "sensors")
            self._params = {k: v for k, v in leaves.items() if settable(k) is not None}
        return self._params


def _non_finite_reading(readings: Any) -> str | None:
    """The first reading key holding ±inf, or NaN where NaN is not a dropout (None: none).

    A NaN in a sensor field is a reading lost to dropout (sent as nil); the signal's arrays
    have no dropout, so any NaN there would go out as NaN.
    """
    for key, array in readings.fields.items():
        if array.dtype.kind == "f" and np.isinf(array).any():
            return key
    for key, array in readings.signal.items():
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            return key
    return None


def _droplets(particles: Any) -> np.ndarray:
    """Active droplet positions ``(P, 3)``."""
    return np.asarray(particles.particle_pos)[np.asarray(particles.particle_active, dtype=bool)]


def _slick_nodes(slick: Any) -> np.ndarray:
    """Active slick nodes as ``(M, 3)``: x, y and the lens thickness volume / (pi r^2)."""
    active = np.asarray(slick.node_active, dtype=bool)
    xy = np.asarray(slick.node_pos)[active]
    radius = np.asarray(slick.node_radius)[active]
    volume = np.asarray(slick.node_volume)[active]
    thickness = np.divide(volume, np.pi * radius**2, out=np.zeros_like(volume), where=radius > 0)
    return np.column_stack([xy.reshape(-1, 2), thickness])


def _slick_radii(slick: Any) -> np.ndarray:
    """The active slick nodes' patch radii ``(M,)`` m, in the order of :func:`_slick_nodes`."""
    return np.asarray(slick.node_radius)[np.asarray(slick.node_active, dtype=bool)]


def _oil_totals(slick: Any) -> tuple[float, float, float]:
    """Oil that surfaced, was skimmed and was dispersed since the start (m³)."""
    return (float(slick.joined_volume), float(slick.recovered_volume),
            float(slick.dispersed_volume))


def _slot_params(scenario: Any, n: int) -> list[dict[str, Any]]:
    params: list[dict[str, Any]] = []
    for group in getattr(scenario, "agents", ()):
        count = int(getattr(group, "count", 1))
        table = dict(getattr(group, "params", {}) or {})
        params.extend([table] * count)
    return (params + [{}] * n)[:n]
