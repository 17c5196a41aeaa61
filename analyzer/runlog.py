"""The run log: every tick's state and metrics as Arrow IPC streams in a run folder.

Layout of a run folder (default ``runs/<sim>-<YYYYmmdd-HHMMSS>/``)::

    scenario.toml     the scenario file, copied at start
    run.json          sim name, start time, agent kinds, each kind's sensors and every
                      carried sensor's "module:attr", schema version
    state.arrows      Arrow IPC stream, one row per (tick, agent):
                      tick i64, time f64, id i32, kind i16, x y z f64, vx vy vz f64,
                      heading f64, battery f64, alive bool, emitting bool
    metrics.arrows    Arrow IPC stream, one row per (tick, metric):
                      tick i64, time f64, name str (dictionary), value f64 (null: undefined)
    events.arrows     Arrow IPC stream, one row per world event: tick i64, time f64, type str,
                      id i32 (null: none), json str (the whole event)

Rows are buffered and written as one record batch per file at least every ``flush_every``
seconds (default 0.5) and at close. A stream file is readable up to its last complete batch
even when the writer was killed mid-run (no end-of-stream marker needed): :func:`read_stream`
stops at a truncated tail. :func:`load_run` returns the state table (long form) and the metrics
pivoted to one row per tick and one column per metric.
"""

from __future__ import annotations

import json
import shutil
import time as wallclock
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from shoal.analyzer.frame import Frame

STATE_SCHEMA = pa.schema([
    ("tick", pa.int64()), ("time", pa.float64()), ("id", pa.int32()), ("kind", pa.int16()),
    ("x", pa.float64()), ("y", pa.float64()), ("z", pa.float64()),
    ("vx", pa.float64()), ("vy", pa.float64()), ("vz", pa.float64()),
    ("heading", pa.float64()), ("battery", pa.float64()),
    ("alive", pa.bool_()), ("emitting", pa.bool_()),
])
METRICS_SCHEMA = pa.schema([
    ("tick", pa.int64()), ("time", pa.float64()),
    ("name", pa.dictionary(pa.int32(), pa.string())), ("value", pa.float64()),
])
EVENTS_SCHEMA = pa.schema([
    ("tick", pa.int64()), ("time", pa.float64()), ("type", pa.string()), ("id", pa.int32()),
    ("json", pa.string()),
])
FILES = {"state": "state.arrows", "metrics": "metrics.arrows", "events": "events.arrows"}
LAYOUT_VERSION = 1


def new_run_dir(sim: str, root: str | Path = "runs") -> Path:
    """A fresh folder ``<root>/<sim>-<UTC timestamp>`` (a suffix ``-2``... if it exists)."""
    from shoal.runstate import run_folder_name

    base = Path(root) / run_folder_name(sim)
    path, k = base, 1
    while path.exists():
        k += 1
        path = Path(f"{base}-{k}")
    return path


class _Stream:
    """One Arrow IPC stream file with row buffers flushed as record batches."""

    def __init__(self, path: Path, schema: pa.Schema) -> None:
        self.schema = schema
        self.sink = pa.OSFile(str(path), "wb")  # unbuffered: a batch is in the file once written
        self.writer = pa.ipc.new_stream(self.sink, schema)
        self.parts: list[dict[str, Any]] = []
        self.rows = 0

    def add(self, columns: dict[str, Any]) -> None:
        self.parts.append(columns)

    def flush(self) -> int:
        if not self.parts:
            return 0
        names = self.schema.names
        arrays = []
        for name in names:
            field = self.schema.field(name)
            chunks = [p[name] for p in self.parts]
            if len(chunks) == 1 and isinstance(chunks[0], pa.DictionaryArray):
                arrays.append(chunks[0].cast(field.type))
                continue
            if all(isinstance(c, np.ndarray) for c in chunks):
                column = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
                arrays.append(pa.array(column, type=field.type))  # no copy when contiguous
                continue
            flat = [x for c in chunks for x in (c.tolist() if isinstance(c, np.ndarray) else c)]
            if pa.types.is_dictionary(field.type):
                arrays.append(pa.array(flat, type=pa.string()).dictionary_encode()
                              .cast(field.type))
            else:
                arrays.append(pa.array(flat, type=field.type))
        batch = pa.RecordBatch.from_arrays(arrays, schema=self.schema)
        self.writer.write_batch(batch)
        self.parts = []
        self.rows += batch.num_rows
        return batch.num_rows

    def close(self) -> None:
        self.flush()
        self.writer.close()
        self.sink.close()


