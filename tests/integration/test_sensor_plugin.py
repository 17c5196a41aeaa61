"""A sensor from outside the package, added by one scenario line, works end to end.

``tests/turbidity_sensor.py`` (a module under tests/, importable through PYTHONPATH) and the
default scenario with :data:`SCENARIO` added (and ``"turbidity"`` in the Supporters' suite): the
Supporters' join replies list it, every sense message carries it with its noise, the run log
records it, and ``shoal conform`` sends it to a real SDK agent, which conforms. Nothing else in
the tree knows the sensor. docs/sensors.md's "Adding a sensor" shows exactly this example.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from launcher_support import LauncherProcess, env_for, free_port

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
SCENARIO = """\
[sensors.turbidity]
use = "turbidity_sensor:SENSOR"    # this line adds the sensor; other keys: its options
"""
SUITE = '"sonar", "signal"]'  # the end of the Supporters' sensors list


def plugin_scenario(path: Path, behaviour: str | None = None) -> Path:
    default = (REPO / "scenarios" / "explorer_supporters.toml").read_text()
    text = default.replace("[kinds.explorer]", SCENARIO + "\n[kinds.explorer]", 1)
    text = text.replace(SUITE, '"sonar", "signal", "turbidity"]', 1)
    if behaviour:
        text = text.replace('behaviour = "shoal.agents.supporter:Supporter"',
                            f'behaviour = "{behaviour}"', 1)
    assert text.count("turbidity") == 3
    path.write_text(text)
    return path


def plugin_env(tmp_path: Path) -> dict[str, str]:
    path = os.pathsep.join([str(REPO / "tests"), str(REPO / "tests" / "integration")])
    return dict(env_for(tmp_path), PYTHONPATH=path, SHOAL_TEST_SENSE_LOG=str(tmp_path / "log"))


def section(title: str) -> str:
    text = (REPO / "docs" / "sensors.md").read_text()
    return text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_docs_show_exactly_this_example():
    blocks = re.findall(r"```(\w+)\n(.*?)```", section("Adding a sensor"), re.S)
    assert ("python", (REPO / "tests" / "turbidity_sensor.py").read_text()) in blocks
    assert any(lang == "toml" and SCENARIO in body for lang, body in blocks)


def test_the_sensor_reaches_every_carrier_with_its_noise_and_the_run_log(tmp_path):
    from shoal.analyzer import load_run
    from shoal.scenarios import load
    from shoal.world.build import build_terrain

    path = plugin_scenario(tmp_path / "turbid.toml", "sensor_probe:SensorProbe")
    (tmp_path / "log").mkdir()
    folder = tmp_path / "run"
    run = LauncherProcess([str(path), "--ticks", "150", "--quiet", "--run-dir", str(folder),
                           "--listen", f"tcp/127.0.0.1:{free_port()}"], tmp_path,
                          env=plugin_env(tmp_path))
    assert run.wait(300) == 0, "\n".join(run.lines) + run.stderr
    probes = {int(p.stem.split("-")[1]): json.loads(p.read_text())
              for p in (tmp_path / "log").glob("probe-*.json")}
    assert sorted(probes) == list(range(1, 11))
    for probe in probes.values():  # the join reply's suite, then every tick's sense
        assert probe["sensors"][-1] == "turbidity"
        assert len(probe["turbidity"]) >= 140
        assert all(type(v) is float for v in probe["turbidity"].values())

    meta = json.loads((folder / "run.json").read_text())
    assert meta["sensors"]["turbidity"] == "turbidity_sensor:SENSOR"
    assert "turbidity" in meta["kind_sensors"]["supporter"]
    assert "turbidity" not in meta["kind_sensors"]["explorer"]

    # the noise: measured - true (from the logged positions and the scenario's seabed) is the
    # sensor's gaussian (sigma 0.1 NTU), quantised to its resolution (0.01 NTU)
    state, _ = load_run(folder)
    terrain = build_terrain(load(path))
    rows = state.to_pydict()
    residuals = []
    for tick, agent, x, y, z in zip(rows["tick"], rows["id"], rows["x"], rows["y"], rows["z"],
                                    strict=True):
        measured = probes.get(agent, {}).get("turbidity", {}).get(str(tick))
        if measured is not None:
            altitude = max(z - float(terrain.height_at(np.array([[x, y]]))[0]), 0.0)
            residuals.append(measured - (0.5 + 20.0 * np.exp(-altitude / 2.0)))
            assert abs(measured * 100 - round(measured * 100)) < 1e-6
    residuals = np.array(residuals)
    assert residuals.size >= 1000
    assert abs(residuals.mean()) < 0.02 and 0.08 < residuals.std() < 0.12


def test_shoal_conform_sends_the_sensor_and_a_real_agent_conforms(tmp_path):
    path = plugin_scenario(tmp_path / "turbid.toml")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = plugin_env(tmp_path)
    shoal = [sys.executable, "-m", "shoal.cli"]
    checker = subprocess.Popen(
        [*shoal, "conform", "--scenario", str(path), "--sim", "turbidconf", "--listen", endpoint,
         "--ticks", "6", "--timeout", "60", "--tick-timeout", "3"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    agent = subprocess.Popen(
        [*shoal, "agent", "supporter", "--sim", "turbidconf", "--connect", endpoint, "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        out, err = checker.communicate(timeout=150)
    finally:
        agent.kill()
        agent.wait()
        if checker.poll() is None:
            checker.kill()
    assert checker.returncode == 0, out + err
    assert "conforms: " in out and "FAIL" not in out
    join = next(line for line in out.splitlines() if "join: the request decodes" in line)
    assert join.endswith("sonar, signal, turbidity")
