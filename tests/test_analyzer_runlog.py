"""The run log: Arrow IPC streams in a run folder, readable up to the last complete batch."""

import os

import numpy as np
import pyarrow as pa
import pytest

from shoal.analyzer import load_events, load_run
from shoal.analyzer.frame import Frame
from shoal.analyzer.runlog import (
    FILES,
    STATE_SCHEMA,
    RunLog,
    new_run_dir,
    pivot_metrics,
    read_stream,
)


def frame(tick, n=3):
    pos = np.arange(3 * n, dtype=np.float64).reshape(n, 3) + tick
    return Frame(tick=tick, time=tick * 0.01, kinds=("explorer", "supporter"),
                 kind=np.array([0] + [1] * (n - 1), np.int16), pos=pos, vel=pos * 0.1,
                 heading=np.zeros(n), battery=np.full(n, 5.0),
                 alive=np.array([True] * (n - 1) + [tick < 5]), emitting=np.zeros(n, bool),
                 droplets=np.zeros((0, 3)), slick=np.zeros((0, 3)))


def write(folder, ticks, flush_every=1e9, scenario=None):
    log = RunLog(folder, scenario_path=scenario, meta={"sim": "t"}, flush_every=flush_every)
    for t in ticks:
        log.append(frame(t), {"alive": float(frame(t).alive.sum()),
                              "ratio": None if t % 2 else t / 10})
    return log


def test_state_and_metrics_round_trip(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[simulation]\nname = 't'\n")
    log = write(tmp_path / "run", range(10), scenario=scenario)
    log.append_events(4, 0.04, [{"type": "death", "id": 2, "reason": "token"}])
    log.close()
    assert (tmp_path / "run" / "scenario.toml").read_text() == scenario.read_text()
    state, metrics = load_run(tmp_path / "run")
    assert state.num_rows == 30
    assert state.column("tick").to_pylist()[:4] == [0, 0, 0, 1]
    last = state.slice(27, 3).to_pydict()
    assert last["x"] == [9.0, 12.0, 15.0] and last["alive"] == [True, True, False]
    assert metrics.column_names == ["tick", "time", "alive", "ratio"]
    assert metrics.column("tick").to_pylist() == list(range(10))
    assert metrics.column("alive").to_pylist() == [3.0] * 5 + [2.0] * 5
    assert metrics.column("ratio").to_pylist()[:4] == [0.0, None, 0.2, None]
    events = load_events(tmp_path / "run").to_pydict()
    assert events["type"] == ["death"] and events["id"] == [2]


def test_batches_are_flushed_when_due(tmp_path):
    log = write(tmp_path / "run", range(3), flush_every=1e9)
    assert read_stream(tmp_path / "run" / FILES["state"], STATE_SCHEMA).num_rows == 0
    assert log.maybe_flush(now=log.last_flush + 2e9)
    assert read_stream(tmp_path / "run" / FILES["state"]).num_rows == 9


def test_a_killed_writer_leaves_a_file_readable_up_to_the_last_complete_batch(tmp_path):
    log = write(tmp_path / "run", range(4))
    log.flush()
    write_more = [5, 6, 7]
    for t in write_more:
        log.append(frame(t), {"alive": 1.0})
    log.flush()
    # no close (no end-of-stream marker), and a torn last batch
    path = tmp_path / "run" / FILES["state"]
    size = path.stat().st_size
    os.truncate(path, size - 40)
    state = read_stream(path)
    assert sorted(set(state.column("tick").to_pylist())) == [0, 1, 2, 3]
    state, metrics = load_run(tmp_path / "run")  # metrics file intact without its EOS marker
    assert metrics.column("tick").to_pylist() == [0, 1, 2, 3, 5, 6, 7]


def test_pivot_keeps_first_seen_metric_order_and_sorts_ticks():
    long = pa.table({"tick": pa.array([2, 2, 1, 1], pa.int64()),
                     "time": [0.02, 0.02, 0.01, 0.01],
                     "name": pa.array(["b", "a", "b", "c"]).dictionary_encode(),
                     "value": pa.array([1.0, None, 3.0, 4.0])})
    wide = pivot_metrics(long)
    assert wide.column_names == ["tick", "time", "b", "a", "c"]
    assert wide.to_pydict() == {"tick": [1, 2], "time": [0.01, 0.02], "b": [3.0, 1.0],
                                "a": [None, None], "c": [4.0, None]}


def test_new_run_dirs_are_fresh(tmp_path):
    a = new_run_dir("sim", tmp_path)
    a.mkdir(parents=True)
    b = new_run_dir("sim", tmp_path)
    assert a != b and a.name.startswith("sim-") and not b.exists()


def test_loading_a_missing_run_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_run(tmp_path / "nope")
