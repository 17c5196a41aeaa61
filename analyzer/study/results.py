"""A run's metrics summarised, and a study's runs collated into tables (``load_study``).

Per run and metric (the analyzer's per-tick values, :func:`shoal.analyzer.load_run`):

- ``<metric>:final`` the last defined value;
- ``<metric>:mean`` and ``<metric>:std`` over the ticks at or after the scenario's initial
  interval (``[metrics.range_ratio] after``, 10 s by default: the paper's "after a certain initial
  interval"), ignoring undefined ticks;
- ``<metric>:min`` and ``<metric>:max`` over the whole run.

A summary is null where the metric was never defined. The tidy per-tick table keeps one row per
(run, tick, metric) for every ``stride``-th tick (``stride`` makes at most :data:`TICK_ROWS` ticks
per run; the summaries always use every tick).
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

STATS = ("final", "mean", "std", "min", "max")
TICK_ROWS = 600
TICKS_SCHEMA = pa.schema([("tick", pa.int64()), ("time", pa.float64()),
                          ("metric", pa.string()), ("value", pa.float64())])


def initial_interval(scenario: Any) -> float:
    """Simulated seconds before a run's means count: ``[metrics.range_ratio] after`` (10)."""
    table = scenario.metrics.get("range_ratio", {}) if scenario.metrics else {}
    after = table.get("after", 10.0) if hasattr(table, "get") else 10.0
    return float(after)


def _clean(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def summarise(metrics: pa.Table, initial: float) -> dict[str, float | None]:
    """``{"<metric>:<stat>": value}`` from a pivoted metrics table (one row per tick)."""
    time = metrics.column("time").to_numpy()
    late = time >= initial - 1e-9
    out: dict[str, float | None] = {}
    for name in metrics.column_names[2:]:
        col = metrics.column(name)
        values = col.to_numpy(zero_copy_only=False).astype(np.float64)
        valid = col.is_valid().to_numpy(zero_copy_only=False) & np.isfinite(values)
        defined = values[valid]
        after = values[valid & late]
        out[f"{name}:final"] = _clean(defined[-1]) if defined.size else None
        out[f"{name}:mean"] = _clean(after.mean()) if after.size else None
        out[f"{name}:std"] = _clean(after.std()) if after.size else None
        out[f"{name}:min"] = _clean(defined.min()) if defined.size else None
        out[f"{name}:max"] = _clean(defined.max()) if defined.size else None
    return out


def tidy(metrics: pa.Table, stride: int | None = None) -> pa.Table:
    """Every ``stride``-th tick of a pivoted metrics table as rows (tick, time, metric, value)."""
    n = metrics.num_rows
    stride = stride or max(1, math.ceil(n / TICK_ROWS))
    rows = np.arange(0, n, stride)
    if n and rows[-1] != n - 1:
        rows = np.append(rows, n - 1)  # the last tick is always there
    take = metrics.take(pa.array(rows))
    names = take.column_names[2:]
    k = len(rows)
    ticks = np.tile(take.column("tick").to_numpy(), len(names))
    times = np.tile(take.column("time").to_numpy(), len(names))
    metric = np.repeat(np.array(names, dtype=object), k)
    values = pa.concat_arrays([take.column(c).combine_chunks() for c in names]) if names \
        else pa.array([], pa.float64())
    return pa.Table.from_arrays([pa.array(ticks, pa.int64()), pa.array(times, pa.float64()),
                                 pa.array(metric, pa.string()), values], schema=TICKS_SCHEMA)


def to_ipc(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue()


def from_ipc(data: bytes) -> pa.Table:
    return pa.ipc.open_stream(pa.BufferReader(data)).read_all()


def load_study(path: str | Path) -> tuple[pa.Table, pa.Table]:
    """``(runs, ticks)`` of a study folder: a row per run, and the tidy per-tick table."""
    import pyarrow.parquet as pq

    folder = Path(path)
    runs_file, ticks_file = folder / "results.parquet", folder / "ticks.parquet"
    if not runs_file.exists():
        raise FileNotFoundError(f"{folder}: no results.parquet (not a study folder, or no run "
                                "has finished)")
    ticks = pq.read_table(ticks_file) if ticks_file.exists() else TICKS_SCHEMA.empty_table()
    return pq.read_table(runs_file), ticks


def _column(values: list[Any]) -> pa.Array:
    """A table column from Python values (mixed or nested values become their JSON text)."""
    import json

    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else json.dumps(v, default=str) for v in values])


