"""``shoal sweep`` and ``shoal plot``: the study commands (docs/studies.md).

``shoal sweep SCENARIO_OR_STUDY [--grid PATH=v1,v2 ...] [--set PATH=VALUE ...] [--repeats R]
[--seed S] [--jobs J] [--engine bus|inprocess] [--dask tcp://HOST:8786] [--out DIR]``.
A TOML file with a ``[sweep]`` table is a study file (its keys are the flags' long names, plus
``[sweep.grid]``, ``[sweep.set]`` and ``[sweep.axes.<name>]``); flags given as well extend or
override it. Without ``--out`` the folder is ``studies/<study file name>`` or
``studies/<scenario>-<hash of the design>``, so the same command resumes the same study.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import tomllib
from pathlib import Path
from typing import Any

from shoal.argtypes import SEED, count, seconds
from shoal.errors import ScenarioError, ShoalError

_SWEEP_KEYS = ("scenario", "repeats", "seed", "jobs", "engine", "out", "grid", "set", "axes",
               "dask", "timeout")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``shoal sweep``, ``shoal plot``, ``shoal table`` and ``shoal evolve``."""
    sweep = _add_sweep(subparsers)
    _add_plot(subparsers)
    _add_table(subparsers)
    _add_evolve(subparsers)
    return sweep


def _add_sweep(subparsers: Any) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep", help="run a study: a scenario over a grid of values, with repeats",
        description="Run every combination of --grid values x --repeats of a scenario in "
                    "lockstep, each with a seed derived from the study's seed, J at a time; "
                    "record them in a resumable study folder with one table (results.parquet/"
                    ".csv, a row per run) and default plots. See docs/studies.md.")
    p.add_argument("study", help="a scenario (file or packaged name) or a study file with a "
                                 "[sweep] table")
    p.add_argument("--grid", action="append", default=[], metavar="PATH=V1,V2,...",
                   help="vary a scenario value, e.g. agents.supporter.params.range=5,10,20")
    p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="fix a value for the whole study, e.g. simulation.duration=5")
    p.add_argument("--repeats", type=count(1), default=None, metavar="R",
                   help="runs per combination (default 1)")
    p.add_argument("--seed", type=SEED, default=None, help="the study's seed (default 0)")
    p.add_argument("--jobs", type=count(1), default=None, metavar="J", help="runs at a time "
                   "(default 1)")
    p.add_argument("--engine", choices=("bus", "inprocess"), default=None,
                   help="bus: each run a real `shoal run` (default); inprocess: Python "
                        "behaviours, world, channel and metrics in one process per job")
    p.add_argument("--dask", metavar="tcp://HOST:8786", default=None,
                   help="submit the runs to this Dask scheduler instead of local processes")
    p.add_argument("--out", metavar="DIR", default=None, help="the study folder")
    p.add_argument("--timeout", type=seconds(0.0, open_low=True), default=None, metavar="S",
                   help="wall seconds a bus run may take (default 120 + 10 x its duration)")
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    p.add_argument("--no-plots", action="store_true", help="draw no default plots")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_run_sweep)
    return p


def _add_plot(subparsers: Any) -> None:
    q = subparsers.add_parser(
        "plot", help="plot a study's summary against one of its axes",
        description="Draw METRIC (a runs-table column such as range_ratio.closest:mean; a bare "
                    "metric name means its mean after the initial interval) against --x, mean "
                    "± std over repeats, one line per --hue value, into a PNG. The study's "
                    "tables are collated first from the runs finished so far (a study still "
                    "running, or stopped, can be plotted).")
    q.add_argument("study", help="the study folder")
    q.add_argument("--x", required=True, metavar="PATH", help="the axis for x, or 'time': "
                   "the per-tick METRIC over simulated time, a line per --hue value")
    q.add_argument("--y", required=True, metavar="METRIC", help="the summary for y")
    q.add_argument("--hue", default=None, metavar="PATH", help="one line per value of this axis")
    q.add_argument("--out", default=None, metavar="FILE.png",
                   help="default: STUDY/<METRIC>-vs-<X>.png")
    q.set_defaults(func=_run_plot)


def _add_table(subparsers: Any) -> None:
    t = subparsers.add_parser(
        "table", help="print a study's summaries as a Markdown table",
        description="Print one row per combination of the --by columns (e.g. an axis and a "
                    "case axis) with the number of runs that finished and, per --y METRIC, the "
                    "mean ± std over those runs (a bare metric name means its mean after the "
                    "initial interval). Paste it into a page; docs/studies.md.")
    t.add_argument("study", help="the study folder")
    t.add_argument("--by", action="append", required=True, metavar="PATH",
                   help="a runs-table column to group by (repeat for more)")
    t.add_argument("--y", action="append", required=True, metavar="METRIC",
                   help="a summary column (repeat for more); LABEL=METRIC names its header")
    t.add_argument("--digits", type=count(0, 15), default=2, help="decimals (default 2)")
    t.set_defaults(func=_run_table)


