"""Agent bodies: per-agent constant arrays and per-tick state, from the scenario's kinds.

The kinds (:class:`~shoal.world.kinds.KindSpec`, one per ``[kinds.<name>]`` table) describe
types of agent. :class:`BodyModel` spreads them over the agents as arrays (structure of arrays,
shape ``(N,)`` or ``(N, 3)``), so that physics is a handful of vectorised numpy operations
whatever the number of agents. :class:`BodyState` holds what changes each tick. A dead agent is
masked by ``agent_alive``; its body stays in the arrays and drifts.

Units: kilograms, metres, seconds, newtons, watts, joules; angles in radians.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from shoal.world.kinds import KindSpec


@dataclass(frozen=True, eq=False)
class BodyModel:
    """Per-agent constants, one entry per agent id (arrays of shape ``(N,)`` or ``(N, 3)``).

    ``agent_drag_factor = 0.5 * C_d * A`` (m²): the drag force is
    ``-rho * agent_drag_factor * |u| * u``.
    """

    kinds: tuple[KindSpec, ...]
    kind_names: tuple[str, ...]
    agent_kind: np.ndarray  # (N,) int index into kinds
    agent_mass: np.ndarray
    agent_radius: np.ndarray
    agent_volume: np.ndarray
    agent_drag_area: np.ndarray
    agent_drag_coefficient: np.ndarray
    agent_added_mass: np.ndarray  # (N,) added-mass coefficient C_a (0.5 for a sphere)
    agent_drag_factor: np.ndarray
    agent_thrust_max: np.ndarray  # (N, 3) N along body x (forward), y (left), z (up)
    agent_speed_max: np.ndarray
    agent_fin_gain: np.ndarray
    agent_pitch_max: np.ndarray
    agent_battery_capacity: np.ndarray
    agent_battery_initial: np.ndarray
    agent_drain_coefficient: np.ndarray
    agent_thrust_power_speed: np.ndarray
    agent_hotel_power: np.ndarray
    agent_emit_power: np.ndarray
    agent_mobile: np.ndarray  # (N,) bool
    agent_anchored: np.ndarray  # (N,) bool
    agent_held: np.ndarray  # (N,) bool: anchored with tether_length 0
    agent_tethered: np.ndarray  # (N,) bool: anchored with tether_length > 0
    agent_emitter: np.ndarray  # (N,) bool
    agent_dock_range: np.ndarray
    agent_dock_rate: np.ndarray
    agent_dock_efficiency: np.ndarray
    agent_tether_length: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(self.agent_mass.shape[0])

    @cached_property
    def agent_inv_mass(self) -> np.ndarray:
        """``1 / agent_mass`` ``(N,)``."""
        return 1.0 / self.agent_mass

    @cached_property
    def agent_contact_inv_mass(self) -> np.ndarray:
        """``1 / m`` ``(N,)`` for contacts: 0 for nodes held in place (they do not give way)."""
        return np.where(self.agent_held, 0.0, 1.0 / self.agent_mass)

    @cached_property
    def agent_volume_per_mass(self) -> np.ndarray:
        """``V / m`` ``(N,)`` m³/kg (buoyancy per unit weight is ``rho V / m``)."""
        return self.agent_volume / self.agent_mass

    @cached_property
    def agent_drag_per_mass(self) -> np.ndarray:
        """``(C_d A / 2) / m`` ``(N,)`` m²/kg."""
        return self.agent_drag_factor / self.agent_mass

    @cached_property
    def agent_speed_max_sq(self) -> np.ndarray:
        return self.agent_speed_max * self.agent_speed_max

    @cached_property
    def radius_max(self) -> float:
        return float(self.agent_radius.max(initial=0.0))

    @cached_property
    def any_held(self) -> bool:
        return bool(self.agent_held.any())

    @cached_property
    def any_tethered(self) -> bool:
        return bool(self.agent_tethered.any())

    @cached_property
    def free_body(self) -> np.ndarray:
        """``(N,)`` bool: bodies that move (every kind except nodes held in place)."""
        return ~self.agent_held

    @classmethod
    def from_kinds(cls, kinds: Sequence[KindSpec], agent_kind_names: Sequence[str]) -> BodyModel:
        """Lay ``kinds`` out over agents; ``agent_kind_names[i]`` is agent ``i``'s kind."""
        kinds = tuple(kinds)
        names = tuple(k.name for k in kinds)
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate kind names in {names}")
        index = {n: k for k, n in enumerate(names)}
        missing = sorted({n for n in agent_kind_names if n not in index})
        if missing:
            raise ValueError(f"agents use undeclared kinds {missing}; declared: {list(names)}")
        agent_kind = np.array([index[n] for n in agent_kind_names], dtype=np.int64)

        def per_agent(attr: str, dtype: type = np.float64) -> np.ndarray:
            table = np.array([getattr(k, attr) for k in kinds], dtype=dtype)
            if not kinds:
                table = table.reshape((0, 3) if attr == "thrust_max" else (0,))
            return np.ascontiguousarray(table[agent_kind])

        anchored = per_agent("anchored", bool)
        tether = per_agent("tether_length")
        return cls(
            kinds=kinds,
            kind_names=names,
            agent_kind=agent_kind,
            agent_mass=per_agent("mass"),
            agent_radius=per_agent("radius"),
            agent_volume=per_agent("volume"),
            agent_drag_area=per_agent("drag_area"),
            agent_drag_coefficient=per_agent("drag_coefficient"),
            agent_drag_factor=0.5 * per_agent("drag_coefficient") * per_agent("drag_area"),
            agent_added_mass=per_agent("added_mass"),
            agent_thrust_max=per_agent("thrust_max"),
            agent_speed_max=per_agent("speed_max"),
            agent_fin_gain=per_agent("fin_gain"),
            agent_pitch_max=per_agent("pitch_max"),
            agent_battery_capacity=per_agent("battery_capacity"),
            agent_battery_initial=per_agent("battery_initial"),
            agent_drain_coefficient=per_agent("drain_coefficient"),
            agent_thrust_power_speed=per_agent("thrust_power_speed"),
            agent_hotel_power=per_agent("hotel_power"),
            agent_emit_power=per_agent("emit_power"),
            agent_mobile=per_agent("mobile", bool),
            agent_anchored=anchored,
            agent_held=anchored & (tether <= 0),
            agent_tethered=anchored & (tether > 0),
            agent_emitter=per_agent("emits_signal", bool),
            agent_dock_range=per_agent("dock_range"),
            agent_dock_rate=per_agent("dock_rate"),
            agent_dock_efficiency=per_agent("dock_efficiency"),
            agent_tether_length=tether,
        )


