"""What a Python behaviour sees and returns: ``Behaviour``, ``Reading``, ``Action``, messages.

A behaviour is a small class: the runner calls ``setup(info)`` once after the agent has joined,
then ``act(reading)`` once per sense (one per tick), and sends the returned ``Action`` on
``act/<id>`` with the sense's tick. Optional hooks:

- ``evaluate() -> dict`` — the agent's internal parameters for evaluation mode, published on
  ``eval/<id>`` every ``eval_interval`` simulated seconds (numbers, strings, booleans);
- ``messages() -> list[Tx]`` — messages to send through the router (``tx/<id>``) after each act;
- ``on_message(rx: Rx)`` — a message the router delivered (``rx/<id>``), called before the next
  ``act``.

Readings follow docs/sensors.md (body frame: x forward, y left, z up); actions follow
protocol/SPEC.md §4.4 (thrust and fins in [-1, 1], ``emit`` a switch that keeps its value,
``dock`` an agent id or -1, ``sonar_ping`` and ``sonar_steer`` the sonar as an actuator).
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from shoal.errors import ScenarioError
from shoal.protocol import actuation


@dataclass(frozen=True)
class AgentInfo:
    """The world's join reply: who this agent is and how the world runs.

    ``params`` merges the scenario group's ``params`` with ``--params`` (the latter win);
    ``kind_params`` is the kind's physical parameters (SPEC §4.2: ``thrust_max``, ``fin_gain``,
    the sonar's ``sonar_beams``, ``sonar_ping_energy``, ``sonar_steer_max``, ...).
    """

    id: int
    kind: str
    sim: str
    pos: tuple[float, float, float]
    heading: float
    dt: float
    tick: int
    mode: str
    sensors: tuple[str, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    kind_params: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_reply(
        cls, reply: Mapping[str, Any], extra: Mapping[str, Any] | None = None
    ) -> AgentInfo:
        params = dict(reply.get("params") or {})
        params.update(extra or {})
        return cls(
            id=int(reply["id"]),
            kind=str(reply["kind"]),
            sim=str(reply["sim"]),
            pos=tuple(float(x) for x in reply["pos"]),  # type: ignore[arg-type]
            heading=float(reply["heading"]),
            dt=float(reply["dt"]),
            tick=int(reply["tick"]),
            mode=str(reply["mode"]),
            sensors=tuple(reply.get("sensors") or ()),
            params=params,
            kind_params=dict(reply.get("kind_params") or {}),
        )


class Reading:
    """One ``sense/<id>`` message: ``tick``, simulated ``time`` and the ``sensors`` map.

    ``reading["pressure"]`` raises KeyError for a sensor the kind does not carry;
    ``reading.get("pressure")`` returns None for that and for a reading lost to dropout.
    """

    __slots__ = ("id", "tick", "time", "sensors")

    def __init__(self, agent_id: int, tick: int, time: float, sensors: dict[str, Any]) -> None:
        self.id = agent_id
        self.tick = tick
        self.time = time
        self.sensors = sensors

    def __getitem__(self, name: str) -> Any:
        return self.sensors[name]

    def get(self, name: str, default: Any = None) -> Any:
        value = self.sensors.get(name)
        return default if value is None else value

    def __contains__(self, name: str) -> bool:
        return name in self.sensors

    def __repr__(self) -> str:
        return f"Reading(id={self.id}, tick={self.tick}, time={self.time:g}, {self.sensors!r})"


@dataclass(slots=True)
class Action:
    """One tick's actuation. ``thrust`` (x, y, z) and ``fins`` (yaw, pitch) in [-1, 1].

    ``emit`` None leaves the emitter as it is; ``dock`` None (or -1) docks with nobody.
    ``sonar_ping`` True pings the sonar (the echo is in the next reading; each ping costs the
    kind's ``sonar_ping_energy``); sending it at all, True or False, puts the sonar under the
    behaviour's command, so that it reads only after pings (None, the default, never does:
    the always-on sonar). ``sonar_steer`` (yaw, pitch) in [-1, 1] turns the fan by that
    fraction of the kind's ``sonar_steer_max`` for the next reading (docs/sensors.md, "The
    sonar as an actuator"). ``skim`` / ``disperse`` True run the kind's skimmer / dispersant
    this tick (sent only when True: absent means off, SPEC §4.4; the tools' parameters are in
    ``kind_params``).
    """

    thrust: tuple[float, float, float] | list[float] = (0.0, 0.0, 0.0)
    fins: tuple[float, float] | list[float] = (0.0, 0.0)
    emit: bool | None = None
    dock: int | None = None
    sonar_ping: bool | None = None
    sonar_steer: tuple[float, float] | list[float] | None = None
    skim: bool = False
    disperse: bool = False

    def message(self, agent_id: int, tick: int) -> dict[str, Any]:
        """The ``act`` payload map (canonical key order, plain floats, values clipped)."""
        tx, ty, tz = self.thrust
        msg: dict[str, Any] = {
            "v": 1,
            "id": agent_id,
            "tick": tick,
            "thrust": [_unit(tx), _unit(ty), _unit(tz)],
        }
        fy, fp = self.fins
        if fy or fp:
            msg["fins"] = [_unit(fy), _unit(fp)]
        if self.emit is not None:
            msg["emit"] = bool(self.emit)
        if self.dock is not None:
            msg["dock"] = int(self.dock)
        if self.sonar_ping is not None:
            msg["sonar_ping"] = bool(self.sonar_ping)
        if self.sonar_steer is not None:
            sy, sp = self.sonar_steer
            msg["sonar_steer"] = [_unit(sy), _unit(sp)]
        for tool in ("skim", "disperse"):
            if getattr(self, tool):
                msg[tool] = True
        return msg

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Action):
            return NotImplemented
        return (
            tuple(self.thrust) == tuple(other.thrust)
            and tuple(self.fins) == tuple(other.fins)
            and self.emit == other.emit
            and self.dock == other.dock
            and self.sonar_ping == other.sonar_ping
            and _steer(self.sonar_steer) == _steer(other.sonar_steer)
            and (self.skim, self.disperse) == (other.skim, other.disperse)
        )

    def __repr__(self) -> str:
        sonar = ""
        if self.sonar_ping is not None or self.sonar_steer is not None:
            sonar = f", sonar_ping={self.sonar_ping}, sonar_steer={self.sonar_steer}"
        sonar += "".join(f", {t}=True" for t in ("skim", "disperse") if getattr(self, t))
        return (f"Action(thrust={self.thrust}, fins={self.fins}, emit={self.emit}, "
                f"dock={self.dock}{sonar})")


def _steer(steer: Any) -> tuple[float, ...] | None:
    return None if steer is None else tuple(steer)


def _unit(x: float) -> float:
    """``x`` as a float in [-1, 1] (SPEC §4.4); a NaN becomes 0 (never sent as NaN)."""
    x = float(x)
    if x != x:
        return 0.0
    return actuation.clip(x)


@dataclass(frozen=True)
class Tx:
    """A message to send through the router: ``medium`` acoustic|optical, ``dst`` -1 = all."""

    data: bytes
    dst: int = -1
    medium: str = "acoustic"


@dataclass(frozen=True)
class Rx:
    """A message the router delivered, with what the modem measured (SPEC §4.12)."""

    src: int
    frame: int
    medium: str
    data: bytes
    time_sent: float
    time: float
    snr_db: float
    level_db: float
    corrupted: bool

    @classmethod
    def from_message(cls, msg: Mapping[str, Any]) -> Rx:
        return cls(
            src=int(msg["src"]), frame=int(msg["frame"]), medium=str(msg["medium"]),
            data=bytes(msg["data"]), time_sent=float(msg["time_sent"]), time=float(msg["time"]),
            snr_db=float(msg["snr_db"]), level_db=float(msg["level_db"]),
            corrupted=bool(msg["corrupted"]),
        )


class Behaviour:
    """Base class of Python behaviours: override ``act`` (and any optional hook).

    ``self.info`` (an :class:`AgentInfo`) and ``self.params`` are set before ``setup`` runs.
    """

    info: AgentInfo
    params: Mapping[str, Any]
    accepts: ClassVar[tuple[str, ...] | None] = None
    """The ``params`` keys this behaviour reads. A key it does not list is an error found by
    ``shoal run``/``shoal check`` before any process starts and by ``shoal agent --params``,
    and a warning at ``bind`` (a hand-started world's scenario); None (a behaviour that does not
    say) leaves its params unchecked."""

    def setup(self, info: AgentInfo) -> None:
        """Called once after joining; ``info.params`` holds the scenario's parameters."""

    def act(self, reading: Reading) -> Action:
        """The action for this reading's tick."""
        return Action()

    def evaluate(self) -> dict[str, Any] | None:
        """Internal parameters for evaluation mode (``eval/<id>``), or None for none."""
        return None

    def messages(self) -> list[Tx]:
        """Messages to send after this tick's act."""
        return []

    def on_message(self, rx: Rx) -> None:
        """A delivered message (runs before the next ``act``)."""

    def bind(self, info: AgentInfo) -> None:
        """Set ``info`` and ``params``, then call ``setup`` (the runner calls this)."""
        try:  # the world's params: shoal run / shoal check reject a bad key before this
            check_params(type(self), info.params, f"agent {info.id}: params")
        except ScenarioError as exc:  # a hand-started world's scenario: say it, carry on
            print(f"warning: {exc}", file=sys.stderr, flush=True)
        self.info = info
        self.params = info.params
        self.setup(info)