def _add_evolve(subparsers: Any) -> None:
    e = subparsers.add_parser(
        "evolve", help="evolve scenario parameters between runs (Optuna NSGA-II)",
        description="Evolve --params within bounds to maximise (or --minimize) a --fitness "
                    "expression over each run's metric summaries, e.g. "
                    "'-abs(mean(\"range_ratio.closest\") - 1)'. Each candidate is run "
                    "--repeats times in lockstep; the study resumes from OUT/optuna.db; the best "
                    "parameters are written to OUT/best.toml. See docs/studies.md.")
    e.add_argument("scenario", help="scenario file or packaged name")
    e.add_argument("--params", action="append", required=True, metavar="PATH=LO:HI",
                   help="a value to evolve within [LO, HI] (integers if both are)")
    e.add_argument("--fitness", required=True, metavar="EXPR",
                   help="final/mean/std/min/max(\"metric\") combined with + - * / ** abs ...")
    e.add_argument("--minimize", action="store_true", help="minimise the fitness instead")
    e.add_argument("--generations", type=count(1), default=5, metavar="G")
    e.add_argument("--population", type=count(1), default=8, metavar="P")
    e.add_argument("--repeats", type=count(1), default=1, metavar="R",
                   help="runs per candidate, averaged (the same R seeds for every candidate)")
    e.add_argument("--seed", type=SEED, default=0, help="the sampler's and the runs' seed")
    e.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    e.add_argument("--engine", choices=("bus", "inprocess"), default="inprocess")
    e.add_argument("--jobs", type=count(1), default=1, metavar="J")
    e.add_argument("--dask", metavar="tcp://HOST:8786", default=None)
    e.add_argument("--out", default=None, metavar="DIR",
                   help="default: studies/evolve-<scenario>")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=_run_evolve)


