"""The analyzer as a real process beside a real world and real agents (loopback only).

- the default scenario for 300 ticks with ``--save``: the .rrd holds the terrain mesh, one
  entity per agent and every metric series with one sample per tick; the run log agrees;
- a SIGKILLed analyzer leaves a run log readable up to its last flush;
- a SIGKILLed agent shows in the ``alive`` metric within one tick of the world's death event.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from rerun.chunk import RrdReader
from test_analyzer_support import SHOAL, MetricsWatcher, Run

from shoal.analyzer import load_events, load_run
from shoal.analyzer.runlog import FILES, METRICS_SCHEMA, STATE_SCHEMA, read_stream

pytestmark = pytest.mark.integration
TICKS = 300


def rrd_rows(path):
    rows: dict[str, int] = {}
    chunks: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
        chunks.setdefault(chunk.entity_path, []).append(chunk)
    return rows, chunks


def test_default_scenario_saved_to_rrd_with_terrain_agents_and_metric_series(tmp_path):
    run = Run(tmp_path, "an_rrd")
    watcher = None
    try:
        run.world(TICKS)
        run.analyzer("--run-dir", "run", "--save", "run.rrd")
        watcher = MetricsWatcher(run)
        run.default_agents([(1, 10)])
        assert run.wait("world") == 0
        assert run.wait("analyzer", 60) == 0
    finally:
        if watcher is not None:
            watcher.close()
        run.stop()
    assert f"stopped after {TICKS + 1} ticks" in run.text("analyzer")

    rows, chunks = rrd_rows(tmp_path / "run.rrd")
    terrain = chunks["/world/terrain"]
    assert all(c.is_static for c in terrain)
    batch = terrain[0].to_record_batch()
    vertices = batch.column("Mesh3D:vertex_positions")[0]
    assert len(vertices) == 129 * 129  # the default scenario's 129 x 129 vertices
    assert len(batch.column("Mesh3D:triangle_indices")[0]) == 2 * 128 * 128
    assert len(batch.column("Mesh3D:vertex_colors")[0]) == 129 * 129

    agents = sorted(p for p in rows if p.startswith("/world/agents/"))
    assert agents == sorted(f"/world/agents/{i}" for i in range(11))
    for path in agents:
        assert rows[path] == TICKS + 1
        assert set(chunks[path][0].timeline_names) >= {"tick", "sim_time"}
    metric_paths = [p for p in rows if p.startswith("/metrics/")]
    for name in ("alive", "alive/tokens", "range_ratio/mean", "range_ratio/closest",
                 "spatial_entropy", "connectivity/components", "cycle/deadline_misses",
                 "entropy/state"):
        assert f"/metrics/{name}" in metric_paths, name
    assert rows["/metrics/alive"] == TICKS + 1
    assert rows["/metrics/range_ratio/mean"] == TICKS + 1
    ticks = np.concatenate([c.to_record_batch().column("tick").to_numpy()
                            for c in chunks["/metrics/alive"]])
    assert sorted(ticks.tolist()) == list(range(TICKS + 1))
    assert rows["/world/signal"] == TICKS + 1 and rows["/world/links"] == TICKS + 1

    state, metrics = load_run(tmp_path / "run")
    assert metrics.column("tick").to_pylist() == list(range(TICKS + 1))
    assert state.num_rows == 11 * (TICKS + 1)
    assert (tmp_path / "run" / "scenario.toml").exists()
    assert metrics.column("alive").to_pylist() == [11.0] * (TICKS + 1)
    ratio = np.array(metrics.column("range_ratio.mean").to_pylist(), dtype=float)
    assert np.all(np.isfinite(ratio)) and np.all(ratio > 0)
    # the run log's state equals what the metrics were computed from: closest ratio recomputed
    last = state.filter(state.column("tick").to_numpy() == TICKS).to_pydict()
    pos = np.column_stack([last["x"], last["y"], last["z"]])
    d = np.linalg.norm(pos[1:] - pos[0], axis=1)
    assert metrics.column("range_ratio.closest").to_pylist()[-1] == pytest.approx(d.min() / 10.0)
    published = {m["tick"] for m in watcher.messages}
    assert published and max(published) == TICKS


def test_sigkilled_analyzer_leaves_a_run_log_readable_up_to_its_last_flush(tmp_path):
    run = Run(tmp_path, "an_kill")
    try:
        run.world(100000)
        analyzer = run.analyzer("--run-dir", "run")
        run.default_agents([(1, 10)])
        state_file = tmp_path / "run" / FILES["state"]
        deadline = time.monotonic() + 60
        metrics_file = tmp_path / "run" / FILES["metrics"]
        while time.monotonic() < deadline:  # wait for a few flushes (every 0.5 s)
            # both streams: at a thousand ticks a second one flush is hundreds of ticks, and
            # the metrics of a tick are written after its state
            logged = read_stream(metrics_file, METRICS_SCHEMA).column("tick").to_numpy()
            if (read_stream(state_file, STATE_SCHEMA).num_rows >= 11 * 300
                    and np.unique(logged).size >= 300):
                break
            time.sleep(0.2)
        analyzer.send_signal(signal.SIGKILL)
        assert analyzer.wait(10) == -signal.SIGKILL
        assert run.procs["world"].poll() is None  # the world goes on without its analyzer
    finally:
        run.stop()
    state, metrics = load_run(tmp_path / "run")
    ticks = metrics.column("tick").to_numpy()
    assert ticks.size >= 300
    assert np.array_equal(ticks, np.arange(ticks[0], ticks[0] + ticks.size))  # no holes
    state_ticks = np.unique(state.column("tick").to_numpy())
    assert np.array_equal(state_ticks, np.arange(state_ticks[0], state_ticks[-1] + 1))
    assert state.num_rows == 11 * state_ticks.size
    # state, metrics and events are flushed together; a kill between them costs one batch
    assert abs(int(state_ticks[-1]) - int(ticks[-1])) <= 300
    assert "join" in load_events(tmp_path / "run").column("type").to_pylist()


def test_killed_agent_shows_in_alive_within_one_tick_of_the_world_marking_it_dead(tmp_path):
    run = Run(tmp_path, "an_alive")
    watcher = None
    try:
        run.world(100000)
        run.analyzer("--run-dir", "run")
        watcher = MetricsWatcher(run)
        run.default_agents([(1, 2), (3, 1), (4, 7)])
        watcher.wait_tick(150)
        run.procs["agent-3"].send_signal(signal.SIGKILL)
        start = watcher.messages[-1]["tick"]
        watcher.wait_tick(start + 200)
    finally:
        if watcher is not None:
            watcher.close()
        run.stop()
    assert run.procs["analyzer"].returncode == 0
    events = load_events(tmp_path / "run").to_pydict()
    deaths = [t for t, kind, i in zip(events["tick"], events["type"], events["id"], strict=True)
              if kind == "death" and i == 3]
    assert len(deaths) == 1
    death_tick = deaths[0]
    _, metrics = load_run(tmp_path / "run")
    ticks = np.array(metrics.column("tick").to_pylist())
    alive = np.array(metrics.column("alive").to_pylist())
    first_low = int(ticks[np.argmax(alive < 11)])
    assert np.all(alive[ticks < first_low] == 11)
    assert first_low - death_tick <= 1
    assert first_low >= death_tick
    # the rows after the death and before the stop (the watcher saw 200 more ticks before
    # run.stop(); the stop itself takes the other tokens away, so the last rows may show 0);
    # the analyzer sees the token go on its own link, a tick or so apart from the world
    after = (ticks >= first_low + 10) & (ticks < first_low + 150)
    assert after.sum() >= 100
    tokens = np.array(metrics.column("alive.tokens").to_pylist(), dtype=float)
    assert np.all(tokens[after] == 10)
    supporters = np.array(metrics.column("alive.supporter").to_pylist())
    assert supporters[0] == 10 and np.all(supporters[after] == 9)


def test_view_of_a_running_simulation_records_without_publishing_or_logging(tmp_path):
    run = Run(tmp_path, "an_view")
    watcher = None
    try:
        run.world(200)
        run.start("view", [*SHOAL, "view", "--sim", run.sim, "--connect", run.endpoint,
                           "--save", "view.rrd"])
        run.wait_line("view", "ready")
        watcher = MetricsWatcher(run)
        run.default_agents([(1, 10)])
        assert run.wait("world") == 0
        assert run.wait("view", 60) == 0
    finally:
        if watcher is not None:
            watcher.close()
        run.stop()
    assert watcher.messages == []  # shoal view publishes nothing
    assert not (tmp_path / "runs").exists()
    rows, _ = rrd_rows(tmp_path / "view.rrd")
    assert rows["/metrics/alive"] == 201
    assert all(rows[f"/world/agents/{i}"] == 201 for i in range(11))
    assert "/world/terrain" in rows
