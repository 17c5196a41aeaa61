"""Study tables and time plots from hand-made runs and tick tables (pure units)."""

from __future__ import annotations

import pyarrow as pa
import pytest

from shoal.analyzer.study.plots import plot_time
from shoal.analyzer.study.report import markdown_table
from shoal.errors import ShoalError


def runs_table():
    return pa.table({
        "run": ["a", "b", "c", "d"], "status": ["ok", "ok", "ok", "failed"],
        "range": [10.0, 10.0, 5.0, 5.0], "behaviour": ["sphere", "sphere", "basic", "basic"],
        "range_ratio.mean:mean": [1.0, 2.0, 3.0, None],
        "spatial_entropy:mean": [0.5, None, 0.25, None]})


def test_a_row_per_combination_with_mean_and_std_over_its_ok_runs():
    text = markdown_table(runs_table(), ["range", "behaviour"],
                          [("team", "range_ratio.mean"), ("H", "spatial_entropy:mean")],
                          headers={"range": "range (m)"})
    assert text.splitlines() == [
        "| range (m) | behaviour | runs | team | H |",
        "| ---: | --- | ---: | ---: | ---: |",
        "| 5 | basic | 1 | 3.00 | 0.25 |",          # the failed run is not counted
        "| 10 | sphere | 2 | 1.50 ± 0.50 | 0.50 |",  # sorted by range; None left out
    ]
    with pytest.raises(ShoalError, match="--by 'nope'"):
        markdown_table(runs_table(), ["nope"], [("team", "range_ratio.mean")])
    with pytest.raises(ShoalError, match="--y nosuch"):
        markdown_table(runs_table(), ["range"], [("x", "nosuch")])


def test_plot_over_time_draws_a_png_and_names_unknown_metrics(tmp_path):
    ticks = pa.table({"run": ["a", "a", "b", "b"], "docking": [True, True, False, False],
                      "tick": [0, 100, 0, 100], "time": [0.0, 1.0, 0.0, 1.0],
                      "metric": ["powered.node"] * 4, "value": [4.0, 4.0, 4.0, 3.0]})
    path = plot_time(ticks, "powered.node", "docking", tmp_path / "p.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ShoalError, match="--y alive: not a per-tick metric"):
        plot_time(ticks, "alive", None, tmp_path / "q.png")
    with pytest.raises(ShoalError, match="--hue seed"):
        plot_time(ticks, "powered.node", "seed", tmp_path / "q.png")
