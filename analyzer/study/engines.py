"""Running one study run: on the bus (a real ``shoal run``) or in-process; the same result.

:func:`execute` takes a :class:`Task` (picklable: a pool or a Dask worker runs it), runs it in
its run folder and returns the run's result (status, wall time, summaries) with its tidy per-tick
table as Arrow IPC bytes; the caller stores both (:mod:`.store`). A run that fails (a non-zero
exit, a behaviour that raises, no metrics logged) is a result with ``status = "failed"``, its
error and the tail of its stderr; :func:`execute` itself never raises.

- ``bus``: ``python -m shoal.cli run input.toml --quiet --run-dir <run folder> --sim <unique>``
  (its world binds a loopback port the kernel chooses): world, router, analyzer and every agent
  as their own processes, in lockstep, exactly as a user runs the scenario.
- ``inprocess``: :class:`~shoal.analyzer.study.inprocess.InProcessRun` in the calling process
  (a pool worker keeps its imports and compiled kernels warm from one run to the next).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time as wallclock
import tomllib
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shoal.analyzer.study import results
from shoal.signals import die_with_parent

TAIL_LINES = 20
STARTUP_MARGIN = 120.0  # wall seconds a bus run may take beyond its simulated duration


@dataclass(frozen=True)
class Task:
    """One run to execute: its scenario (TOML bytes), where errors name it, where it goes."""

    key: str
    engine: str
    toml: bytes
    label: str
    run_dir: str | None  # None: a temporary folder, removed after (remote workers)
    initial: float
    sim: str
    timeout: float | None = None


def execute(task: Task) -> dict[str, Any]:
    """Run ``task``; ``{"result": {...}, "ticks": bytes | None}`` (never raises)."""
    if task.run_dir is None:
        with tempfile.TemporaryDirectory(prefix="shoal-run-") as tmp:
            return _execute(task, Path(tmp))
    return _execute(task, Path(task.run_dir))


def _execute(task: Task, folder: Path) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "input.toml").write_bytes(task.toml)
    started = wallclock.perf_counter()
    result: dict[str, Any] = {"key": task.key, "engine": task.engine, "status": "ok",
                              "error": None, "stderr_tail": None, "host": os.uname().nodename}
    ticks = None
    try:
        if task.engine == "inprocess":
            result["setup_s"] = round(_inprocess(task, folder), 4)
        else:
            _bus(task, folder)
        from shoal.analyzer.runlog import load_run

        _, metrics = load_run(folder)
        if metrics.num_rows == 0:
            raise RunFailed("the run logged no metrics", _tail(folder / "run.err"))
        result["ticks"] = int(metrics.column("tick").to_numpy()[-1])
        result["summary"] = results.summarise(metrics, task.initial)
        ticks = results.to_ipc(results.tidy(metrics))
    except RunFailed as exc:
        result.update(status="failed", error=exc.args[0], stderr_tail=exc.tail)
    except Exception as exc:  # noqa: BLE001 - a failed run is a result, the study goes on
        tail = traceback.format_exc().strip().splitlines()[-TAIL_LINES:]
        result.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:2000],
                      stderr_tail="\n".join(tail))
    result["wall_s"] = round(wallclock.perf_counter() - started, 3)
    return {"result": result, "ticks": ticks}


class RunFailed(Exception):
    """A run ended without a usable run log; ``tail`` is the last lines of its stderr."""

    def __init__(self, message: str, tail: str | None) -> None:
        super().__init__(message)
        self.tail = tail


def _tail(path: Path) -> str | None:
    try:
        lines = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return None
    return "\n".join(lines[-TAIL_LINES:]) or None


def _scenario(task: Task, folder: Path) -> Any:
    from shoal.scenarios import parse_document

    doc = tomllib.loads(task.toml.decode())
    return parse_document(doc, task.label, path=folder / "input.toml", default_name="study")


def _inprocess(task: Task, folder: Path) -> float:
    """Run in this process; the wall seconds before the first tick (imports, build, binding)."""
    started = wallclock.perf_counter()
    from shoal.analyzer.study.inprocess import InProcessRun

    scenario = _scenario(task, folder)
    run = InProcessRun(scenario, folder, sim=task.sim)
    setup = wallclock.perf_counter() - started
    run.run()
    return setup


def _bus(task: Task, folder: Path) -> None:
    scenario = _scenario(task, folder)
    # no --listen: the run's world binds a port of the kernel's choosing (port 0), so parallel
    # runs never race for one (a port probed here could be taken before the world binds it)
    argv = [sys.executable, "-m", "shoal.cli", "run", str(folder / "input.toml"), "--quiet",
            "--run-dir", str(folder), "--sim", task.sim]
    timeout = task.timeout
    if timeout is None:
        simulated = scenario.simulation.total_ticks(scenario.clock.cycle) * scenario.clock.cycle
        timeout = STARTUP_MARGIN + 10.0 * simulated
    with open(folder / "run.out", "wb") as out, open(folder / "run.err", "wb") as err:
        proc = subprocess.Popen(argv, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                preexec_fn=die_with_parent)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise RunFailed(f"shoal run took longer than {timeout:g} s; stopped",
                            _tail(folder / "run.err")) from None
    if code != 0:
        raise RunFailed(f"shoal run exited with status {code}", _tail(folder / "run.err"))
    _check_joined(folder, scenario.num_agents)


def _check_joined(folder: Path, agents: int) -> None:
    """A bus run whose world started before every agent joined is not the scenario's run."""
    from shoal.analyzer.runlog import load_run

    state, _ = load_run(folder)
    first = state.filter(state.column("tick").to_numpy() == 0) if state.num_rows else state
    alive = sum(first.column("alive").to_pylist()) if first.num_rows else 0
    if alive < agents:
        raise RunFailed(f"only {alive} of {agents} agents had joined when the world started "
                        "(its [clock] join_timeout passed); on a loaded machine raise it, e.g. "
                        "--set clock.join_timeout=60", _tail(folder / "run.err"))
