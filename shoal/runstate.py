"""The run-state of a running ``shoal run``: where its world listens, which process hosts whom.

Runs are told apart by a **run id**, the name of the run's own folder (``runs/<sim>-<UTC
time>[-k]/`` by default, ``--run-dir`` or ``--runs`` elsewhere), never by the sim name: two runs
of one scenario at once each have their own folder, port, logs and run-state. The launcher
writes the run-state twice, atomically (a temporary name, then a rename, so a reader never sees
half of it):

- ``<run folder>/run-state.json``, beside the run's logs (``<run folder>/logs/``);
- ``<registry>/<run id>.json``, so that ``shoal kill``, ``shoal ctl`` and a hand-started agent
  find the live runs of this machine from any working directory. The registry is
  ``$XDG_RUNTIME_DIR/shoal-runs`` when ``XDG_RUNTIME_DIR`` is set, else
  ``/tmp/shoal-<uid>-runs``.

::

    {"run_id": "shoal-20260101-120000", "folder": "/home/me/runs/shoal-20260101-120000",
     "sim": "shoal", "launcher": 1234, "endpoint": "tcp/127.0.0.1:40123",
     "world": 1240, "agents": {"0": 1250, "1": 1251, "2": 1251}}

(a process hosting several agents appears once per agent id). Both files go when the launcher
stops; an entry whose launcher is no longer alive is ignored (and removed) by readers.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

STATE_FILE = "run-state.json"


def run_folder_name(sim: str) -> str:
    """``<sim>-<UTC time>``: the base name (and run id) of a new run folder."""
    from datetime import UTC, datetime

    return f"{sim}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}"


def new_run_folder(sim: str, root: str | Path = "runs") -> Path:
    """Create and return a fresh ``<root>/<sim>-<UTC time>[-k]`` folder.

    Created with an exclusive ``mkdir``, so two launchers started in the same second get two
    folders (``-2`` for the second), never one.
    """
    base = Path(root) / run_folder_name(sim)
    Path(root).mkdir(parents=True, exist_ok=True)
    path, k = base, 1
    while True:
        try:
            path.mkdir()
            return path.resolve()
        except FileExistsError:
            k += 1
            path = Path(f"{base}-{k}")


def registry_dir() -> Path:
    """The folder of this machine's live-run entries (not created here)."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    if base and os.path.isdir(base):
        return Path(base) / "shoal-runs"
    return Path(tempfile.gettempdir()) / f"shoal-{os.getuid()}-runs"


@dataclass
class RunState:
    """What a launcher publishes about its run on this machine."""

    sim: str
    launcher: int
    endpoint: str
    world: int | None = None
    agents: dict[int, int] = field(default_factory=dict)  # agent id -> pid
    run_id: str = ""
    folder: str = ""

    def __post_init__(self) -> None:
        if not self.run_id:
            self.run_id = f"{self.sim}-pid{self.launcher}"

    def to_json(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id,
            "folder": self.folder,
            "sim": self.sim,
            "launcher": self.launcher,
            "endpoint": self.endpoint,
            "world": self.world,
            "agents": {str(k): v for k, v in sorted(self.agents.items())},
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunState:
        return cls(
            sim=str(data["sim"]),
            launcher=int(data["launcher"]),
            endpoint=str(data["endpoint"]),
            world=None if data.get("world") is None else int(data["world"]),
            agents={int(k): int(v) for k, v in dict(data.get("agents", {})).items()},
            run_id=str(data.get("run_id", "")),
            folder=str(data.get("folder", "")),
        )


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_run_state(state: RunState) -> Path:
    """Atomically write ``state`` (registry entry, and the run folder's copy); the entry's path."""
    text = json.dumps(state.to_json(), indent=1)
    if state.folder:
        _write_atomic(Path(state.folder) / STATE_FILE, text)
    entry = registry_dir() / f"{state.run_id}.json"
    entry.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    _write_atomic(entry, text)
    return entry


def pid_alive(pid: int) -> bool:
    """Whether a process with ``pid`` exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def live_runs(sim: str | None = None) -> list[RunState]:
    """Every live launcher's run on this machine (of ``sim`` when given), oldest first."""
    states = []
    try:
        entries = sorted(registry_dir().glob("*.json"), key=lambda p: p.stat().st_mtime)
    except OSError:
        return []
    for path in entries:
        try:
            state = RunState.from_json(json.loads(path.read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if not pid_alive(state.launcher):
            path.unlink(missing_ok=True)  # a launcher that died hard left it
            continue
        if sim is None or state.sim == sim:
            states.append(state)
    return states


def read_run_state(sim: str) -> RunState | None:
    """The newest live run of ``sim`` on this machine, or None."""
    runs = live_runs(sim)
    return runs[-1] if runs else None


def pick_run(sim: str | None) -> tuple[RunState | None, str | None]:
    """The run a command means: ``sim``'s newest, else the only live run; (run, why not)."""
    if sim is not None:
        state = read_run_state(sim)
        return state, None if state else f"no running `shoal run` of sim {sim} on this machine"
    runs = live_runs()
    if len(runs) == 1:
        return runs[0], None
    if not runs:
        return None, "no running `shoal run` on this machine"
    names = ", ".join(f"{r.sim} ({r.run_id})" for r in runs)
    return None, f"several runs are live ({names}); pick one with --sim"


def remove_run_state(state: RunState) -> None:
    """Remove ``state``'s registry entry and run-folder copy, if they are still its own."""
    paths = [registry_dir() / f"{state.run_id}.json"]
    if state.folder:
        paths.append(Path(state.folder) / STATE_FILE)
    for path in paths:
        try:
            if int(json.loads(path.read_text()).get("launcher", -1)) == state.launcher:
                path.unlink()
        except (OSError, ValueError):
            pass
