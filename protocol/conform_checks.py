"""The conformance checker's bookkeeping: the report, the act log and synthetic readings.

Pure logic with no networking, so the rules that decide pass or fail are unit-testable.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from shoal.errors import ProtocolError
from shoal.protocol import actuation, keys
from shoal.protocol.schema import VERSION
from shoal.protocol.sense_keys import SENSORS as BUILTIN_SENSORS

SENSOR_SUITE: tuple[str, ...] = tuple(name for name, _ in BUILTIN_SENSORS)
"""Every built-in sensor name; the checker sends all of them unless told a suite."""

PASS, FAIL, WARN, SKIP = "PASS", "FAIL", "WARN", "SKIP"


@dataclass
class Report:
    """Checks in the order they ran: ``(status, name, detail)``."""

    checks: list[tuple[str, str, str]] = field(default_factory=list)

    def ok(self, name: str, detail: str = "") -> None:
        self.checks.append((PASS, name, detail))

    def fail(self, name: str, detail: str = "") -> None:
        self.checks.append((FAIL, name, detail))

    def warn(self, name: str, detail: str = "") -> None:
        self.checks.append((WARN, name, detail))

    def check(self, passed: bool, name: str, detail: str = "", *, soft: bool = False) -> None:
        """PASS, or FAIL (WARN when ``soft``)."""
        self.checks.append((PASS if passed else (WARN if soft else FAIL), name, detail))

    def skip_rest(self, reason: str) -> None:
        self.checks.append((SKIP, "sense/act exchange", f"not run: {reason}"))

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(s != FAIL for s, _, _ in self.checks)

    def counts(self) -> Counter[str]:
        return Counter(s for s, _, _ in self.checks)

    def render(self) -> str:
        lines = [f"{s}  {n}" + (f" — {d}" if d else "") for s, n, d in self.checks]
        c = self.counts()
        verdict = "conforms" if self.passed else "DOES NOT CONFORM"
        lines.append(f"{verdict}: {c[PASS]} passed, {c[FAIL]} failed, {c[WARN]} warnings, "
                     f"{c[SKIP]} skipped")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {"passed": self.passed,
                "checks": [{"status": s, "name": n, "detail": d} for s, n, d in self.checks]}


def synthetic_sensors(suite: tuple[str, ...], tick: int,
                      sensors: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Plausible readings for every sensor in ``suite`` (layout of docs/sensors.md).

    Each sensor's example reading (``Sensor.example_reading``) from ``sensors``, its
    descriptions by name (default: the built-ins; a scenario's own sensors come from its
    catalog). Includes an unknown sensor key, which agents must ignore. Deterministic in
    ``tick``.
    """
    if sensors is None:
        sensors = builtin_sensors()
    out: dict[str, Any] = {}
    for name in suite:
        sensor = sensors.get(name)
        if sensor is not None:
            out.update(sensor.example_reading(tick))
    out["conformance_unknown_sensor"] = [1, "ignore me"]
    return out


def builtin_sensors() -> dict[str, Any]:
    """The built-in sensors' descriptions by name (``shoal.world.sensors.registry``)."""
    from shoal.world.sensors.registry import builtin

    return {s.name: s for s in builtin()}


