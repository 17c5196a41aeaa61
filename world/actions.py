"""Agents' actions: the one validation gate between the bus and the integrator.

An action is a MessagePack map with these keys (all optional):

- ``thrust``: ``[x, y, z]`` numbers in [-1, 1], fractions of the kind's ``thrust_max`` along the
  body axes (x forward, y left, z up);
- ``fins``: ``[yaw, pitch]`` numbers in [-1, 1];
- ``emit``: bool, switches the signal emitter on or off (it stays as last set);
- ``dock``: int, the id of an anchored node to transfer battery energy to, or -1 (none);
- ``sonar_ping``: bool, ping the sonar this tick (its echo is in the next sense); an agent that
  sends it at all commands its sonar from then on (docs/sensors.md, "The sonar as an actuator");
- ``sonar_steer``: ``[yaw, pitch]`` numbers in [-1, 1], the sonar fan's offset as fractions of
  the sonar's ``steer_max``;
- ``skim``: bool, runs the kind's skimmer this tick (:mod:`shoal.world.slick.response`);
- ``disperse``: bool, sprays the kind's dispersant this tick.

Within a tick, thrust, fins, dock, the ping and the fan's offset act only for the tick they are
sent in, and so do skim and disperse: a key left out means zero thrust, centred fins, no
docking, no ping, a centred fan, tools off.
``emit`` is a switch that keeps its last value.

:func:`validate_action` is the only function that turns such a map into values the physics
uses. A finite value outside its range is clipped and noted; a non-finite number, a wrong type,
a list of the wrong length or an unknown agent id rejects the whole action with the reason.
Envelope keys added by the protocol (``v``, ``tick``, ``t``, ``id``) are ignored; other unknown
keys are ignored with a note. The world's act intake
(:class:`shoal.world.runtime.ingress.ActInbox`) keeps the latest valid action per agent during a
cycle in an action table (one row per agent) and hands them to ``step`` as :class:`Actions`
arrays (:meth:`Actions.from_table`); its reader straight from the bytes
(:mod:`shoal.world.runtime.act_wire`) takes only acts this function takes unchanged, and writes
the same values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from shoal.protocol import actuation

ENVELOPE_KEYS = frozenset({"v", "tick", "t", "id"})
TOOL_KEYS = ("skim", "disperse")  # the oil-response switches: bools, off when absent
ACTION_KEYS = frozenset({"thrust", "fins", "emit", "dock", "sonar_ping", "sonar_steer",
                         *TOOL_KEYS})


@dataclass(frozen=True)
class ActionFields:
    """One agent's validated action for one tick.

    ``emit`` None leaves the emitter as it is; ``sonar_ping`` None: the act did not command the
    sonar.
    """

    thrust: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fins: tuple[float, float] = (0.0, 0.0)
    emit: bool | None = None
    dock: int = -1
    sonar_ping: bool | None = None
    sonar_steer: tuple[float, float] = (0.0, 0.0)
    skim: bool = False
    disperse: bool = False


@dataclass(frozen=True, eq=False)
class Actions:
    """All agents' actions for one tick, as arrays over the N agents.

    ``present (N,)`` marks agents that sent an action this tick (the others have no effect);
    ``emit_set (N,)`` marks agents whose action set the emitter to ``emit (N,)``;
    ``sonar_set (N,)`` those whose action carried ``sonar_ping`` (``sonar_ping (N,)``), which
    puts their sonar under their command; ``sonar_steer (N, 2)`` the fan's offset, in [-1, 1].
    """

    thrust: np.ndarray  # (N, 3) in [-1, 1]
    fins: np.ndarray  # (N, 2) in [-1, 1]
    emit: np.ndarray  # (N,) bool
    emit_set: np.ndarray  # (N,) bool
    dock: np.ndarray  # (N,) int, -1 for none
    present: np.ndarray  # (N,) bool
    sonar_ping: np.ndarray  # (N,) bool
    sonar_set: np.ndarray  # (N,) bool
    sonar_steer: np.ndarray  # (N, 2) in [-1, 1]
    skim: np.ndarray | None = None  # (N,) bool, None: nobody skims
    disperse: np.ndarray | None = None  # (N,) bool, None: nobody disperses

    @classmethod
    def none(cls, n: int) -> Actions:
        """No agent acts."""
        return cls(
            thrust=np.zeros((n, 3)),
            fins=np.zeros((n, 2)),
            emit=np.zeros(n, bool),
            emit_set=np.zeros(n, bool),
            dock=np.full(n, -1, dtype=np.int64),
            present=np.zeros(n, bool),
            sonar_ping=np.zeros(n, bool),
            sonar_set=np.zeros(n, bool),
            sonar_steer=np.zeros((n, 2)),
        )

    @classmethod
    def from_fields(cls, n: int, fields: Mapping[int, ActionFields]) -> Actions:
        """Arrays from validated per-agent fields keyed by agent id."""
        table = action_table(n)
        for agent_id, f in fields.items():
            put_fields(table, agent_id, f)
        return cls.from_table(table)

    @classmethod
    def from_table(cls, table: np.ndarray) -> Actions:
        """Arrays from an :func:`action_table` (one row per agent, as the act intake fills it)."""
        return cls(
            thrust=np.ascontiguousarray(table[:, THRUST:THRUST + 3]),
            fins=np.ascontiguousarray(table[:, FINS:FINS + 2]),
            emit=table[:, EMIT] == 1.0,
            emit_set=table[:, EMIT] >= 0.0,
            dock=table[:, DOCK].astype(np.int64),
            present=table[:, PRESENT] != 0.0,
            sonar_ping=table[:, SONAR_PING] == 1.0,
            sonar_set=table[:, SONAR_PING] >= 0.0,
            sonar_steer=np.ascontiguousarray(table[:, SONAR_STEER:SONAR_STEER + 2]),
            skim=table[:, SKIM] != 0.0,
            disperse=table[:, DISPERSE] != 0.0,
        )


THRUST, FINS, EMIT, DOCK, PRESENT, SONAR_PING, SONAR_STEER, SKIM, DISPERSE = (
    0, 3, 5, 6, 7, 8, 9, 11, 12)
TABLE_WIDTH = 13
"""Columns of an action table row: thrust x, y, z, fins yaw, pitch, emit (-1: left as it is,
0: off, 1: on), dock (-1: none), present (1: the agent acted), sonar_ping (-1: not commanded,
0: no ping, 1: ping), sonar_steer yaw, pitch, skim and disperse (1: on). One float64 row per
agent is what the act intake writes per accepted act, in Python or straight from the bytes
(:mod:`shoal.world.runtime.act_wire`), and :meth:`Actions.from_table` reads."""


def action_table(n: int) -> np.ndarray:
    """An action table of ``n`` agents that acted not at all (:data:`TABLE_WIDTH` columns)."""
    table = np.zeros((n, TABLE_WIDTH))
    table[:, EMIT] = -1.0
    table[:, DOCK] = -1.0
    table[:, SONAR_PING] = -1.0
    return table


def put_fields(table: np.ndarray, agent_id: int, f: ActionFields) -> None:
    """Write one agent's validated action into its row of an action table."""
    emit = -1.0 if f.emit is None else float(f.emit)
    ping = -1.0 if f.sonar_ping is None else float(f.sonar_ping)
    table[agent_id] = (*f.thrust, *f.fins, emit, float(f.dock), 1.0, ping, *f.sonar_steer,
                       float(f.skim), float(f.disperse))


