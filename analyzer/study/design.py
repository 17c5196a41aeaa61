"""A study's design: a scenario, fixed values, axes of values, repeats, a seed -> its runs.

A study is a file in version control (a ``[sweep]`` table, docs/studies.md) or the same thing
given on the command line (``--grid``, ``--set``, ``--repeats``). An *axis* is what varies:

- a grid path (``--grid agents.supporter.params.range=5,10``): one level per value;
- a named axis of cases (``[sweep.axes.behaviour]``, each level a table of ``path = value``),
  for what changes several values together (the paper's three Supporter behaviours).

The runs are every combination of the axes' levels times ``repeats``. Each run's seed is derived
from the study's seed and the run's combination and repeat: a ``numpy.random.SeedSequence``
whose spawn key is a BLAKE2b hash of the combination's canonical JSON (sorted keys) and the
repeat number (:func:`run_seed`, via :func:`shoal.rng.seed_sequence`), so a run keeps its seed
when other values are added to the grid, and a study gives the same runs on any machine. A grid
over ``simulation.seed`` itself sets the seed directly.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from shoal.errors import ScenarioError
from shoal.rng import seed_sequence

SEED_PATH = "simulation.seed"
ENGINES = ("bus", "inprocess")


@dataclass(frozen=True)
class Axis:
    """One varied dimension: ``name`` (a path or a case axis' name) and its levels.

    Each level is ``(label, {path: value})``; a grid path's label is the value itself.
    """

    name: str
    levels: tuple[tuple[Any, Mapping[str, Any]], ...]
    cases: bool = False

    @property
    def paths(self) -> list[str]:
        return list(dict.fromkeys(p for _, values in self.levels for p in values))


@dataclass(frozen=True)
class Run:
    """One run of a study: its key (folder name), combination, repeat, seed and values."""

    key: str
    index: int
    combination: Mapping[str, Any]  # axis name -> level label
    repeat: int
    seed: int
    values: Mapping[str, Any]  # every path -> value for this run (fixed ones included)


@dataclass(frozen=True)
class Design:
    """Everything that defines a study (its ``study.json``)."""

    scenario: str
    axes: tuple[Axis, ...] = ()
    fixed: Mapping[str, Any] = field(default_factory=dict)
    repeats: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.repeats < 1:
            raise ScenarioError("--repeats", f"expected at least 1, got {self.repeats}")
        seen: dict[str, str] = {}
        for axis in self.axes:
            if not axis.levels:
                raise ScenarioError(axis.name, "an axis needs at least one value")
            for path in axis.paths:
                if path in seen:
                    raise ScenarioError(path, f"varied by both {seen[path]} and {axis.name}")
                seen[path] = axis.name
                if path in self.fixed:
                    raise ScenarioError(path, "both varied (grid) and fixed (--set)")
        if SEED_PATH in self.fixed:
            raise ScenarioError(SEED_PATH, "the runs' seeds derive from the study's seed: give "
                                           "--seed (or [sweep] seed), or grid simulation.seed")

    def runs(self) -> list[Run]:
        """Every combination of the axes' levels times the repeats, in a stable order."""
        out: list[Run] = []
        for combo in itertools.product(*(axis.levels for axis in self.axes)):
            combination = {axis.name: label for axis, (label, _) in zip(self.axes, combo,
                                                                         strict=True)}
            varied: dict[str, Any] = {}
            for _, values in combo:
                varied.update(values)
            for repeat in range(self.repeats):
                values = {**self.fixed, **varied}
                seed = varied.get(SEED_PATH)
                if seed is None:
                    seed = run_seed(self.seed, varied, repeat)
                values[SEED_PATH] = seed
                key = run_key(varied, repeat)
                out.append(Run(key=key, index=len(out), combination=combination,
                               repeat=repeat, seed=int(seed), values=values))
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario, "repeats": self.repeats, "seed": self.seed,
            "fixed": dict(self.fixed),
            "axes": [{"name": a.name, "cases": a.cases,
                      "levels": [[label, dict(values)] for label, values in a.levels]}
                     for a in self.axes],
        }


def design_from_json(data: Mapping[str, Any]) -> Design:
    """The :class:`Design` a ``study.json`` records (:meth:`Design.to_json`)."""
    axes = tuple(Axis(a["name"], tuple((label, dict(values)) for label, values in a["levels"]),
                      cases=bool(a.get("cases"))) for a in data.get("axes", ()))
    return Design(scenario=data["scenario"], axes=axes, fixed=dict(data.get("fixed", {})),
                  repeats=int(data.get("repeats", 1)), seed=int(data.get("seed", 0)))


def canonical(values: Mapping[str, Any]) -> str:
    """The JSON text a combination is hashed by: sorted keys, no spaces."""
    return json.dumps(dict(values), sort_keys=True, separators=(",", ":"), default=str)


def run_seed(study_seed: int, varied: Mapping[str, Any], repeat: int) -> int:
    """The seed of one run: SeedSequence(study seed, spawn key (hash(combination), repeat))."""
    ss = seed_sequence(int(study_seed), "study", canonical(varied), int(repeat))
    return int(ss.generate_state(1, dtype="uint32")[0])


def run_key(varied: Mapping[str, Any], repeat: int) -> str:
    """The run's folder name: a short hash of its combination, and its repeat."""
    digest = hashlib.blake2b(canonical(varied).encode(), digest_size=5).hexdigest()
    return f"{digest}-r{repeat}"


def grid_axis(path: str, values: Sequence[Any]) -> Axis:
    """A grid path axis: one level per value (duplicates are an error)."""
    if not values:
        raise ScenarioError(path, "expected at least one value")
    labels = [canonical({"v": v}) for v in values]
    if len(set(labels)) != len(labels):
        raise ScenarioError(path, f"a value appears twice in {list(values)!r}")
    return Axis(path, tuple((v, {path: v}) for v in values))


def case_axis(name: str, cases: Mapping[str, Any], where: str) -> Axis:
    """A named axis from ``{label: {path: value, ...}}`` (a ``[sweep.axes.<name>]`` table)."""
    if not isinstance(cases, Mapping) or not cases:
        raise ScenarioError(where, "expected a table of cases, each a table of path = value")
    levels = []
    for label, values in cases.items():
        if not isinstance(values, Mapping) or not values:
            raise ScenarioError(f"{where}.{label}", "expected a table of path = value")
        levels.append((label, dict(values)))
    return Axis(name, tuple(levels), cases=True)
