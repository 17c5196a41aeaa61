"""``shoal evolve``: evolve parameters between runs with Optuna's NSGA-II (a genetic algorithm).

    shoal evolve explorer_supporters --params agents.supporter.params.thrust=0.1:1.0 \\
        --fitness '-abs(mean("range_ratio.mean") - 1)' --generations 5 --population 8

Each generation asks the sampler for ``population`` candidates, runs each candidate ``repeats``
times in lockstep through the study executor (the same engines and pool as ``shoal sweep``),
scores each run with the fitness expression (:mod:`.fitness`) and tells the sampler the mean.
Every candidate is judged on the same ``repeats`` seeds (derived from ``--seed`` and the repeat
number only), so two candidates differ by their parameters, not by their luck.

Why Optuna: a maintained optimiser with a genetic sampler (``NSGAIISampler``: selection,
crossover, mutation over float, int and categorical parameters; one or several objectives), an
ask/tell interface that lets a whole generation run in parallel on our own executor, and an
RDB storage: the study lives in ``<out>/optuna.db`` (SQLite), so a killed ``shoal evolve``
continues where it stopped when run again (trials that were running are marked failed and
replaced), and several machines can share one storage. A seeded sampler makes a run reproducible.

The folder holds ``runs/`` (every evaluation's run folder, as in a sweep), ``trials.parquet`` and
``.csv`` (a row per candidate: generation, parameters, fitness), ``generations.csv`` (best and mean
per generation), ``fitness.png`` and ``best.toml``: the scenario with the best parameters, which
``shoal run`` accepts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shoal.analyzer.study import paths
from shoal.analyzer.study.design import SEED_PATH, run_seed
from shoal.analyzer.study.engines import Task
from shoal.analyzer.study.fitness import Fitness, scenario_metrics
from shoal.analyzer.study.store import StudyFolder, scenario_toml, write_atomic
from shoal.errors import ScenarioError, ShoalError


@dataclass(frozen=True)
class Param:
    """One evolved value: its path and bounds (integers when both bounds are integers)."""

    path: str
    lo: float
    hi: float
    integer: bool = False

    @classmethod
    def parse(cls, text: str) -> Param:
        path, value = paths.parse_assignment(text, "--params")
        lo_text, sep, hi_text = value.partition(":")
        lo, hi = paths.parse_value(lo_text), paths.parse_value(hi_text)
        if not sep or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                              for v in (lo, hi)) or not lo < hi:
            raise ScenarioError(f"--params {text}", "expected PATH=LO:HI with numbers LO < HI")
        return cls(path, lo, hi, integer=isinstance(lo, int) and isinstance(hi, int))


@dataclass(frozen=True)
class EvolveOptions:
    generations: int = 5
    population: int = 8
    repeats: int = 1
    seed: int = 0
    direction: str = "maximize"
    engine: str = "inprocess"
    jobs: int = 1
    dask: str | None = None
    quiet: bool = False


def check(scenario_arg: str, params: list[Param], fitness: Fitness, fixed: dict[str, Any]) -> Any:
    """Check the bounds, the fixed values and the fitness's metrics before any run."""
    from shoal.scenarios import load

    base = load(scenario_arg)
    if SEED_PATH in fixed or any(p.path == SEED_PATH for p in params):
        raise ScenarioError(SEED_PATH, "the runs' seeds derive from --seed")
    scenario = None
    for bound in ("lo", "hi"):
        values = {**fixed, **{p.path: getattr(p, bound) for p in params}}
        where = ", ".join(f"{p.path}={getattr(p, bound)!r}" for p in params)
        try:
            scenario = paths.check(paths.apply(base.raw, values), base.label, base.path,
                                   build=True)
        except ShoalError as exc:
            raise ScenarioError(f"--params ({bound}: {where})", str(exc)) from None
    known, families = scenario_metrics(scenario)
    fitness.check(known, families)
    return base


def evolve(scenario_arg: str, params: list[Param], fitness_text: str, out: str | Path,
           options: EvolveOptions, fixed: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the evolution (or continue it); the best trial's parameters and fitness."""
    import optuna

    fixed = dict(fixed or {})
    fitness = Fitness(fitness_text)
    base = check(scenario_arg, params, fitness, fixed)
    folder = StudyFolder(out)
    folder.open({"kind": "evolve", "scenario": scenario_arg, "fixed": fixed, "seed": options.seed,
                 "params": [p.__dict__ for p in params], "fitness": fitness_text,
                 "population": options.population, "repeats": options.repeats})
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        study_name="evolve", storage=f"sqlite:///{Path(out).resolve() / 'optuna.db'}",
        sampler=optuna.samplers.NSGAIISampler(population_size=options.population,
                                              seed=options.seed),
        direction=options.direction, load_if_exists=True)
    stale = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    for trial in stale:  # in flight when a previous `shoal evolve` was killed: replaced
        study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
    if stale:
        study.set_user_attr("interrupted", study.user_attrs.get("interrupted", 0) + len(stale))
    total = options.generations * options.population
    progress = _progress(total, options.quiet)
    from shoal.analyzer.study.executor import DaskPool, LocalPool

    pool = DaskPool(options.dask) if options.dask else LocalPool(options.jobs)
    try:
        while (done := _finished(study)) < total:
            if progress is not None:
                progress.update(progress.task_ids[0], completed=done)
            batch = [study.ask() for _ in range(min(options.population, total - done))]
            _generation(study, batch, _Context(base, params, fitness, fixed, folder, options),
                        pool)
            report(study, Path(out), params, options.population)
    finally:
        pool.close()
    if progress is not None:
        progress.update(progress.task_ids[0], completed=total)
        progress.stop()
    report(study, Path(out), params, options.population)
    best = study.best_trial
    doc = paths.apply(base.raw, {**fixed, **best.params})
    write_atomic(Path(out) / "best.toml", scenario_toml(doc, base.base_dir))
    return {"params": dict(best.params), "fitness": best.value, "trial": best.number}


