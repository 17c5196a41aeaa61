"""Plots of a study: a summary against an axis, mean ± std over repeats, one line per hue.

``shoal plot STUDY --x PATH --y METRIC [--hue PATH] [--out FILE.png]``. ``METRIC`` names a
column of the runs table: ``<metric>:<stat>`` (stat one of final, mean, std, min, max), or a bare
metric name for its mean after the initial interval (``range_ratio.closest`` is
``range_ratio.closest:mean``). matplotlib draws it (Agg backend: no display needed). After every
sweep the study draws :data:`DEFAULT_METRICS` that it has against its first numeric axis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shoal.errors import ShoalError

DEFAULT_METRICS = ("range_ratio.mean", "range_ratio.closest", "spatial_entropy",
                   "bearing_spread.normalised", "coverage", "connectivity.largest_fraction",
                   "delivery.ratio", "powered.fraction", "alive")
STATS = ("final", "mean", "std", "min", "max")


def column_for(names: Sequence[str], metric: str) -> str:
    """The runs-table column ``metric`` means (ShoalError listing what there is)."""
    name = metric if ":" in metric else f"{metric}:mean"
    if name in names:
        return name
    known = sorted({n.split(":")[0] for n in names if ":" in n})
    raise ShoalError(f"--y {metric}: no such summary in this study; metrics: "
                     f"{', '.join(known[:40])}{' ...' if len(known) > 40 else ''} "
                     f"(append :{'|:'.join(STATS)})")


def _series(runs: Any, x: str, y: str, hue: str | None) -> dict[Any, list[tuple]]:
    """{hue level: [(x, mean, std, n), ...]} over the runs that finished ok."""
    data = runs.to_pydict()
    groups: dict[Any, dict[Any, list[float]]] = {}
    for k, status in enumerate(data["status"]):
        value = data[y][k]
        if status != "ok" or value is None or not math.isfinite(value):
            continue
        level = axis_key(data[hue][k]) if hue else None
        groups.setdefault(level, {}).setdefault(axis_key(data[x][k]), []).append(value)
    out = {}
    for level, by_x in groups.items():
        points = []
        for xv in sorted(by_x, key=value_order):
            v = np.array(by_x[xv])
            points.append((xv, float(v.mean()), float(v.std()), int(v.size)))
        out[level] = points
    return out


def axis_key(value: Any) -> Any:
    """An axis value as a group key: a list (say, a kind's sensors) becomes its JSON text."""
    if isinstance(value, (list, dict)):
        import json

        return json.dumps(value)
    return value


def value_order(value: Any) -> tuple:
    """Sort key of an axis value: numbers ascending before names (tables and plots agree)."""
    return (0, float(value), "") if isinstance(value, (int, float)) else (1, 0.0, str(value))


def plot(runs: Any, x: str, metric: str, hue: str | None, out: str | Path, *,
         title: str | None = None, reference: float | None = None) -> Path:
    """Draw ``metric`` against ``x`` (mean ± std over repeats) into the PNG ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = runs.column_names
    for flag, col in (("--x", x), ("--hue", hue)):
        if col is not None and col not in names:
            raise ShoalError(f"{flag} {col}: not a column of this study; axes and values: "
                             f"{', '.join(n for n in names if ':' not in n)}")
    y = column_for(names, metric)
    series = _series(runs, x, y, hue)
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    numeric = all(isinstance(p[0], (int, float)) for pts in series.values() for p in pts)
    for level, points in sorted(series.items(), key=lambda kv: value_order(kv[0])):
        xs = [p[0] for p in points] if numeric else [str(p[0]) for p in points]
        mean = np.array([p[1] for p in points])
        std = np.array([p[2] for p in points])
        label = None if hue is None else f"{level}"
        ax.errorbar(xs, mean, yerr=std, marker="o", capsize=3, label=label)
    if reference is not None:
        ax.axhline(reference, color="grey", linewidth=0.8, linestyle=":")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    counts = [p[3] for pts in series.values() for p in pts]
    repeats = f"{min(counts)}" if counts and min(counts) == max(counts) else \
        f"{min(counts, default=0)}-{max(counts, default=0)}"
    ax.set_title(title or f"{y} vs {x} (mean ± std over {repeats} repeats)", fontsize=10)
    return _save(fig, ax, out, legend=hue is not None, legend_title=hue)


def default_plots(root: Path, runs: Any, design: Any) -> list[Path]:
    """The study's default plots: each of :data:`DEFAULT_METRICS` it has, by its first axis.

    x is the first numeric grid axis (else the first axis), hue the first other axis.
    """
    names = runs.column_names
    data = runs.to_pydict()
    numeric = [a.name for a in design.axes if not a.cases
               and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       for v in data[a.name])]
    if not design.axes:
        return []
    x = numeric[0] if numeric else design.axes[0].name
    others = [a.name for a in design.axes if a.name != x]
    hue = others[0] if others else None
    made = []
    for metric in DEFAULT_METRICS:
        if f"{metric}:mean" not in names or runs.column(f"{metric}:mean").null_count \
                == runs.num_rows:  # absent, or never defined (no links: no delivered share)
            continue
        ref = 1.0 if metric.startswith("range_ratio") else None
        made.append(plot(runs, x, metric, hue, root / f"{metric}.png", reference=ref))
    return made


def plot_time(ticks: Any, metric: str, hue: str | None, out: str | Path, *,
              title: str | None = None) -> Path:
    """Draw ``metric`` over simulated time from the tidy tick table (``--x time``).

    One line per ``hue`` level: the mean over that level's runs at each logged time, with a
    band of ± one standard deviation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = ticks.to_pydict() if ticks.num_rows else {}
    known = sorted(set(data.get("metric", [])))
    if metric not in known:
        raise ShoalError(f"--y {metric}: not a per-tick metric of this study (--x time reads "
                         f"the tick table); metrics: {', '.join(known[:40])}")
    if hue is not None and hue not in data:
        raise ShoalError(f"--hue {hue}: not an axis of this study")
    groups: dict[Any, dict[float, list[float]]] = {}
    runs: dict[Any, set] = {}
    for k, name in enumerate(data["metric"]):
        value = data["value"][k]
        if name != metric or value is None or not math.isfinite(value):
            continue
        level = axis_key(data[hue][k]) if hue else None
        groups.setdefault(level, {}).setdefault(round(data["time"][k], 6), []).append(value)
        runs.setdefault(level, set()).add(data["run"][k])
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    for level in sorted(groups, key=value_order):
        times = sorted(groups[level])
        mean = np.array([np.mean(groups[level][t]) for t in times])
        std = np.array([np.std(groups[level][t]) for t in times])
        label = None if hue is None else f"{hue} = {level} ({len(runs[level])} runs)"
        (line,) = ax.plot(times, mean, label=label)
        ax.fill_between(times, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel(metric)
    ax.set_title(title or f"{metric} over time (mean ± std over runs)", fontsize=10)
    return _save(fig, ax, out, legend=hue is not None)


def _save(fig: Any, ax: Any, out: str | Path, *, legend: bool,
          legend_title: str | None = None) -> Path:
    """Legend (when there are lines to tell apart), grid, tight layout, PNG written, closed."""
    import matplotlib.pyplot as plt

    if legend:
        ax.legend(title=legend_title, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(out)
    fig.savefig(path)
    plt.close(fig)
    return path
