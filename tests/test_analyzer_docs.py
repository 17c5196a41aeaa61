"""docs/analyzer.md stays true: its [metrics] example loads, its custom metric runs."""

import dataclasses
import re
import tomllib
from pathlib import Path

import numpy as np

from shoal.analyzer.context import Context, Setup
from shoal.analyzer.frame import Frame
from shoal.analyzer.metrics import load_metrics
from shoal.scenarios import load

DOC = (Path(__file__).resolve().parents[1] / "docs" / "analyzer.md").read_text()


def blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", DOC, flags=re.S)


def test_the_metrics_table_example_loads_every_metric():
    table = tomllib.loads(next(b for b in blocks("toml") if "[metrics]" in b))["metrics"]
    setup = dataclasses.replace(Setup.from_scenario(load(None)), metrics=table)
    names = [m.name for m in load_metrics(setup)]
    assert names == ["alive", "state_entropy", "spatial_entropy", "range_ratio",
                     "bearing_spread", "connectivity", "powered", "delivery", "cycle"]


def test_the_custom_metric_example_runs():
    source = next(b for b in blocks("python") if "class MeanDepth" in b)
    namespace: dict = {}
    exec(compile(source, "docs/analyzer.md", "exec"), namespace)  # noqa: S102
    setup = Setup.from_scenario(load(None))
    metric = namespace["MeanDepth"]({"scale": 2.0}, setup)
    n = 3
    frame = Frame(0, 0.0, ("explorer",), np.zeros(n, np.int16),
                  np.array([[0, 0, -4.0], [0, 0, -8.0], [0, 0, -100.0]]), np.zeros((n, 3)),
                  np.zeros(n), np.zeros(n), np.array([True, True, False]), np.zeros(n, bool),
                  np.zeros((0, 3)), np.zeros((0, 3)))
    assert metric.update(frame, Context(n)) == {"mean_depth": 12.0}