class _Rejected(Exception):
    """Raised inside validation to reject the whole action with a reason."""


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _unit_vector(key: str, value: object, length: int, problems: list[str]) -> tuple:
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or value.dtype.kind not in "iuf":
            raise _Rejected(f"{key}: expected {length} numbers, got an array of {value.dtype}")
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise _Rejected(f"{key}: expected a list of {length} numbers, got {type(value).__name__}")
    if len(value) != length:
        raise _Rejected(f"{key}: expected {length} numbers, got {len(value)} items")
    out = []
    for k, v in enumerate(value):
        if not _is_number(v):
            raise _Rejected(f"{key}[{k}]: expected a number, got {type(v).__name__}")
        x = float(v)
        if not math.isfinite(x):
            raise _Rejected(f"{key}[{k}]: expected a finite number, got {x}")
        if not actuation.within(x):
            clipped = actuation.clip(x)
            problems.append(f"{key}[{k}]: {x} is outside [{actuation.LOW:g}, "
                            f"{actuation.HIGH:g}], clipped to {clipped}")
            x = clipped
        out.append(x)
    return tuple(out)


def _switch(key: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise _Rejected(f"{key}: expected true or false, got {type(value).__name__}")
    return bool(value)


def validate_action(fields: object, n_agents: int) -> tuple[ActionFields | None, list[str]]:
    """Check one action map; return the validated fields (None if rejected) and the problems.

    Every problem is a short sentence naming the key. Clipping keeps the action; a rejection
    returns ``(None, [reason])``.
    """
    problems: list[str] = []
    if not isinstance(fields, Mapping):
        return None, [f"act: expected a map, got {type(fields).__name__}"]
    try:
        for key in fields:
            if not isinstance(key, str):
                raise _Rejected(f"act: keys must be strings, got {key!r:.40}")
        for key in sorted(set(fields) - ACTION_KEYS - ENVELOPE_KEYS):
            problems.append(f"act.{key:.40}: unknown action key, ignored")
        thrust = (0.0, 0.0, 0.0)
        fins = (0.0, 0.0)
        emit = None
        dock = -1
        sonar_ping = None
        sonar_steer = (0.0, 0.0)
        tools = {name: _switch(f"act.{name}", fields[name])
                 for name in TOOL_KEYS if fields.get(name) is not None}
        if "thrust" in fields:
            thrust = _unit_vector("act.thrust", fields["thrust"], 3, problems)
        if "fins" in fields:
            fins = _unit_vector("act.fins", fields["fins"], 2, problems)
        if "emit" in fields:
            value = fields["emit"]
            if not isinstance(value, (bool, np.bool_)):
                raise _Rejected(f"act.emit: expected true or false, got {type(value).__name__}")
            emit = bool(value)
        if fields.get("sonar_ping") is not None:
            value = fields["sonar_ping"]
            if not isinstance(value, (bool, np.bool_)):
                raise _Rejected(f"act.sonar_ping: expected true or false, "
                                f"got {type(value).__name__}")
            sonar_ping = bool(value)
        if fields.get("sonar_steer") is not None:
            sonar_steer = _unit_vector("act.sonar_steer", fields["sonar_steer"], 2, problems)
        if "dock" in fields and fields["dock"] is not None:
            value = fields["dock"]
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise _Rejected(f"act.dock: expected an agent id (integer) or -1, "
                                f"got {value!r:.40}")
            dock = int(value)
            if not -1 <= dock < n_agents:
                raise _Rejected(f"act.dock: no agent {dock} (ids are 0..{n_agents - 1}, or -1)")
    except _Rejected as rejected:
        return None, [str(rejected)]
    return ActionFields(thrust=thrust, fins=fins, emit=emit, dock=dock, sonar_ping=sonar_ping,
                        sonar_steer=sonar_steer, **tools), problems