def collate(folder: Any, runs: list[Any], axes: list[Any]) -> tuple[pa.Table, pa.Table]:
    """The runs table and the tidy ticks table of every finished run of ``runs``."""
    rows, ticks = [], []
    for run in runs:
        result = folder.result(run.key)
        if result is None:
            continue
        rows.append((run, result))
        path = folder.run_dir(run.key) / "ticks.arrows"
        if path.exists():
            t = from_ipc(path.read_bytes())
            ticks.append((run, t))
    columns: dict[str, list[Any]] = {"run": [r.key for r, _ in rows],
                                     "index": [r.index for r, _ in rows],
                                     "repeat": [r.repeat for r, _ in rows],
                                     "seed": [r.seed for r, _ in rows]}
    for axis in axes:
        columns[axis.name] = [r.combination[axis.name] for r, _ in rows]
        if axis.cases:
            for path in axis.paths:
                columns[path] = [r.values.get(path) for r, _ in rows]
    for key in ("status", "wall_s", "setup_s", "ticks", "error", "stderr_tail"):
        columns[key] = [res.get(key) for _, res in rows]
    names = list(dict.fromkeys(k for _, res in rows for k in (res.get("summary") or {})))
    for name in names:
        columns[name] = [(res.get("summary") or {}).get(name) for _, res in rows]
    table = pa.table({k: _column(v) if k not in names else pa.array(v, pa.float64())
                      for k, v in columns.items()})
    return table, _ticks_table(ticks, axes)


def _ticks_table(ticks: list[tuple[Any, pa.Table]], axes: list[Any]) -> pa.Table:
    if not ticks:
        return TICKS_SCHEMA.empty_table()
    parts = []
    for run, t in ticks:
        n = t.num_rows
        extra = {"run": pa.array([run.key] * n), "repeat": pa.array([run.repeat] * n, pa.int64()),
                 "seed": pa.array([run.seed] * n, pa.int64())}
        for axis in axes:
            extra[axis.name] = _column([run.combination[axis.name]] * n)
        parts.append(pa.table({**extra, **{c: t.column(c) for c in t.column_names}}))
    return pa.concat_tables(parts, promote_options="permissive")


def refresh(root: str | Path) -> tuple[pa.Table, pa.Table]:
    """Collate a study folder's finished runs now (a study still running, or stopped early)."""
    import json

    from shoal.analyzer.study.design import design_from_json
    from shoal.analyzer.study.store import StudyFolder

    folder = StudyFolder(root)
    meta = folder.root / "study.json"
    if not meta.exists():
        raise FileNotFoundError(f"{folder.root}: no study.json (not a study folder)")
    design = design_from_json(json.loads(meta.read_text()))
    runs, ticks = collate(folder, design.runs(), list(design.axes))
    write_tables(folder.root, runs, ticks)
    return runs, ticks


def write_tables(root: Path, runs: pa.Table, ticks: pa.Table) -> None:
    """``results.parquet``, ``results.csv`` and ``ticks.parquet``, each replaced atomically."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    from shoal.analyzer.study.store import write_atomic

    for name, table in (("results.parquet", runs), ("ticks.parquet", ticks)):
        sink = io.BytesIO()
        pq.write_table(table, sink)
        write_atomic(root / name, sink.getvalue())
    sink = io.BytesIO()
    pcsv.write_csv(_flat(runs), sink)
    write_atomic(root / "results.csv", sink.getvalue())


def _flat(table: pa.Table) -> pa.Table:
    """``table`` with nested columns (a list-valued axis, e.g. a kind's sensors) as JSON text.

    CSV holds only scalars; Parquet keeps the lists.
    """
    import json

    columns = {}
    for name in table.column_names:
        column = table.column(name)
        if pa.types.is_nested(column.type):
            column = pa.array([None if v is None else json.dumps(v) for v in column.to_pylist()],
                              pa.string())
        columns[name] = column
    return pa.table(columns)