def overrides(behaviour: Behaviour, name: str) -> bool:
    """Whether ``behaviour``'s class overrides the base class's hook ``name``."""
    return getattr(type(behaviour), name, None) is not getattr(Behaviour, name)


def param(params: Mapping[str, Any], name: str, default: Any, kind: type = float) -> Any:
    """``params[name]`` as ``kind`` (default when absent), with an error naming the parameter."""
    value = params.get(name, default)
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"params.{name}: expected true or false, got {value!r}")
        return value
    try:
        return kind(value)
    except (TypeError, ValueError):
        raise ValueError(f"params.{name}: expected a {kind.__name__}, got {value!r}") from None


def read_params(target: object, params: Mapping[str, Any], defaults: Mapping[str, Any]) -> None:
    """Set ``target.<name>`` to ``params[name]`` for each name of ``defaults``, as its type.

    A behaviour declares each param once, with its default (whose type is the param's), and
    derives ``accepts`` from the same mapping, so reading a param and accepting it cannot part.
    """
    for name, default in defaults.items():
        setattr(target, name, param(params, name, default, type(default)))


def check_params(cls: type, params: Mapping[str, Any], where: str) -> None:
    """ScenarioError for the first key of ``params`` that ``cls.accepts`` does not list.

    The message names the key (``where.key``), suggests the closest accepted key and lists all.
    """
    accepts = getattr(cls, "accepts", None)
    if accepts is None:
        return
    for key in params:
        if key in accepts:
            continue
        close = difflib.get_close_matches(key, accepts, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ScenarioError(f"{where}.{key}", f"{cls.__name__} has no parameter {key!r}; "
                            f"{hint}it accepts {', '.join(accepts) or 'none'}")
