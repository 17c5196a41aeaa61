"""The run-state file a running launcher keeps for one simulation.

``shoal run`` writes ``<run dir>/run.json`` while it runs and removes it when it stops. The run
directory is ``$XDG_RUNTIME_DIR/shoal-<sim>`` when ``XDG_RUNTIME_DIR`` is set, otherwise
``/tmp/shoal-<uid>-<sim>``. The file says which Zenoh endpoint the world listens on (so that
``shoal ctl`` or a hand-started agent finds it with no ``--connect``) and which OS process hosts
each agent (so that ``shoal kill ID`` can signal it)::

    {"sim": "shoal", "launcher": 1234, "endpoint": "tcp/127.0.0.1:7447",
     "world": 1240, "agents": {"0": 1250, "1": 1251, "2": 1251}}

(a process hosting several agents appears once per agent id).

The file is replaced atomically (write to a temporary name, then rename), so a reader never sees
half of it.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def run_dir(sim: str) -> Path:
    """The directory holding ``sim``'s run-state (not created here)."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    if base and os.path.isdir(base):
        return Path(base) / f"shoal-{sim}"
    return Path(tempfile.gettempdir()) / f"shoal-{os.getuid()}-{sim}"


def run_state_path(sim: str) -> Path:
    """The run-state file of ``sim``."""
    return run_dir(sim) / "run.json"


@dataclass
class RunState:
    """What a launcher publishes about its run on this machine."""

    sim: str
    launcher: int
    endpoint: str
    world: int | None = None
    agents: dict[int, int] = field(default_factory=dict)  # agent id -> pid

    def to_json(self) -> dict[str, Any]:
        return {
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
        )


def write_run_state(state: RunState) -> Path:
    """Atomically write ``state`` to its sim's run-state file; returns the path."""
    path = run_state_path(state.sim)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(state.to_json(), indent=1))
    os.replace(tmp, path)
    return path


def pid_alive(pid: int) -> bool:
    """Whether a process with ``pid`` exists (and is not a zombie we could reap)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_run_state(sim: str) -> RunState | None:
    """The run-state of ``sim`` if a live launcher wrote one, else None (stale files ignored)."""
    path = run_state_path(sim)
    try:
        state = RunState.from_json(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not pid_alive(state.launcher):
        return None
    return state


def remove_run_state(sim: str, launcher: int) -> None:
    """Remove ``sim``'s run-state file if it is still the one ``launcher`` wrote."""
    path = run_state_path(sim)
    try:
        data = json.loads(path.read_text())
        if int(data.get("launcher", -1)) == launcher:
            path.unlink()
        path.parent.rmdir()
    except (OSError, ValueError):
        pass