class RunLog:
    """Appends state, metrics and events of one run to ``folder`` (see the module text)."""

    def __init__(self, folder: str | Path, *, scenario_path: str | Path | None = None,
                 meta: Mapping[str, Any] | None = None, flush_every: float = 0.5) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        if scenario_path is not None:
            shutil.copyfile(scenario_path, self.folder / "scenario.toml")
        info = {"layout": LAYOUT_VERSION,
                "started": datetime.now(UTC).isoformat(timespec="seconds"),
                **(meta or {})}
        (self.folder / "run.json").write_text(json.dumps(info, indent=2) + "\n")
        self.state = _Stream(self.folder / FILES["state"], STATE_SCHEMA)
        self.metrics = _Stream(self.folder / FILES["metrics"], METRICS_SCHEMA)
        self.events = _Stream(self.folder / FILES["events"], EVENTS_SCHEMA)
        self.flush_every = float(flush_every)
        self.last_flush = wallclock.monotonic()
        self.ticks = 0
        self._ticks: list[tuple[Frame, list[str], list[float | None]]] = []
        self._names: list[str] = []

    def append(self, frame: Frame, values: Mapping[str, float | None]) -> None:
        """One tick: every agent's row and every metric's row (flushes when one is due).

        The tick is only kept (its frame's arrays are read-only views of one state message) and
        turned into rows at the flush, all ticks at once: a few numpy calls per column per
        flush instead of per tick.
        """
        names = list(values)
        if names == self._names:
            names = self._names  # the same list object: the flush encodes it once
        else:
            self._names = names
        self._ticks.append((frame, names, list(values.values())))
        self.ticks += 1
        self.maybe_flush()

    def _rows(self) -> None:
        """The kept ticks as one chunk of state rows and one of metric rows."""
        ticks, self._ticks = self._ticks, []
        if not ticks:
            return
        frames = [t[0] for t in ticks]
        ns = np.array([f.n for f in frames], dtype=np.int64)

        def column(field: str, axis: int | None = None) -> np.ndarray:
            # one contiguous copy of every kept tick's column (a strided pos/vel view included)
            parts = [getattr(f, field) for f in frames]
            return np.concatenate(parts if axis is None else [p[:, axis] for p in parts])

        same_n = bool((ns == ns[0]).all())
        self.state.add({
            "tick": np.repeat(np.array([f.tick for f in frames], dtype=np.int64), ns),
            "time": np.repeat(np.array([f.time for f in frames], dtype=np.float64), ns),
            "id": (np.tile(np.arange(ns[0], dtype=np.int32), len(frames)) if same_n else
                   np.concatenate([np.arange(n, dtype=np.int32) for n in ns.tolist()])),
            "kind": column("kind"),
            "x": column("pos", 0), "y": column("pos", 1), "z": column("pos", 2),
            "vx": column("vel", 0), "vy": column("vel", 1), "vz": column("vel", 2),
            "heading": column("heading"), "battery": column("battery"),
            "alive": column("alive"), "emitting": column("emitting"),
        })
        ks = np.array([len(t[1]) for t in ticks], dtype=np.int64)
        first = ticks[0][1]
        if all(t[1] is first for t in ticks):  # one set of names: indices into it
            names: Any = pa.DictionaryArray.from_arrays(
                pa.array(np.tile(np.arange(len(first), dtype=np.int32), len(ticks))),
                pa.array(first, type=pa.string()))
        else:
            names = [name for t in ticks for name in t[1]]
        self.metrics.add({
            "tick": np.repeat(np.array([f.tick for f in frames], dtype=np.int64), ks),
            "time": np.repeat(np.array([f.time for f in frames], dtype=np.float64), ks),
            "name": names, "value": [v for t in ticks for v in t[2]]})

    def append_events(self, tick: int, time: float, events: Sequence[Mapping[str, Any]]) -> None:
        if not events:
            return
        ids = [e.get("id") if isinstance(e.get("id"), int) else None for e in events]
        self.events.add({"tick": np.full(len(events), tick, dtype=np.int64),
                         "time": np.full(len(events), float(time)),
                         "type": [str(e.get("type", "")) for e in events], "id": ids,
                         "json": [json.dumps(e, default=_jsonable) for e in events]})

    def maybe_flush(self, now: float | None = None) -> bool:
        now = wallclock.monotonic() if now is None else now
        if now - self.last_flush < self.flush_every:
            return False
        self.flush(now)
        return True

    def flush(self, now: float | None = None) -> None:
        self._rows()
        for stream in (self.state, self.metrics, self.events):
            stream.flush()
        self.last_flush = wallclock.monotonic() if now is None else now

    def close(self) -> None:
        self._rows()
        for stream in (self.state, self.metrics, self.events):
            stream.close()


