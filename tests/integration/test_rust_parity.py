"""The Rust behaviours give the Python behaviours' actions, and the same runs.

1. One sense stream (generated once from a seeded numpy stream, covering every rule: searching,
   approach, retreat, hold, orbit, lost signal, seabed and surface, dropouts, several emitters)
   is fed to each Python behaviour and, through ``shoal-replay``, to the same Rust behaviour:
   every action must agree to 1e-12 (they agree exactly: the same formulas in the same order,
   the same libm, and numpy's own PCG64 and ziggurat for the sphere variant's draws).
2. The default scenario under one seed, lockstep, 1000 ticks, with all-Python agents and with
   all-Rust agents: every body's trajectory (the analyzer's run log) agrees to 1e-6 m.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import msgpack
import numpy as np
import pytest
from launcher_support import REPO, LauncherProcess
from rust_support import rust_binary

from shoal.agents.beacon import Beacon
from shoal.agents.behaviour import AgentInfo, Reading
from shoal.agents.explorer import Explorer
from shoal.agents.supporter import Supporter
from shoal.agents.tender import Tender

pytestmark = pytest.mark.integration

TICKS = 1500


def _level(d: float) -> float:
    return 170.0 - 20.0 * math.log10(d) - d / 1000.0


def _unit(v: np.ndarray) -> list[float]:
    return [float(x) for x in v / np.linalg.norm(v)]


def sense_stream(agent_id: int, *, emitters: int = 1, seed: int = 5) -> list[dict]:
    """Readings of a vehicle near one or more emitters, every branch of the rules visited."""
    rng = np.random.default_rng(seed)
    out = []
    bearing, depth = 40.0, 8.0
    distance = 25.0
    for tick in range(TICKS):
        phase = tick // 150  # far, near, at range, lost, ... in turn
        target = (30.0, 4.0, 10.3, 10.0, 10.0, 6.0, 25.0, 9.8, 14.0, 3.0)[phase % 10]
        distance += 0.05 * (target - distance) + rng.normal(scale=0.2)
        distance = max(distance, 0.5)
        bearing = (bearing + rng.normal(scale=3.0)) % 360.0
        depth = float(np.clip(depth + rng.normal(scale=0.3), 0.1, 40.0))
        sensors: dict = {
            "pressure": None if rng.random() < 0.03 else depth * 1.0058,
            "compass": None if rng.random() < 0.03 else bearing,
            "compass_pitch": None if rng.random() < 0.03 else float(rng.normal(scale=4.0)),
            "battery": float(max(0.0, 1.0 - tick / TICKS)),
            "sonar": [float(rng.uniform(0.5, 50.0)), float(rng.uniform(0.5, 50.0)),
                      float(rng.choice([50.0, rng.uniform(0.2, 30.0)]))],
        }
        lost = phase % 10 in (3, 4) and rng.random() < 0.9
        if lost or tick < 20:
            sensors.update(signal_id=[], signal_dir=[], signal_strength=[])
        else:
            ids = sorted(rng.choice(np.arange(1, 40), size=emitters, replace=False).tolist())
            if emitters > 1 and 0 not in ids:
                ids[0] = 0
            ids.sort()
            dirs = [_unit(rng.normal(size=3)) for _ in ids]
            levels = [_level(distance * (1.0 + 0.5 * k)) + float(rng.normal(scale=0.5))
                      for k, _ in enumerate(ids)]
            sensors.update(signal_id=[int(i) for i in ids], signal_dir=dirs,
                           signal_strength=levels)
        out.append({"v": 1, "id": agent_id, "tick": tick, "time": tick * 0.01,
                    "sensors": sensors})
    return out


def reply(agent_id: int, kind: str, params: dict) -> dict:
    return {"v": 1, "ok": True, "id": agent_id, "kind": kind, "sim": "parity",
            "pos": [10.0, 20.0, -8.0], "heading": 0.7, "dt": 0.01, "tick": 0,
            "mode": "lockstep", "sensors": ["pressure", "compass", "sonar", "signal"],
            "params": params}


def python_acts(cls, join: dict, senses: list[dict]) -> list[dict]:
    info = AgentInfo.from_reply(join)
    behaviour = cls()
    behaviour.bind(info)
    return [behaviour.act(Reading(s["id"], s["tick"], s["time"], s["sensors"]))
            .message(s["id"], s["tick"]) for s in senses]


def _unpack_all(data: bytes) -> list[dict]:
    unpacker = msgpack.Unpacker(raw=False)
    unpacker.feed(data)
    return list(unpacker)


def worst(a: list[dict], b: list[dict]) -> float:
    """The largest difference of any action value; inf when the fields differ."""
    assert len(a) == len(b)
    diff = 0.0
    for x, y in zip(a, b, strict=True):
        if set(x) != set(y) or x.get("emit") != y.get("emit") or x.get("dock") != y.get("dock"):
            return math.inf
        for key in ("thrust", "fins"):
            for p, q in zip(x.get(key, ()), y.get(key, ()), strict=True):
                diff = max(diff, abs(p - q))
    return diff


SUPPORTER_VARIANTS = {
    "basic": {"range": 10.0, "tolerance": 1.0},
    "extra_thrust": {"range": 10.0, "tolerance": 1.0, "extra_thrust": True},
    "sphere": {"range": 10.0, "tolerance": 1.0, "variant": "sphere", "seed": 3},
    "sphere_extra_thrust": {"range": 10.0, "tolerance": 1.0, "variant": "sphere",
                            "extra_thrust": True, "extra_thrust_level": 0.9, "wander": 0.2},
    "target_id": {"range": 12.0, "tolerance": 0.5, "target": 0, "smoothing": 0.6},
}


@pytest.mark.parametrize("variant", list(SUPPORTER_VARIANTS))
def test_rust_and_python_supporters_act_alike(variant):
    params = SUPPORTER_VARIANTS[variant]
    senses = sense_stream(4, emitters=3 if variant == "target_id" else 1)
    join = reply(4, "supporter", params)
    py = python_acts(Supporter, join, senses)
    rs = _unpack_all(_run_replay("supporter", join, senses))
    assert worst(py, rs) <= 1e-12
    states = {tuple(a["thrust"]) != (0.0, 0.0, 0.0) for a in py}
    assert states == {True, False}  # both moving and holding ticks were compared


@pytest.mark.parametrize(("cls", "name", "kind"), [
    (Explorer, "explorer", "explorer"), (Tender, "tender", "auv"), (Beacon, "beacon", "node")])
def test_rust_and_python_explorer_tender_beacon_act_alike(cls, name, kind):
    senses = sense_stream(2, emitters=3)
    join = reply(2, kind, {})
    assert worst(python_acts(cls, join, senses),
                 _unpack_all(_run_replay(name, join, senses))) <= 1e-12


def _run_replay(name: str, join: dict, senses: list[dict]) -> bytes:
    data = b"".join(msgpack.packb(m, use_bin_type=True) for m in [join, *senses])
    done = subprocess.run([str(rust_binary("shoal-replay")), name], input=data,
                          capture_output=True, timeout=60)
    assert done.returncode == 0, done.stderr.decode()
    return done.stdout


def _default_copy(tmp_path: Path, language: str) -> Path:
    """The default scenario with every agent in ``language``, and a lockstep timeout of 10 s
    instead of 1 s: the two runs go side by side on a possibly loaded machine, and one agent
    starved past the timeout would lose its act and move its body off the other run's."""
    text = (REPO / "scenarios" / "explorer_supporters.toml").read_text()
    assert "lockstep_timeout = 1.0" in text
    text = text.replace("lockstep_timeout = 1.0", "lockstep_timeout = 10.0")
    if language == "rust":
        for cls in ("explorer:Explorer", "supporter:Supporter"):
            text = text.replace(f'behaviour = "shoal.agents.{cls}"', 'language = "rust"')
        assert text.count('language = "rust"') == 2
    path = tmp_path / f"{language}_copy.toml"
    path.write_text(text)
    return path


