"""``shoal run --agents N [--language rust]``: the run's scenario grown to N agents, in its folder.

The grown document (:func:`shoal.scenarios.scale.scale_document`) is written to the run
folder as ``scenario-<N>.toml`` and checked like any scenario file; every component of the run
(world, router, analyzer, agents) then reads that file, so they all see the same scenario, and
the folder keeps what was run (``shoal run <folder>/scenario-<N>.toml`` runs it again).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shoal.analyzer.study.store import scenario_toml, write_atomic
from shoal.scenarios.scale import scale_document


def write_scaled(scenario: Any, agents: int, language: str | None, folder: Path) -> Path:
    """The scaled copy of ``scenario`` (a parsed Scenario) written into ``folder``."""
    doc = scale_document(scenario.raw, agents, language=language)
    path = folder / f"scenario-{agents}.toml"
    write_atomic(path, scenario_toml(doc, Path(scenario.base_dir)))
    return path


def scaled_scenario(scenario: Any, opts: Any, folder: Path) -> Any:
    """The run's scenario grown to ``opts.agents`` (moved to ``opts.language``), checked."""
    from shoal.preflight import check_scenario

    agents = opts.agents if opts.agents is not None else scenario.num_agents
    path = write_scaled(scenario, agents, opts.language, folder)
    return check_scenario(str(path), seed=opts.seed, mode=opts.mode).scenario
