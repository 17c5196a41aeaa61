"""Fitness expressions over a run's metric summaries, checked before any run.

An expression is Python arithmetic over summary look-ups::

    -abs(mean("range_ratio.closest") - 1) + 0.1 * final("spatial_entropy")

``final``, ``mean``, ``std``, ``min``, ``max`` take a metric name (a string) and give that
summary of the run (:mod:`.results`); ``abs``, ``sqrt``, ``log``, ``exp``, numbers, ``+ - * /
**`` and parentheses combine them. Nothing else is allowed (no names, attributes or other
calls), so an expression cannot do anything but compute. :meth:`Fitness.check` names an unknown
metric against the metrics the scenario's ``[metrics]`` produce on its first tick.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Iterable, Mapping
from typing import Any

from shoal.errors import ShoalError

STATS = ("final", "mean", "std", "min", "max")
MATH = {"abs": abs, "sqrt": math.sqrt, "log": math.log, "exp": math.exp}
_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
        ast.UAdd: operator.pos}


class FitnessError(ShoalError):
    """A fitness expression that cannot be evaluated; the message names the part."""


class Fitness:
    """A parsed expression: :attr:`metrics` it reads, :meth:`value` of a run's summaries."""

    def __init__(self, text: str) -> None:
        self.text = text
        try:
            self.tree = ast.parse(text, mode="eval").body
        except SyntaxError as exc:
            raise FitnessError(f"--fitness {text!r}: not an expression ({exc.msg})") from None
        self.uses: list[tuple[str, str]] = []
        self._walk(self.tree)
        if not self.uses:
            raise FitnessError(f"--fitness {text!r}: reads no metric; use e.g. "
                               "mean(\"range_ratio.closest\")")

    def _walk(self, node: ast.AST) -> None:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            return
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            self._walk(node.left)
            self._walk(node.right)
            return
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            self._walk(node.operand)
            return
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
            name = node.func.id
            if name in STATS and len(node.args) == 1 and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                self.uses.append((name, node.args[0].value))
                return
            if name in MATH and len(node.args) == 1:
                self._walk(node.args[0])
                return
        raise FitnessError(f"--fitness {self.text!r}: {ast.unparse(node)!r} is not allowed "
                           f"(use numbers, + - * / **, {', '.join(MATH)}, and "
                           f"{'/'.join(STATS)}(\"metric\"))")

    @property
    def metrics(self) -> list[str]:
        return list(dict.fromkeys(m for _, m in self.uses))

    def check(self, known: Iterable[str], families: Iterable[str] = ()) -> None:
        """FitnessError for a metric not in ``known`` nor under a dynamic ``families`` prefix."""
        known = set(known)
        prefixes = tuple(f"{f}." for f in families)
        for metric in self.metrics:
            if metric not in known and not (prefixes and metric.startswith(prefixes)):
                close = sorted(k for k in known if k.split(".")[0] == metric.split(".")[0])
                hint = f"; did you mean one of {', '.join(close[:8])}" if close else ""
                raise FitnessError(f"--fitness: unknown metric {metric!r}{hint} (the scenario's "
                                   f"metrics: {', '.join(sorted(known)[:30])} ...)")

    def value(self, summary: Mapping[str, float | None]) -> float:
        """The expression for one run's summaries (NaN when a summary it reads is undefined)."""
        return float(self._eval(self.tree, summary))

    def _eval(self, node: ast.AST, summary: Mapping[str, float | None]) -> float:
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.BinOp):
            try:
                return _OPS[type(node.op)](self._eval(node.left, summary),
                                           self._eval(node.right, summary))
            except (ZeroDivisionError, OverflowError, ValueError):
                return math.nan
        if isinstance(node, ast.UnaryOp):
            return _OPS[type(node.op)](self._eval(node.operand, summary))
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        name = node.func.id
        if name in STATS:
            v = summary.get(f"{node.args[0].value}:{name}")  # type: ignore[attr-defined]
            return math.nan if v is None else float(v)
        try:
            return float(MATH[name](self._eval(node.args[0], summary)))
        except (ValueError, OverflowError):
            return math.nan


def scenario_metrics(scenario: Any) -> tuple[set[str], set[str]]:
    """Metric names the scenario's analyzer gives on its first tick, and dynamic families.

    A family that gives no value on the first tick (``entropy``: one per reported ``eval``
    parameter) is accepted by its prefix.
    """
    from shoal import protocol
    from shoal.analyzer.context import Setup
    from shoal.analyzer.core import AnalyzerCore
    from shoal.world.runtime.engine import ModelEngine
    from shoal.world.runtime.publish import state_message

    engine = ModelEngine(scenario)
    core = AnalyzerCore(Setup.from_scenario(scenario))
    state = protocol.encode("state", state_message(engine.tick, engine.time, engine.kind_names,
                                                   engine.state_arrays()))
    result = core.state(state, 0.0)
    names = set(result.values) if result is not None else set()
    families = {m.prefix or m.name for m in core.metrics
                if not any(n.startswith(f"{m.prefix or m.name}") for n in names)}
    return names, families
