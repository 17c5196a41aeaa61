"""Pluggable metrics: the :class:`Metric` interface, the registry of built-ins, loading by name.

A metric is a small class::

    class Crowding(Metric):
        name = "crowding"                       # its [metrics.crowding] table and name prefix
        def update(self, frame, ctx):           # once per tick
            return {"crowding": float(...)}      # metric name -> float or None (undefined)

named in the scenario's ``[metrics] use`` list either by a built-in name (see :data:`BUILTIN`)
or as ``"module:Class"``. Its own table ``[metrics.<name>]`` is passed to the constructor as
``config``; the run's :class:`~shoal.analyzer.context.Setup` as ``setup``. A constructor raises
``ScenarioError(where, problem)`` for bad configuration.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from shoal.analyzer.context import Context, Setup
from shoal.analyzer.frame import Frame
from shoal.errors import ScenarioError
from shoal.plugins import load_attr

Values = dict[str, float | None]


class Metric:
    """Base class: one family of named values computed per tick."""

    name: ClassVar[str] = "metric"
    prefix: ClassVar[str] = ""  # the first part of its value names, when not ``name``
    keys: ClassVar[tuple[str, ...] | None] = None  # its table's keys (None: not checked)

    def __init__(self, config: Mapping[str, Any], setup: Setup, *, where: str = "metrics") -> None:
        self.config = config
        self.setup = setup
        self.where = where

    def update(self, frame: Frame, ctx: Context) -> Values:
        """The values at ``frame``'s tick (``None``: undefined this tick)."""
        raise NotImplementedError

    # helpers for subclasses -------------------------------------------------------------
    def option(self, key: str, default: Any, kind: type | tuple[type, ...] = (int, float)) -> Any:
        """``config[key]`` checked to be of ``kind`` (bools are not numbers), else ``default``."""
        value = self.config.get(key, default)
        numeric = kind in ((int, float), float, int)
        if isinstance(value, bool) and numeric or not isinstance(value, kind):
            raise ScenarioError(f"{self.where}.{key}", f"expected {_kind_name(kind)}, "
                                f"got {value!r}")
        return value

    def positive_option(self, key: str, default: float) -> float:
        """``option(key, default)`` as a float that must be > 0 (a window, a radius, a period)."""
        value = float(self.option(key, default))
        if not value > 0:
            raise ScenarioError(f"{self.where}.{key}", f"expected a number > 0, got {value!r}")
        return value


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false",
             list: "an array", dict: "a table"}
    if isinstance(kind, tuple):
        if set(kind) == {int, float}:
            return "a number"
        return " or ".join(names.get(k, k.__name__) for k in kind)
    return names.get(kind, kind.__name__)


_BUILTIN_MODULE = "shoal.analyzer.builtin"
_SERVICE_MODULE = "shoal.analyzer.builtin_service"
BUILTIN: dict[str, str] = {
    "alive": f"{_BUILTIN_MODULE}:AliveCount",
    "state_entropy": f"{_BUILTIN_MODULE}:StateEntropy",
    "spatial_entropy": f"{_BUILTIN_MODULE}:SpatialEntropy",
    "range_ratio": f"{_BUILTIN_MODULE}:RangeRatio",
    "connectivity": f"{_BUILTIN_MODULE}:Connectivity",
    "cycle": f"{_BUILTIN_MODULE}:CycleHealth",
    "powered": f"{_SERVICE_MODULE}:Powered",
    "delivery": f"{_SERVICE_MODULE}:Delivery",
    "coverage": f"{_SERVICE_MODULE}:Coverage",
    "reported": f"{_SERVICE_MODULE}:Reported",
    "bearing_spread": f"{_SERVICE_MODULE}:BearingSpread",
    "source_distance": "shoal.analyzer.spill:SourceDistance",
    "slick": "shoal.analyzer.slick:SlickCover",
    "oil_recovered": "shoal.analyzer.slick:OilRecovered",
}
"""The built-in metrics: each name, as ``[metrics] use`` writes it, and its ``"module:Class"``
(resolved as a scenario's own ``"module:Class"`` is, on first use)."""
DEFAULT_USE = ("alive", "state_entropy", "spatial_entropy", "range_ratio", "bearing_spread",
               "connectivity", "powered", "delivery", "cycle")
"""The built-in metrics a scenario gets when ``[metrics] use`` is absent, in order."""


def resolve(spec: str, *, where: str = "metrics.use") -> type[Metric]:
    """The metric class named ``spec``: a built-in name or ``"module:Class"``."""
    if ":" not in spec:
        if spec not in BUILTIN:
            raise ScenarioError(where, f"unknown metric {spec!r}; built-ins are "
                                f"{', '.join(sorted(BUILTIN))}, or name one as "
                                "'module:Class'")
        spec = BUILTIN[spec]
    cls = load_attr(spec, where=where, what="a Metric subclass")
    if not (isinstance(cls, type) and issubclass(cls, Metric)):
        raise ScenarioError(where, f"{spec!r} is not a shoal.analyzer.metrics.Metric subclass")
    return cls


def default_names() -> list[str]:
    """The built-in metrics a scenario gets when ``[metrics] use`` is absent, in order."""
    return list(DEFAULT_USE)


def load_metrics(setup: Setup, *, where: str = "metrics") -> list[Metric]:
    """Instantiate the metrics of ``setup.metrics`` (the scenario's ``[metrics]`` table)."""
    table = setup.metrics or {}
    use = table.get("use", None)
    if use is None:
        use = default_names()
    if not isinstance(use, (list, tuple)) or not all(isinstance(u, str) for u in use):
        raise ScenarioError(f"{where}.use", f"expected an array of metric names, got {use!r}")
    interval = table.get("eval_interval", 0.1)
    if isinstance(interval, bool) or not isinstance(interval, (int, float)) or interval < 0:
        raise ScenarioError(f"{where}.eval_interval",
                            f"expected simulated seconds >= 0, got {interval!r}")
    for key, value in table.items():
        if key not in TOP_KEYS and not isinstance(value, Mapping):
            raise ScenarioError(f"{where}.{key}", "unknown key (expected use, eval_interval "
                                "or a metric's table)")
    metrics: list[Metric] = []
    for k, spec in enumerate(use):
        cls = resolve(spec, where=f"{where}.use[{k}]")
        sub = table.get(cls.name, {})
        if not isinstance(sub, Mapping):
            raise ScenarioError(f"{where}.{cls.name}", f"expected a table, got {sub!r}")
        if cls.keys is not None:
            for key in sub:
                if key not in cls.keys:
                    raise ScenarioError(f"{where}.{cls.name}.{key}", "unknown key (expected "
                                        f"one of {', '.join(cls.keys) or 'none'})")
        metrics.append(cls(sub, setup, where=f"{where}.{cls.name}"))
    return metrics


TOP_KEYS = ("use", "eval_interval")
"""Keys of ``[metrics]`` itself; every other key is a metric's table."""


def eval_interval(table: Mapping[str, Any]) -> float:
    """``[metrics] eval_interval``: simulated seconds between ``eval/<id>`` reports (0.1)."""
    return float(table.get("eval_interval", 0.1))


def compute(metrics: list[Metric], frame: Frame, ctx: Context) -> Values:
    """Every metric's values for ``frame``, merged in ``metrics`` order."""
    values: Values = {}
    for metric in metrics:
        values.update(metric.update(frame, ctx))
    return values