def _finished(study: Any) -> int:
    """Candidates evaluated (a failed run counts; one interrupted by a kill does not)."""
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    return sum(1 for t in study.get_trials(deepcopy=False) if t.state in states) \
        - int(study.user_attrs.get("interrupted", 0))


@dataclass(frozen=True)
class _Context:
    base: Any
    params: list[Param]
    fitness: Fitness
    fixed: dict[str, Any]
    folder: StudyFolder
    options: EvolveOptions


def _tasks(trial: Any, c: _Context) -> list[Task]:
    """The candidate's runs: its suggested values, once per repeat seed."""
    from shoal.analyzer.study.results import initial_interval

    values = {p.path: (trial.suggest_int(p.path, int(p.lo), int(p.hi)) if p.integer
                       else trial.suggest_float(p.path, float(p.lo), float(p.hi)))
              for p in c.params}
    tasks = []
    for repeat in range(c.options.repeats):
        key = f"t{trial.number:04d}-r{repeat}"
        doc = paths.apply(c.base.raw, {**c.fixed, **values,
                                       SEED_PATH: run_seed(c.options.seed, {}, repeat)})
        toml = scenario_toml(doc, c.base.base_dir)
        scenario = paths.check(doc, c.base.label, c.base.path)
        tasks.append(Task(key=key, engine=c.options.engine, toml=toml,
                          label=f"{c.base.label} ({key})",
                          run_dir=str(c.folder.prepare(key, toml)),
                          initial=initial_interval(scenario), sim=f"{c.base.name[:40]}-{key}"))
    return tasks


def _generation(study: Any, batch: list[Any], c: _Context, pool: Any) -> None:
    """Evaluate one generation's candidates (all runs in parallel), then tell them in order."""
    import optuna

    tasks = [task for trial in batch for task in _tasks(trial, c)]
    scores: dict[int, list[float]] = {t.number: [] for t in batch}
    for task, outcome in pool.map(tasks):
        number = int(task.key.split("-")[0][1:])
        result = outcome["result"]
        score = c.fitness.value(result["summary"]) if result["status"] == "ok" else math.nan
        c.folder.record(task.key, {**result, "trial": number, "fitness": score},
                        outcome["ticks"])
        scores[number].append(score)
    for trial in batch:
        values = scores[trial.number]
        if len(values) == c.options.repeats and all(math.isfinite(v) for v in values):
            study.tell(trial, sum(values) / len(values))
        else:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)


def generation_of(trial: Any, population: int) -> int:
    """The NSGA-II generation a trial belongs to (its sampler's record, else by number)."""
    for key, value in trial.system_attrs.items():
        if key.endswith(":generation"):
            return int(value)
    return trial.number // population


def report(study: Any, out: Path, params: list[Param], population: int) -> None:
    """``trials.parquet``/``.csv``, ``generations.csv`` and ``fitness.png`` of the study so far."""
    import io

    import pyarrow as pa
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    trials = [t for t in study.get_trials(deepcopy=False) if t.state.is_finished()]
    rows: dict[str, list[Any]] = {"trial": [t.number for t in trials],
                                  "generation": [generation_of(t, population) for t in trials],
                                  "state": [t.state.name for t in trials],
                                  "fitness": [t.value for t in trials]}
    for p in params:
        rows[p.path] = [t.params.get(p.path) for t in trials]
    table = pa.table(rows)
    sink = io.BytesIO()
    pq.write_table(table, sink)
    write_atomic(out / "trials.parquet", sink.getvalue())
    sink = io.BytesIO()
    pcsv.write_csv(table, sink)
    write_atomic(out / "trials.csv", sink.getvalue())
    maximize = study.direction.name.lower() == "maximize"
    gens = per_generation(rows, maximize)
    lines = ["generation,candidates,best,mean,best_so_far"] + [
        f"{g},{n},{b!r},{m!r},{s!r}" for g, n, b, m, s in gens]
    write_atomic(out / "generations.csv", ("\n".join(lines) + "\n").encode())
    if gens:
        _plot(gens, out / "fitness.png", study.direction.name.lower())


def per_generation(rows: dict[str, list[Any]],
                   maximize: bool = True) -> list[tuple[int, int, float, float, float]]:
    """(generation, completed candidates, best, mean, best so far) for each generation."""
    pick = max if maximize else min
    by: dict[int, list[float]] = {}
    for g, v in zip(rows["generation"], rows["fitness"], strict=True):
        if v is not None:
            by.setdefault(g, []).append(v)
    out: list[tuple[int, int, float, float, float]] = []
    best_so_far = -math.inf if maximize else math.inf
    for g in sorted(by):
        values = by[g]
        best_so_far = pick(best_so_far, pick(values))
        out.append((g, len(values), pick(values), sum(values) / len(values), best_so_far))
    return out


def _progress(total: int, quiet: bool) -> Any:
    """Candidates evaluated / total on stderr (rich), None with ``quiet``."""
    if quiet:
        return None
    from shoal.analyzer.study.sweep import progress_bar

    bar = progress_bar("candidates", total)
    return bar


def _plot(gens: list[tuple], path: Path, direction: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    ax.plot([g[0] for g in gens], [g[2] for g in gens], "o-", label="best of generation")
    ax.plot([g[0] for g in gens], [g[3] for g in gens], "s--", label="generation mean")
    ax.plot([g[0] for g in gens], [g[4] for g in gens], ":", label="best so far")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"fitness ({direction})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
