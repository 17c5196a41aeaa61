"""A study's summaries as a Markdown table: mean ± std over the repeats of each combination.

``shoal table STUDY --by PATH [--by PATH] --y METRIC [--y METRIC ...]`` prints it (and
``bench/study.py`` prints Figure 3's), so a page under ``docs/`` is refreshed by pasting what
the command printed rather than by copying numbers by hand. Only runs that finished ``ok``
count, and the ``runs`` column says how many did. A cell with a single run has no ``±``.
Rows are sorted by their values (numbers ascending, then names), as the plots order their x
axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from shoal.analyzer.study.plots import axis_key, column_for, value_order


def groups(runs: Any, by: Sequence[str]) -> dict[tuple, list[dict[str, Any]]]:
    """The ok runs by their values of ``by``, sorted (ShoalError: an unknown column)."""
    from shoal.errors import ShoalError

    names = runs.column_names
    for path in by:
        if path not in names:
            raise ShoalError(f"--by {path!r}: not a column of the runs table (axes: "
                             f"{', '.join(n for n in names if ':' not in n)})")
    out: dict[tuple, list[dict[str, Any]]] = {}
    for row in runs.to_pylist():
        if row["status"] == "ok":
            out.setdefault(tuple(axis_key(row[p]) for p in by), []).append(row)
    return {k: out[k] for k in sorted(out, key=lambda key: tuple(value_order(v) for v in key))}


def cell(values: Sequence[float | None], digits: int = 2) -> str:
    """``mean ± std`` of the defined values (population std, as the plots draw), or ``—``."""
    v = np.array([x for x in values if x is not None], dtype=np.float64)
    if v.size == 0:
        return "—"
    if v.size == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}"


def markdown_table(runs: Any, by: Sequence[str], metrics: Sequence[tuple[str, str]],
                   digits: int = 2, headers: dict[str, str] | None = None) -> str:
    """Rows of ``by`` values; a ``runs`` column, then one column per ``(label, metric)``.

    ``headers`` renames ``by`` columns in the header row (e.g. a path to "range (m)").
    """
    rows_by = groups(runs, by)  # names an unknown --by column first
    columns = [(label, column_for(runs.column_names, metric)) for label, metric in metrics]
    head = [*((headers or {}).get(p, p) for p in by), "runs", *(label for label, _ in columns)]
    align = ["---:" if _numeric(runs, p) else "---" for p in by] + ["---:"] * (1 + len(columns))
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join(align) + " |"]
    for key, rows in rows_by.items():
        cells = [_fmt(v) for v in key] + [str(len(rows))]
        cells += [cell([r[c] for r in rows], digits) for _, c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _numeric(runs: Any, path: str) -> bool:
    values = runs.column(path).to_pylist()
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _fmt(value: Any) -> str:
    if isinstance(value, float) and value.is_integer():
        return f"{value:g}"
    return str(value)