def _start(tmp_path: Path, scenario: str, name: str, ticks: int) -> LauncherProcess:
    (tmp_path / f"state-{name}").mkdir()
    return LauncherProcess([scenario, "--ticks", str(ticks), "--seed", "3", "--no-router",
                            "--run-dir", str(tmp_path / name)], tmp_path / f"state-{name}")


def _trajectories(run: LauncherProcess, run_dir: Path) -> dict:
    from shoal.analyzer.runlog import load_run

    code = run.wait(300)
    assert code == 0, "\n".join(run.lines) + run.stderr
    state, _ = load_run(run_dir)
    table = state.to_pydict()
    return {(t, i): (x, y, z) for t, i, x, y, z in zip(
        table["tick"], table["id"], table["x"], table["y"], table["z"], strict=True)}


def test_all_rust_and_all_python_default_runs_give_the_same_trajectories(tmp_path):
    rust_binary()
    ticks = 1000
    # side by side (their own processes, launcher-picked ports and folders): lockstep keeps
    # the trajectories independent of the timing
    runs = {name: _start(tmp_path, str(_default_copy(tmp_path, language)), name, ticks)
            for name, language in (("py", "python"), ("rs", "rust"))}
    try:
        py, rs = (_trajectories(run, tmp_path / name) for name, run in runs.items())
    finally:
        for run in runs.values():
            if run.proc.poll() is None:  # the other one failed
                run.proc.kill()
                run.proc.wait()
    common = sorted(set(py) & set(rs))
    assert len({t for t, _ in common}) >= 0.9 * ticks  # the run logs hold nearly every tick
    assert max(t for t, _ in common) >= ticks - 2
    gap = max(math.dist(py[k], rs[k]) for k in common)
    assert gap <= 1e-6, gap
