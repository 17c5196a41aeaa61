"""``shoal sweep``'s driver: check every run, skip the finished, execute the rest, collate.

Order: the design is expanded (:mod:`.design`), every distinct value is applied to the scenario
and checked by the scenario loader (and every whole combination after it), all before the first
run starts; then the study folder is opened (:mod:`.store`), finished runs are skipped, the rest
go to the executor (:mod:`.executor`) with progress on stderr (rich: runs done/total, failures,
ETA), each result is stored as it arrives, and at the end the tables and default plots are
written (:mod:`.results`, :mod:`.plots`).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shoal.analyzer.study import paths, results
from shoal.analyzer.study.design import Design, Run
from shoal.analyzer.study.engines import Task
from shoal.analyzer.study.store import StudyFolder, scenario_toml
from shoal.errors import ScenarioError, ShoalError


@dataclass(frozen=True)
class SweepOptions:
    """How a study executes (not part of its design: changing these keeps finished runs)."""

    engine: str = "bus"
    jobs: int = 1
    dask: str | None = None
    retry_failed: bool = False
    quiet: bool = False
    plots: bool = True
    timeout: float | None = None


@dataclass
class Prepared:
    """A checked study: the base scenario, its runs, and each run's scenario TOML."""

    design: Design
    base: Any
    runs: list[Run]
    toml: dict[str, bytes]
    initial: dict[str, float]


def prepare(design: Design) -> Prepared:
    """Expand and check every run before anything runs (ScenarioError naming the value)."""
    from shoal.scenarios import load

    base = load(design.scenario)
    raw = base.raw
    _check_levels(design, base)
    runs = design.runs()
    toml: dict[str, bytes] = {}
    initial: dict[str, float] = {}
    for run in runs:
        doc = paths.apply(raw, run.values)
        where = ", ".join(f"{k}={v!r}" for k, v in run.combination.items()) or "the scenario"
        try:
            scenario = paths.check(doc, base.label, base.path)
        except ShoalError as exc:
            raise ScenarioError(where, str(exc)) from None
        toml[run.key] = scenario_toml(doc, base.base_dir)
        initial[run.key] = results.initial_interval(scenario)
    return Prepared(design, base, runs, toml, initial)


def _check_levels(design: Design, base: Any) -> None:
    """Each fixed value, and each axis level on its own: an error names that path and value."""
    fixed = dict(design.fixed)
    checks: list[tuple[str, Mapping[str, Any]]] = []
    if not design.axes:  # else each level is checked with the fixed values (they may need it)
        checks.append((", ".join(f"--set {k}={v!r}" for k, v in fixed.items())
                       or "the scenario", fixed))
    for axis in design.axes:
        for label, values in axis.levels:
            where = (f"--grid {axis.name}={label!r}" if not axis.cases
                     else f"axis {axis.name} case {label!r}")
            checks.append((where, {**fixed, **values}))
    for where, values in checks:
        build = any(p.split(".")[0].split("[")[0] in paths.WORLD_TABLES for p in values)
        try:
            doc = paths.apply(base.raw, values)
            paths.check(doc, base.label, base.path, build=build)
        except ShoalError as exc:
            raise ScenarioError(where, str(exc)) from None


def sweep(design: Design, out: str | Path, options: SweepOptions) -> tuple[Any, Any]:
    """Run the study into ``out``; returns ``(runs table, ticks table)``."""
    prepared = prepare(design)
    folder = StudyFolder(out)
    folder.open({**design.to_json(), "engine": options.engine})
    todo = []
    for run in prepared.runs:
        old = folder.result(run.key)
        if old is not None and (old.get("status") == "ok" or not options.retry_failed):
            continue
        todo.append(run)
    todo.sort(key=lambda r: (r.repeat, r.index))  # every combination once before any twice:
    # a study stopped early still covers its whole grid
    progress = _Progress(len(prepared.runs), len(prepared.runs) - len(todo), options.quiet)
    if todo:
        _execute(prepared, folder, todo, options, progress)
    progress.close()
    runs, ticks = results.collate(folder, prepared.runs, list(design.axes))
    results.write_tables(folder.root, runs, ticks)
    if options.plots and runs.num_rows:
        from shoal.analyzer.study import plots

        plots.default_plots(folder.root, runs, design)
    return runs, ticks


def _execute(prepared: Prepared, folder: StudyFolder, todo: list[Run], options: SweepOptions,
             progress: _Progress) -> None:
    from shoal.analyzer.study.executor import DaskPool, LocalPool

    base = prepared.base
    tasks = []
    for run in todo:
        run_dir = folder.prepare(run.key, prepared.toml[run.key])
        sim = f"{base.name[:40]}-{run.key}"
        tasks.append(Task(key=run.key, engine=options.engine, toml=prepared.toml[run.key],
                          label=f"{base.label} ({run.key})", run_dir=str(run_dir),
                          initial=prepared.initial[run.key], sim=sim, timeout=options.timeout))
    pool = DaskPool(options.dask) if options.dask else LocalPool(options.jobs)
    by_key = {run.key: run for run in todo}
    try:
        for task, outcome in pool.map(tasks):
            run = by_key[task.key]
            result = {**outcome["result"], "seed": run.seed, "repeat": run.repeat,
                      "combination": dict(run.combination)}
            folder.record(run.key, result, outcome["ticks"])
            progress.advance(result)
    finally:
        pool.close()


def progress_bar(label: str, total: int, done: int = 0, extra: str | None = None) -> Any:
    """A started rich progress bar on stderr: ``label``, bar, done/total, elapsed, ETA."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = [TextColumn(label), BarColumn(), MofNCompleteColumn()]
    if extra:
        columns.append(TextColumn(extra))
    bar = Progress(*columns, TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                   console=Console(file=sys.stderr))
    bar.add_task(label, total=total, completed=done, failed=0)
    bar.start()
    return bar


class _Progress:
    """Runs done/total, failures and ETA on stderr (rich), or nothing with ``quiet``."""

    def __init__(self, total: int, done: int, quiet: bool) -> None:
        self.failed = 0
        self.bar = None
        if quiet:
            return
        self.bar = progress_bar("runs", total, done, "{task.fields[failed]} failed")
        self.task = self.bar.task_ids[0]
        console = self.bar.console
        if done:
            console.print(f"{done} of {total} runs already finished in this study folder")

    def advance(self, result: Mapping[str, Any]) -> None:
        if result.get("status") != "ok":
            self.failed += 1
            if self.bar is not None:
                self.bar.console.print(f"run {result.get('key')} failed: {result.get('error')}")
        if self.bar is not None:
            self.bar.update(self.task, advance=1, failed=self.failed)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