def _jsonable(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.hex()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def read_stream(path: str | Path, schema: pa.Schema | None = None) -> pa.Table:
    """Every complete record batch of an Arrow IPC stream file, as one table.

    A file whose writer died mid-batch (no end-of-stream marker, a truncated tail) yields the
    batches before the damage; one that holds no complete schema yet (killed before its first
    flush) yields an empty table of ``schema`` (ArrowInvalid when ``schema`` is None).
    """
    with pa.OSFile(str(path), "rb") as source:
        try:
            reader = pa.ipc.open_stream(source)
        except pa.ArrowInvalid:
            if schema is None:
                raise
            return schema.empty_table()
        schema = reader.schema
        batches = []
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):
                break  # a truncated last batch: keep what was complete
    return pa.Table.from_batches(batches, schema=schema)


def pivot_metrics(long: pa.Table) -> pa.Table:
    """Metrics in long form -> one row per tick (ascending), one float64 column per metric.

    A cell is null where the metric was undefined or not computed at that tick.
    """
    ticks = long.column("tick").to_numpy()
    times = long.column("time").to_numpy()
    names = long.column("name").cast(pa.string()).to_numpy(zero_copy_only=False)
    values = long.column("value").to_numpy(zero_copy_only=False).astype(np.float64)
    valid = long.column("value").is_valid().to_numpy(zero_copy_only=False)
    uniq_ticks, row = np.unique(ticks, return_inverse=True)
    order = list(dict.fromkeys(names.tolist()))  # first-seen: the analyzer's order
    col = {name: k for k, name in enumerate(order)}
    idx = np.array([col[x] for x in names.tolist()], dtype=np.int64)
    table = np.full((uniq_ticks.size, len(order)), np.nan)
    mask = np.zeros_like(table, dtype=bool)
    table[row[valid], idx[valid]] = values[valid]
    mask[row[valid], idx[valid]] = True
    time_of = np.zeros(uniq_ticks.size)
    time_of[row] = times
    arrays = [pa.array(uniq_ticks, pa.int64()), pa.array(time_of, pa.float64())]
    arrays += [pa.array(table[:, k], pa.float64(), mask=~mask[:, k]) for k in range(len(order))]
    return pa.Table.from_arrays(arrays, names=["tick", "time", *order])


def load_run(path: str | Path) -> tuple[pa.Table, pa.Table]:
    """``(state, metrics)`` of the run folder ``path`` (see the module text for the layout).

    ``state`` has one row per (tick, agent); ``metrics`` one row per tick with a column per
    metric. Both read up to the last flushed batch, so a crashed run loads too.
    """
    folder = Path(path)
    state = read_stream(folder / FILES["state"], STATE_SCHEMA)
    metrics = pivot_metrics(read_stream(folder / FILES["metrics"], METRICS_SCHEMA))
    return state, metrics


def load_events(path: str | Path) -> pa.Table:
    """The world events of the run folder ``path`` (tick, time, type, id, json)."""
    return read_stream(Path(path) / FILES["events"], EVENTS_SCHEMA)
