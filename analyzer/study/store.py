"""The study folder: what a study is, what finished, each run's folder, all written atomically.

Layout::

    <out>/study.json             the design (scenario, fixed values, axes, repeats, seed)
    <out>/runs/<key>/input.toml  the run's scenario: the study's scenario with its values set
    <out>/runs/<key>/...         the run log (scenario.toml, run.json, state/metrics/events
                                 .arrows), logs/ of a bus run
    <out>/runs/<key>/ticks.arrows  the run's tidy per-tick metrics (see :mod:`.results`)
    <out>/runs/<key>/result.json   written last: status, seed, wall time, error, summaries
    <out>/results.parquet, results.csv, ticks.parquet, *.png   collated after every study

A run has finished when its ``result.json`` exists; every file is written to a temporary name
and renamed (``os.replace``), so a study killed at any moment leaves finished runs complete and
runs in flight without a result (cleared and run again on resume).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from shoal.errors import ScenarioError

RESULT = "result.json"
INPUT = "input.toml"
TICKS = "ticks.arrows"
_SAME = ("scenario", "fixed", "seed")


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def scenario_toml(doc: Mapping[str, Any], base_dir: Path) -> bytes:
    """A scenario document as TOML, its terrain file made absolute (the run reads it elsewhere)."""
    import tomli_w

    doc = dict(doc)
    terrain = doc.get("terrain")
    if isinstance(terrain, Mapping) and isinstance(terrain.get("path"), str):
        path = Path(terrain["path"])
        if not path.is_absolute():
            doc["terrain"] = {**terrain, "path": str((base_dir / path).resolve())}
    return tomli_w.dumps(doc).encode()


class StudyFolder:
    """One study's folder (see the module text)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.runs = self.root / "runs"

    def open(self, design: Mapping[str, Any]) -> None:
        """Create the folder, or check that it holds the same study (the grid may grow)."""
        meta = self.root / "study.json"
        if meta.exists():
            try:
                old = json.loads(meta.read_text())
            except (OSError, ValueError) as exc:
                raise ScenarioError(str(meta), f"unreadable study record: {exc}") from None
            for key in _SAME:
                if old.get(key) != json.loads(json.dumps(design.get(key), default=str)):
                    raise ScenarioError(f"--out {self.root}", f"the folder holds another study "
                                        f"({key}: {old.get(key)!r}, now {design.get(key)!r}); "
                                        "name a new folder with --out")
        self.runs.mkdir(parents=True, exist_ok=True)
        write_atomic(meta, (json.dumps(design, indent=2, default=str) + "\n").encode())

    def run_dir(self, key: str) -> Path:
        return self.runs / key

    def result(self, key: str) -> dict[str, Any] | None:
        """The finished run's result, or None (not run, or in flight when a study was killed)."""
        path = self.run_dir(key) / RESULT
        try:
            return json.loads(path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return None  # cannot happen with atomic writes; treat as unfinished

    def prepare(self, key: str, toml: bytes) -> Path:
        """A clean folder for a run that has not finished, with its ``input.toml``."""
        folder = self.run_dir(key)
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        write_atomic(folder / INPUT, toml)
        return folder

    def record(self, key: str, result: Mapping[str, Any], ticks: bytes | None) -> None:
        """Store a finished run: its tick table, then (last) its result."""
        folder = self.run_dir(key)
        if ticks is not None:
            write_atomic(folder / TICKS, ticks)
        write_atomic(folder / RESULT, (json.dumps(result, indent=1, default=str) + "\n").encode())