def _study_table(path: str) -> dict[str, Any] | None:
    """The ``[sweep]`` table when ``path`` is a study file, else None (a scenario)."""
    file = Path(path)
    if not file.is_file():
        return None
    try:
        doc = tomllib.loads(file.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(path, f"cannot read it as TOML: {exc}") from None
    if "sweep" not in doc:
        return None
    table = doc["sweep"]
    if not isinstance(table, dict):
        raise ScenarioError(f"{path}: sweep", "expected a table")
    for key in table:
        if key not in _SWEEP_KEYS:
            raise ScenarioError(f"{path}: sweep.{key}", f"unknown key; expected one of "
                                f"{', '.join(_SWEEP_KEYS)}")
    if "scenario" not in table:
        raise ScenarioError(f"{path}: sweep.scenario", "required: a scenario file (relative "
                                                       "to this file) or a packaged name")
    return table


def design_from(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """The :class:`Design` and the execution settings of the command line (and study file)."""
    from shoal.analyzer.study import paths
    from shoal.analyzer.study.design import Design, case_axis, grid_axis

    table = _study_table(args.study) or {}
    where = f"{args.study}: sweep"
    scenario = args.study
    if table:
        scenario = str(table["scenario"])
        if "/" in scenario or scenario.endswith(".toml"):
            scenario = str((Path(args.study).parent / scenario).resolve())
    axes = []
    for path, values in (table.get("grid") or {}).items():
        if not isinstance(values, list):
            raise ScenarioError(f"{where}.grid.{path}", "expected an array of values")
        axes.append(grid_axis(path, values))
    for name, cases in (table.get("axes") or {}).items():
        axes.append(case_axis(name, cases, f"{where}.axes.{name}"))
    for text in args.grid:
        path, values = paths.parse_assignment(text, "--grid")
        axes.append(grid_axis(path, [paths.parse_value(v) for v in paths.split_values(values)]))
    fixed = paths.parse_settings(args.set, table.get("set"))
    repeats = args.repeats if args.repeats is not None else table.get("repeats", 1)
    seed = args.seed if args.seed is not None else table.get("seed", 0)
    for name, value in (("repeats", repeats), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ScenarioError(f"--{name}", f"expected a non-negative integer, got {value!r}")
    design = Design(scenario=scenario, axes=tuple(axes), fixed=fixed, repeats=repeats, seed=seed)
    run = {key: getattr(args, key) if getattr(args, key, None) is not None else table.get(key)
           for key in ("jobs", "engine", "dask", "out", "timeout")}
    if run["out"] is None:
        stem = Path(args.study).stem if table else Path(scenario).stem
        digest = "" if table else "-" + hashlib.blake2b(
            repr(design.to_json()).encode(), digest_size=4).hexdigest()
        run["out"] = str(Path("studies") / f"{stem}{digest}")
    return design, run


def _where(args: argparse.Namespace, key: str) -> str:
    """Where a run option came from: its flag, or the study file's [sweep] table."""
    return f"--{key}" if getattr(args, key, None) is not None else f"{args.study}: [sweep] {key}"


def _run_sweep(args: argparse.Namespace) -> int:
    from shoal.analyzer.study.sweep import SweepOptions, sweep

    try:
        design, run = design_from(args)
        engine = run["engine"] or "bus"
        if engine not in ("bus", "inprocess"):
            raise ScenarioError("--engine", f"expected bus or inprocess, got {engine!r}")
        jobs = 1 if run["jobs"] is None else run["jobs"]
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ScenarioError(_where(args, "jobs"), f"expected an integer >= 1, got {jobs!r}")
        timeout = run["timeout"]
        if timeout is not None and (isinstance(timeout, bool)
                                    or not isinstance(timeout, int | float) or not timeout > 0):
            raise ScenarioError(_where(args, "timeout"), f"expected seconds > 0, got {timeout!r}")
        options = SweepOptions(engine=engine, jobs=jobs, dask=run["dask"],
                               retry_failed=args.retry_failed, quiet=args.quiet,
                               plots=not args.no_plots, timeout=timeout)
        runs, _ = sweep(design, run["out"], options)
    except ShoalError as exc:
        print(f"shoal sweep: {exc}", file=sys.stderr)
        return 2
    status = runs.column("status").to_pylist() if runs.num_rows else []
    failed = sum(1 for s in status if s != "ok")
    print(f"shoal sweep: {len(status)} runs, {failed} failed; results in "
          f"{Path(run['out']) / 'results.parquet'} (and .csv)", file=sys.stderr)
    return 1 if failed else 0


def _run_evolve(args: argparse.Namespace) -> int:
    from shoal.analyzer.study import paths
    from shoal.analyzer.study.evolve import EvolveOptions, Param, evolve

    try:
        params = [Param.parse(text) for text in args.params]
        fixed = paths.parse_settings(args.set)
        for flag in ("generations", "population", "repeats", "jobs"):
            if getattr(args, flag) < 1:
                raise ScenarioError(f"--{flag}", f"expected at least 1, got {getattr(args, flag)}")
        options = EvolveOptions(
            generations=args.generations, population=args.population, repeats=args.repeats,
            seed=args.seed, direction="minimize" if args.minimize else "maximize",
            engine=args.engine, jobs=args.jobs, dask=args.dask, quiet=args.quiet)
        out = args.out or str(Path("studies") / f"evolve-{Path(args.scenario).stem}")
        best = evolve(args.scenario, params, args.fitness, out, options, fixed)
    except ShoalError as exc:
        print(f"shoal evolve: {exc}", file=sys.stderr)
        return 2
    print(f"shoal evolve: best fitness {best['fitness']:.6g} (trial {best['trial']}) with "
          + ", ".join(f"{k}={v:.6g}" for k, v in best["params"].items())
          + f"; scenario {Path(out) / 'best.toml'}", file=sys.stderr)
    return 0


def _run_plot(args: argparse.Namespace) -> int:
    from shoal.analyzer.study.plots import plot, plot_time
    from shoal.analyzer.study.results import refresh

    try:
        runs, ticks = refresh(args.study)  # what has finished so far, even mid-study
        out = args.out or str(Path(args.study) / f"{args.y}-vs-{args.x}.png".replace(":", "_"))
        if args.x == "time":
            path = plot_time(ticks, args.y, args.hue, out)
        else:
            path = plot(runs, args.x, args.y, args.hue, out)
    except (ShoalError, FileNotFoundError) as exc:
        print(f"shoal plot: {exc}", file=sys.stderr)
        return 2
    print(f"shoal plot: wrote {path}", file=sys.stderr)
    return 0


def _run_table(args: argparse.Namespace) -> int:
    from shoal.analyzer.study.report import markdown_table
    from shoal.analyzer.study.results import refresh

    try:
        runs, _ = refresh(args.study)
        metrics = [tuple(y.split("=", 1)) if "=" in y else (y, y) for y in args.y]
        print(markdown_table(runs, args.by, metrics, args.digits))
    except (ShoalError, FileNotFoundError) as exc:
        print(f"shoal table: {exc}", file=sys.stderr)
        return 2
    return 0
