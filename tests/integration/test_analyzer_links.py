"""Connectivity from the real router: chatty Supporters broadcast, the router reports the links,
the analyzer's connectivity metric and the rerun link strips follow them."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader
from test_analyzer_support import EXPLORER, SHOAL, Run

from shoal.analyzer import load_run

pytestmark = pytest.mark.integration
TICKS = 400
HERE = Path(__file__).resolve().parent


def test_connectivity_follows_the_routers_delivered_links(tmp_path):
    run = Run(tmp_path, "an_links")
    run.env["PYTHONPATH"] = os.pathsep.join([str(HERE), run.env.get("PYTHONPATH", "")])
    try:
        # the agents start after the router and the analyzer are up, which with a cold numba
        # cache (the router compiles every kernel first) is longer than the default 20 s
        run.world(TICKS, None, "--join-timeout", "180")
        run.start("router", [*SHOAL, "router", "--sim", run.sim, "--connect", run.endpoint])
        run.wait_line("router", "router")
        run.analyzer("--run-dir", "run", "--save", "run.rrd")
        run.agents("explorer", 0, 1, EXPLORER)
        run.agents("supporter", 1, 10, "test_analyzer_support:Chatty")
        assert run.wait("world") == 0
        assert run.wait("analyzer", 60) == 0
    finally:
        run.stop()
    _, metrics = load_run(tmp_path / "run")
    edges = np.array(metrics.column("connectivity.edges").to_pylist())
    comps = np.array(metrics.column("connectivity.components").to_pylist())
    alive = np.array(metrics.column("alive").to_pylist())
    assert edges.max() >= 1, "no delivered link reached the analyzer"
    assert comps.min() < 11
    assert np.all(comps <= alive) and np.all(comps >= alive - edges)  # a graph's bounds
    largest = np.array(metrics.column("connectivity.largest_fraction").to_pylist())
    assert np.all(largest[comps < 11] > 1 / 11)
    strips = 0
    for chunk in RrdReader(str(tmp_path / "run.rrd")).stream():
        if chunk.entity_path == "/world/links":
            column = chunk.to_record_batch().column("LineStrips3D:strips")
            strips += sum(len(row) for row in column.to_pylist() if row)
    assert strips >= 1
