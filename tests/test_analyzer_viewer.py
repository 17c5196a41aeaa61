"""The rerun recording from synthetic frames (file sink only; no viewer is ever started)."""

import dataclasses

import numpy as np
import pytest
from rerun.chunk import RrdReader

from shoal import protocol
from shoal.analyzer import scene
from shoal.analyzer.context import LinkReport, Setup
from shoal.analyzer.frame import Frame
from shoal.analyzer.viewer import Recorder, ViewerOptions, metric_path

KINDS = {"explorer": {"radius": 0.4, "sensors": ["sonar"], "emits_signal": True},
         "supporter": {"radius": 0.35, "sensors": ["signal"]}}


def setup(n):
    return Setup(sim="v", agent_kinds=("explorer",) + ("supporter",) * (n - 1),
                 agent_params=({},) * n, cycle=0.01, kinds=KINDS,
                 sensors={"signal": {"max_range": 20.0}})


def frame(tick, n, *, droplets=0, alive=None):
    pos = np.column_stack([np.arange(n) * 5.0, np.zeros(n), np.full(n, -10.0)])
    return Frame(tick=tick, time=tick * 0.01, kinds=("explorer", "supporter"),
                 kind=np.array([0] + [1] * (n - 1), np.int16), pos=pos, vel=np.zeros((n, 3)),
                 heading=np.zeros(n), battery=np.ones(n),
                 alive=np.ones(n, bool) if alive is None else alive,
                 emitting=np.array([True] + [False] * (n - 1)),
                 droplets=np.ones((droplets, 3)), slick=np.zeros((0, 3)))


def terrain_msg():
    heights = np.linspace(-30, -5, 5 * 4).reshape(4, 5)
    return protocol.decode("terrain", protocol.encode("terrain", {
        "v": 1, "nx": 5, "ny": 4, "origin": [0.0, 0.0], "spacing": [10.0, 10.0],
        "heights": heights.astype("<f8").tobytes()}))


def read(path):
    rows, chunks = {}, {}
    for c in RrdReader(str(path)).stream():
        rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
        chunks.setdefault(c.entity_path, []).append(c)
    return rows, chunks


def record(tmp_path, n, ticks, **options):
    path = tmp_path / "t.rrd"
    rec = Recorder(setup(n), ViewerOptions(save=str(path), flush_every=0.05, **options),
                   families=["alive", "range_ratio"])
    rec.start()
    rec.set_terrain(terrain_msg())
    for t in ticks:
        links = [LinkReport(t, t * 0.01, np.array([0, 1], np.int32), np.array([1, 2], np.int32),
                            np.array([True, False]))]
        rec.submit(frame(t, n, droplets=3), {"alive": float(n), "range_ratio.mean":
                                             None if t == 0 else 1.0}, links)
    rec.close()
    return read(path)


def test_recording_has_terrain_agents_metrics_and_strips(tmp_path):
    rows, chunks = record(tmp_path, 4, range(30))
    assert [c.is_static for c in chunks["/world/terrain"]] == [True]
    mesh = chunks["/world/terrain"][0].to_record_batch()
    assert len(mesh.column("Mesh3D:vertex_positions")[0]) == 20
    assert len(mesh.column("Mesh3D:triangle_indices")[0]) == 2 * 4 * 3
    for i in range(4):
        assert rows[f"/world/agents/{i}"] == 30
    assert rows["/metrics/alive"] == 30
    assert rows["/metrics/range_ratio/mean"] == 29  # undefined at tick 0: no sample
    assert rows["/world/links"] == 30 and rows["/world/signal"] == 30
    assert rows["/world/droplets"] == 3  # ticks 0, 10, 20: ten per simulated second
    names = set(chunks["/world/agents/0"][0].timeline_names)
    assert names >= {"tick", "sim_time"}


def test_large_swarms_use_one_batch_entity(tmp_path):
    rows, _ = record(tmp_path, 12, range(5), max_agent_entities=10)
    assert rows["/world/agents/all"] == 5
    assert not any(p.startswith("/world/agents/1") for p in rows)


def test_scene_frames_are_thinned_when_behind_but_metrics_are_complete(tmp_path):
    rows = {}
    for live in (False, True):
        path = tmp_path / f"t{live}.rrd"
        options = ViewerOptions(save=str(path), scene_budget=10)
        rec = Recorder(setup(3), options)
        rec.open_sinks()
        rec.options = dataclasses.replace(options, web=live)  # as if a viewer were attached
        for t in range(100):  # queued before the sending thread starts: one batch of 100
            rec.submit(frame(t, 3), {"alive": 3.0}, [])
        rec.start_thread()
        rec.close()
        rows[live], _ = read(path)
    assert rows[True]["/metrics/alive"] == rows[False]["/metrics/alive"] == 100
    assert rows[False]["/world/agents/0"] == 100  # a file alone: every frame
    assert rows[True]["/world/agents/0"] == 11  # live: every 10th tick and the latest


def test_metric_paths():
    assert metric_path("range_ratio.mean") == "metrics/range_ratio/mean"
    assert metric_path("alive") == "metrics/alive"


def test_depth_colours_run_from_dark_deep_to_light_shallow():
    c = scene.depth_colors(np.array([-40.0, -20.0, 0.0]))
    assert c.shape == (3, 4) and (c[:, 3] == 255).all()
    assert c[0, :3].sum() < c[1, :3].sum() < c[2, :3].sum()


def test_agent_colours_by_kind_and_grey_when_dead():
    f = frame(0, 3, alive=np.array([True, True, False]))
    c = scene.agent_colors(f)
    assert (c[0] == scene.KIND_RGB[0]).all() and (c[1] == scene.KIND_RGB[1]).all()
    assert (c[2] == scene.DEAD_RGB).all()


def test_signal_segments_within_range_to_alive_listeners_only():
    f = frame(0, 6, alive=np.array([True, True, True, True, True, False]))
    listeners = np.array([False, True, True, True, True, True])
    seg = scene.signal_segments(f, listeners, max_range=12.0)
    assert seg.shape == (2, 2, 3)  # agents at 5 m and 10 m; 15 m too far; 25 m dead
    assert seg[:, 1, 0].tolist() == pytest.approx([5.0, 10.0])
    assert scene.signal_segments(f, listeners, 12.0, terrain=None).shape == (2, 2, 3)


def test_signal_segments_blocked_by_the_seabed():
    from shoal.world.terrain import Terrain
    wall = np.full((3, 5), -40.0)
    wall[:, 2] = 0.0  # a ridge at x = 5 between the Explorer and the first Supporter
    terrain = Terrain(wall, (-5.0, -10.0), (5.0, 10.0))
    f = frame(0, 2)
    assert scene.signal_segments(f, np.array([False, True]), 50.0, terrain).shape == (0, 2, 3)


def test_link_segments_drop_self_and_unknown_ids():
    f = frame(0, 3)
    seg = scene.link_segments(f, np.array([0, 1, 2, 9], np.int32), np.array([1, 1, 0, 0],
                                                                         np.int32))
    assert seg.shape == (2, 2, 3)


def test_the_blueprint_puts_a_3d_view_beside_one_plot_per_metric_family(tmp_path):
    record(tmp_path, 3, range(3))
    reader = RrdReader(str(tmp_path / "t.rrd"))
    (store,) = reader.blueprints()
    classes = []
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            classes += [x for row in batch.column("ViewBlueprint:class_identifier").to_pylist()
                        for x in (row if isinstance(row, list) else [row])]
    assert sorted(classes) == ["3D", "TimeSeries", "TimeSeries"]  # families: alive, range_ratio
