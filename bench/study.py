"""The Figure 3 study end to end: runs per minute, simulated s per wall s, start-up per run.

    .venv/bin/python bench/study.py                 # the whole study: 10 x 3 x 3 = 90 runs
    .venv/bin/python bench/study.py --repeats 1 --ranges 5,20   # a quick look

Baseline, measured in the same run: one bus run (a real `shoal run`) of the same scenario and
length, and one bus run of a single tick (its start-up). The study runs with the study file's
engine (in-process) and jobs; its figures are printed beside the baseline's, with the ratio, the
load average at the start, before the study and after it (a loaded machine's figures are
marked as such; the one before the study includes the baseline's own processes), and then the
results table (range x behaviour: runs, team ratio, closest Supporter's ratio, spatial entropy,
bearing spread round the Explorer) that docs/figure3.md shows.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from shoal.analyzer.study import paths
from shoal.analyzer.study.cli import design_from
from shoal.analyzer.study.design import Design, grid_axis
from shoal.analyzer.study.engines import Task, execute
from shoal.analyzer.study.store import scenario_toml
from shoal.analyzer.study.sweep import SweepOptions, sweep
from shoal.scenarios import load

STUDY = Path(__file__).resolve().parents[1] / "scenarios" / "studies" / "figure3.toml"
RANGE = "agents.supporter.params.range"
SUMMARIES = [("team ratio", "range_ratio.mean:mean"),
             ("closest Supporter's ratio", "range_ratio.closest:mean"),
             ("spatial entropy, normalised", "spatial_entropy.normalised:mean"),
             ("bearing spread, normalised", "bearing_spread.normalised:mean")]


def bus_run(duration: float, seed: int, folder: Path) -> tuple[float, int]:
    base = load("explorer_supporters")
    doc = paths.apply(base.raw, {"simulation.duration": duration, "simulation.seed": seed,
                                 "clock.join_timeout": 120.0})
    t0 = time.perf_counter()
    out = execute(Task(key="baseline", engine="bus", toml=scenario_toml(doc, base.base_dir),
                       label="baseline", run_dir=str(folder), initial=10.0,
                       sim=f"bench-{folder.name}"))
    wall = time.perf_counter() - t0
    if out["result"]["status"] != "ok":
        raise SystemExit(f"baseline bus run failed: {out['result']['error']}\n"
                         f"{out['result']['stderr_tail']}")
    return wall, int(out["result"]["ticks"])


def _load(avg: tuple[float, float, float]) -> str:
    return "/".join(f"{x:.1f}" for x in avg)


def print_results(runs) -> None:
    """docs/figure3.md's table and per-behaviour averages, from every finished run.

    A study that ran before a metric existed has no column for it: that column is left out.
    """
    from shoal.analyzer.study.report import groups, markdown_table

    print("\nresults (mean ± std over the repeats that finished; paste into docs/figure3.md):\n")
    summaries = [(label, m) for label, m in SUMMARIES if m in runs.column_names]
    print(markdown_table(runs, [RANGE, "behaviour"], summaries, headers={RANGE: "range (m)"}))
    means: dict[str, list[list[float]]] = {}
    for (_, behaviour), rows in groups(runs, [RANGE, "behaviour"]).items():
        per_range = [sum(r[m] for r in rows) / len(rows) if all(r[m] is not None for r in rows)
                     else None for _, m in summaries]
        means.setdefault(behaviour, []).append(per_range)
    print("\naveraged over the ranges (one mean per range first):")
    for behaviour, per_range in means.items():
        cells = []
        for k, (label, _) in enumerate(summaries):
            values = [v[k] for v in per_range if v[k] is not None]
            cells.append(f"{label} {sum(values) / len(values):.2f}" if values else f"{label} —")
        print(f"  {behaviour}: " + ", ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--ranges", default=None, help="comma-separated ranges (default: the file's)")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--out", default=None, help="study folder (default: a temporary one)")
    ap.add_argument("--no-baseline", action="store_true")
    args = ap.parse_args()
    ns = argparse.Namespace(study=str(STUDY), grid=[], set=[], repeats=args.repeats, seed=None,
                            jobs=args.jobs, engine=None, dask=None, out=None, timeout=None)
    design, run = design_from(ns)
    if args.ranges:
        values = [float(v) for v in args.ranges.split(",")]
        axes = tuple(grid_axis(a.name, values) if not a.cases else a for a in design.axes)
        design = Design(design.scenario, axes, design.fixed, design.repeats, design.seed)
    duration = float(design.fixed["simulation.duration"])
    tmp = Path(tempfile.mkdtemp(prefix="shoal-bench-study-"))
    try:
        out = Path(args.out) if args.out else tmp / "study"
        load_start = os.getloadavg()  # before the baseline's 15 processes load the machine
        if not args.no_baseline:
            startup, _ = bus_run(0.01, 1, tmp / "startup")
            wall, ticks = bus_run(duration, 1, tmp / "bus")
            print(f"baseline bus run: start-up (a 1-tick run) {startup:.1f} s; a {duration:g} s "
                  f"run {wall:.1f} s wall = {ticks * 0.01 / wall:.2f} simulated s per wall s, "
                  f"{60.0 / wall:.2f} runs/minute (one at a time)")
        before = {p.parent.name for p in out.glob("runs/*/result.json")}
        load_before = os.getloadavg()
        t0 = time.perf_counter()
        runs, _ = sweep(design, out, SweepOptions(engine=run["engine"], jobs=run["jobs"],
                                                  quiet=True))
        wall_study = time.perf_counter() - t0
        load_after = os.getloadavg()
        rows = [r for r in runs.to_pylist() if r["run"] not in before]  # run by this call
        if before:
            print(f"study: {len(before)} runs had finished before; figures are for the "
                  f"{len(rows)} run now")
        ok = [r for r in rows if r["status"] == "ok"]
        simulated = sum(r["ticks"] for r in ok) * 0.01
        walls = sorted(r["wall_s"] for r in ok)
        setup = [r.get("setup_s") for r in rows if r.get("setup_s") is not None]
        print(f"study: {len(rows)} runs ({len(rows) - len(ok)} failed), engine {run['engine']}, "
              f"{run['jobs']} jobs, {wall_study:.1f} s wall = {60.0 * len(rows) / wall_study:.2f} "
              f"runs/minute, {simulated / wall_study:.2f} simulated s per wall s")
        print(f"study: {wall_study / 60.0:.1f} min wall for {len(rows)} runs (the issue's goal "
              f"for the whole 90-run study: under 10 min on an idle machine); load average "
              f"(1, 5, 15 min) {_load(load_start)} at the start, {_load(load_before)} before "
              f"the study (after the baseline), {_load(load_after)} after: "
              + ("an idle machine" if max(load_start[0], load_after[0]) < 2.5 else
                 "a LOADED machine: these figures say nothing about the goal"))
        if setup:
            print(f"study: start-up per run (model build, behaviours bound; imports warm after a "
                  f"worker's first run): median {sorted(setup)[len(setup) // 2]:.2f} s, "
                  f"max {max(setup):.2f} s; run wall median "
                  f"{walls[len(walls) // 2]:.1f} s")
        if not args.no_baseline:
            print(f"ratio: study simulated s per wall s / baseline bus run's = "
                  f"{simulated / wall_study / (ticks * 0.01 / wall):.2f}")
        print_results(runs)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
