"""``shoal evolve``: improves over 5 generations, reproducible under a seed, resumes after SIGKILL.

The small problem: evolve the Supporters' specified range so that the team's actual/specified
ratio over a 1 s run is 1 (the range that matches where the team starts), in-process.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ARGS = ["evolve", "explorer_supporters", "--params", "agents.supporter.params.range=3.0:60.0",
        "--fitness=-abs(mean(\"range_ratio.mean\") - 1)", "--set", "simulation.duration=1",
        "--set", "metrics.range_ratio.after=0", "--population", "4", "--seed", "3",
        "--jobs", "2", "--quiet"]


def evolve(out: Path, generations: int = 5) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "shoal.cli", *ARGS, "--out", str(out),
                           "--generations", str(generations)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    return proc


def trials(out: Path) -> list[dict]:
    with open(out / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def evolved(tmp_path_factory):
    out = tmp_path_factory.mktemp("evolve") / "a"
    evolve(out)
    return out


def test_fitness_improves_over_five_generations(evolved):
    with open(evolved / "generations.csv", newline="") as f:
        gens = list(csv.DictReader(f))
    assert [int(g["generation"]) for g in gens] == [0, 1, 2, 3, 4]
    first, last = gens[0], gens[-1]
    assert float(last["best_so_far"]) > float(first["best"])  # a better candidate was found
    best_so_far = [float(g["best_so_far"]) for g in gens]
    assert best_so_far == sorted(best_so_far)
    assert (evolved / "fitness.png").stat().st_size > 0
    best = (evolved / "best.toml").read_text()
    from shoal.scenarios import load

    scenario = load(str(evolved / "best.toml"))  # a scenario `shoal run` accepts
    chosen = scenario.agents[1].params["range"]
    assert 3.0 <= chosen <= 60.0 and "range" in best


def test_the_same_seed_gives_the_same_evolution(evolved, tmp_path):
    evolve(tmp_path / "b", generations=2)  # the first two generations of the same evolution
    assert trials(tmp_path / "b") == trials(evolved)[:8]


def test_killed_and_restarted_it_continues(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "shoal.cli", *ARGS, "--out", str(out),
                             "--generations", "3"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read().decode()
        if (out / "trials.csv").exists() and len(trials(out)) >= 4:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {t["trial"]: t for t in trials(out)}
    time.sleep(1.0)  # the pool's workers die with it
    evolve(out, generations=3)
    after = trials(out)
    assert sum(1 for t in after if t["state"] == "COMPLETE") == 12  # in-flight ones replaced
    for number, row in before.items():  # what finished before the kill is kept as it was
        assert next(t for t in after if t["trial"] == number) == row