@dataclass(frozen=True, eq=False)
class BodyState:
    """Per-tick body state (arrays over all N agents; never mutate an input state's arrays).

    ``agent_heading`` is yaw in radians counter-clockwise from east, ``agent_pitch`` nose-up
    positive. ``agent_acc`` is the last step's mean acceleration ``(v_new - v_old) / dt``
    (collisions included). ``agent_impact`` / ``agent_impact_normal`` record a terrain impact in
    the last step and the struck triangle's upward unit normal (zeros otherwise).
    ``agent_anchor`` is the mooring point of tethered nodes (unused for other kinds).
    ``agent_power`` is the electrical power drawn in the last step (W). ``agent_contact`` is
    the agent each body struck in the last step (-1: none); such a contact also sets
    ``agent_impact`` and the contact's normal.
    """

    agent_pos: np.ndarray  # (N, 3) m
    agent_vel: np.ndarray  # (N, 3) m/s
    agent_heading: np.ndarray  # (N,) rad
    agent_pitch: np.ndarray  # (N,) rad
    agent_battery: np.ndarray  # (N,) J
    agent_alive: np.ndarray  # (N,) bool
    agent_acc: np.ndarray  # (N, 3) m/s²
    agent_impact: np.ndarray  # (N,) bool
    agent_impact_normal: np.ndarray  # (N, 3)
    agent_emitting: np.ndarray  # (N,) bool
    agent_docked: np.ndarray  # (N,) int: node a vehicle transferred energy to, or -1
    agent_anchor: np.ndarray  # (N, 3) m
    agent_power: np.ndarray  # (N,) W
    agent_contact: np.ndarray  # (N,) int: the agent struck in the last step, or -1


def initial_bodies(
    model_b: BodyModel,
    pos: np.ndarray,
    heading: np.ndarray | None = None,
    *,
    pitch: np.ndarray | None = None,
    vel: np.ndarray | None = None,
    battery: np.ndarray | None = None,
    alive: np.ndarray | None = None,
    anchor: np.ndarray | None = None,
    terrain: object | None = None,
) -> BodyState:
    """The bodies at tick 0: at ``pos (N, 3)``, at rest, batteries at each kind's initial charge.

    Tethered nodes are moored at ``anchor (N, 3)`` when given, else on the seabed below their
    position when ``terrain`` is given (``terrain.height_at``), else at their position.
    """
    n = model_b.num_agents
    pos = np.array(pos, dtype=np.float64).reshape(n, 3)
    if not np.all(np.isfinite(pos)):
        raise ValueError("initial positions must be finite")

    def vector(value: np.ndarray | None, shape: tuple, default: float | np.ndarray) -> np.ndarray:
        if value is None:
            return np.broadcast_to(np.asarray(default, dtype=np.float64), shape).copy()
        return np.array(value, dtype=np.float64).reshape(shape)

    if anchor is None:
        anchor = pos.copy()
        if terrain is not None and n:
            anchor[:, 2] = terrain.height_at(pos[:, :2])  # type: ignore[attr-defined]
    return BodyState(
        agent_pos=pos,
        agent_vel=vector(vel, (n, 3), 0.0),
        agent_heading=vector(heading, (n,), 0.0),
        agent_pitch=vector(pitch, (n,), 0.0),
        agent_battery=vector(battery, (n,), model_b.agent_battery_initial),
        agent_alive=np.ones(n, bool) if alive is None else np.array(alive, bool).reshape(n),
        agent_acc=np.zeros((n, 3)),
        agent_impact=np.zeros(n, bool),
        agent_impact_normal=np.zeros((n, 3)),
        agent_emitting=np.zeros(n, bool),
        agent_docked=np.full(n, -1, dtype=np.int64),
        agent_anchor=np.array(anchor, dtype=np.float64).reshape(n, 3),
        agent_power=np.zeros(n),
        agent_contact=np.full(n, -1, dtype=np.int64),
    )