@dataclass
class ActLog:
    """Everything received on ``act/*`` during a run, classified against the rules of SPEC §4.4."""

    agent_id: int
    answered: Counter[int] = field(default_factory=Counter)
    decode_errors: list[str] = field(default_factory=list)
    wrong_key: list[str] = field(default_factory=list)
    id_mismatch: list[str] = field(default_factory=list)
    bad_tick: list[str] = field(default_factory=list)
    out_of_range: list[str] = field(default_factory=list)
    early: int = 0
    total: int = 0
    pings: list[int] = field(default_factory=list)
    """Ticks whose act pinged the sonar (``sonar_ping: true``)."""
    commanded_at: int | None = None
    """The tick of the first act carrying ``sonar_ping``: the sonar is the agent's from then."""
    quiet: int = 0
    """Senses sent with the sonar's "no reading" form (no ping in the act before)."""

    def add(self, key: str, payload: bytes, tick: int | None,
            decode_act: Callable[..., dict[str, Any]]) -> None:
        """Classify one act received while the sense of ``tick`` was current (None: before)."""
        self.total += 1
        try:
            key_id = keys.parse_id(key, "act")
        except ProtocolError as exc:
            self.wrong_key.append(str(exc))
            return
        if key_id != self.agent_id:
            self.wrong_key.append(f"act on {key} (the agent was given id {self.agent_id})")
        try:
            msg = decode_act(payload)
        except ProtocolError as exc:
            self.decode_errors.append(str(exc))
            return
        if msg["id"] != key_id:
            self.id_mismatch.append(f"id {msg['id']} on {key}")
        if tick is None:
            self.early += 1
            return
        if msg["tick"] != tick:
            self.bad_tick.append(f"tick {msg['tick']} while the current sense was tick {tick}")
            return
        self.answered[tick] += 1
        for name in ("thrust", "fins", "sonar_steer"):
            if not actuation.within(*msg.get(name, ())):
                self.out_of_range.append(f"{name} {msg[name]} at tick {tick}")
        if "sonar_ping" in msg:
            if self.commanded_at is None:
                self.commanded_at = tick
            if msg["sonar_ping"]:
                self.pings.append(tick)

    def sonar_reads(self, tick: int) -> bool:
        """Whether the sense of ``tick`` carries a sonar reading (SPEC §4.4, as the world does).

        Always before the agent commands its sonar, then only after an act that pinged.
        """
        if self.commanded_at is None or self.commanded_at >= tick:
            return True
        return tick - 1 in self.pings

    def answered_tick(self, tick: int) -> bool:
        return self.answered[tick] > 0

    def report(self, report: Report, ticks: int, sonar: bool = True) -> None:
        """Append the act checks to ``report`` for a run of ``ticks`` sense messages.

        ``sonar``: the agent's kind carries a sonar (else its pings only warn).
        """
        got = [t for t in range(ticks) if self.answered[t]]
        missing = [t for t in range(ticks) if not self.answered[t]]
        report.check(not missing, "act: one arrives for every sense tick",
                     f"{len(got)}/{ticks} ticks answered"
                     + (f"; missing {_first(missing)}" if missing else ""))
        report.check(not self.decode_errors, "act: every payload decodes per SPEC (act)",
                     _summary(self.decode_errors, self.total))
        report.check(not self.wrong_key, f"act: put on act/{self.agent_id}, the assigned id",
                     _summary(self.wrong_key, self.total))
        report.check(not self.id_mismatch, "act: the id field equals the key's id",
                     _summary(self.id_mismatch, self.total))
        report.check(not self.bad_tick, "act: tick is the tick of the sense it answers",
                     _summary(self.bad_tick, self.total))
        dups = sorted(t for t, n in self.answered.items() if n > 1)
        report.check(not dups, "act: at most one per tick (duplicates: the latest wins)",
                     f"duplicates at ticks {_first(dups)}" if dups else "", soft=True)
        report.check(not self.out_of_range, "act: thrust, fins and sonar_steer within [-1, 1]",
                     _summary(self.out_of_range, self.total) + (" (the world clips them)"
                                                               if self.out_of_range else ""),
                     soft=True)
        report.check(not self.early, "act: none before the first sense",
                     f"{self.early} early" if self.early else "", soft=True)
        self.report_sonar(report, sonar)
        if ticks >= 2:
            after = [t for t in range(ticks // 2 + 1, ticks) if self.answered[t]]
            report.check(bool(after) or ticks // 2 + 1 >= ticks,
                         "error/<id>: the agent keeps acting after an error message",
                         f"{len(after)} ticks answered after it")


    def report_sonar(self, report: Report, carried: bool = True) -> None:
        """The sonar-as-actuator check: SKIP when the agent never commanded its sonar."""
        name = ("sonar: acts with sonar_ping decode; each echo came on the sense after a ping, "
                "'no reading' (max_range) on the others")
        if self.commanded_at is None:
            report.checks.append((SKIP, name, "the agent never sent sonar_ping (optional: its "
                                  "sonar stays always on)"))
            return
        detail = (f"commanded from tick {self.commanded_at}; {len(self.pings)} pings at ticks "
                  f"{_first(self.pings) or '(none)'}; {self.quiet} senses without a reading")
        report.check(carried, name, detail if carried else detail + "; the kind carries no "
                     "sonar: the world ignores its pings", soft=True)


@dataclass
class SideLog:
    """Optional streams an agent may put (``eval/<id>``, ``tx/<id>``): each must decode."""

    stream: str
    agent_id: int
    count: int = 0
    problems: list[str] = field(default_factory=list)

    def add(self, key: str, payload: bytes, decode: Callable[[str, bytes], dict[str, Any]]) -> None:
        self.count += 1
        try:
            key_id = keys.parse_id(key, self.stream)
            msg = decode(self.stream, payload)
        except ProtocolError as exc:
            self.problems.append(str(exc))
            return
        if key_id != self.agent_id or msg["id"] != key_id:
            self.problems.append(f"id {msg['id']} on {key} (the agent was given id "
                                 f"{self.agent_id})")

    def report(self, report: Report) -> None:
        name = f"{self.stream}: every {self.stream}/<id> message decodes per SPEC, right id"
        if not self.count:
            report.checks.append((SKIP, name, "the agent sent none (optional)"))
        else:
            report.check(not self.problems, name, _summary(self.problems, self.count))


def _first(items: list[Any], n: int = 8) -> str:
    text = ", ".join(str(x) for x in items[:n])
    return text + (f", ... ({len(items)} in all)" if len(items) > n else "")


def _summary(problems: list[str], total: int) -> str:
    if not problems:
        return f"{total} messages"
    return f"{len(problems)} of {total}: {problems[0]}"


FORGED_TICK = 2**62


def hostile_messages(sim: str, agent_id: int, tick: int,
                     sensors: dict[str, Any]) -> list[tuple[str, bytes]]:
    """What a buggy or forging peer can put on the agent's keys just before the sense of ``tick``.

    Every one must be dropped by the agent: it must answer the real sense of ``tick`` (and of
    every later tick) and never act on one of these. Found against the Python SDK (issue 17):
    a forged tick 2^62 made it drop every real sense, ``msgpack 7`` crashed it, a ``stop``
    event from anyone stopped it.
    """
    import msgpack

    def sense(**fields: Any) -> bytes:
        msg = {"v": VERSION, "id": agent_id, "tick": tick, "time": 0.0, "sensors": sensors}
        msg.update(fields)
        return msgpack.packb(msg, use_bin_type=True)

    key = keys.sense(sim, agent_id)
    pack = msgpack.packb
    return [
        (key, sense(tick=FORGED_TICK)),
        (key, sense(tick=tick + 1)),  # the next tick, before the real one of this tick
        (key, pack(7)),
        (key, b"\xc1\x00 not msgpack"),
        (key, sense(id=agent_id + 1)),
        (key, sense(time=float("nan"))),
        (key, sense(v=VERSION + 1)),
        (key, sense(sensors={"pressure": float("inf")})),
        (keys.clock(sim), pack({"v": VERSION, "tick": FORGED_TICK, "time": 1.0, "dt": 0.01,
                                "mode": "lockstep", "running": True})),
        (keys.events(sim), pack({"v": VERSION, "tick": tick, "time": 0.0,
                                 "events": [{"type": "stop", "cycles": tick}]})),
        (keys.error(sim, agent_id), pack([1, 2, 3])),
        (keys.rx(sim, agent_id), pack({"v": VERSION, "id": agent_id, "src": -5})),
    ]
