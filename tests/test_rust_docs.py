"""The Rust SDK's docs and constants agree with the code they describe (no build needed)."""

from __future__ import annotations

import re
from pathlib import Path

from shoal import rust
from shoal.scenarios import load

ROOT = Path(__file__).resolve().parents[1]
CRATE = ROOT / "agents" / "rust" / "shoal-agent"


def test_the_readme_diver_is_the_example_that_cargo_builds() -> None:
    readme = (ROOT / "agents" / "rust" / "README.md").read_text()
    blocks = re.findall(r"```rust\n(.*?)```", readme, re.S)
    example = (CRATE / "examples" / "diver.rs").read_text()
    assert example in blocks


def test_the_rust_default_sim_is_the_default_scenarios_name() -> None:
    cli = (CRATE / "src" / "cli.rs").read_text()
    name = re.search(r'pub const DEFAULT_SIM: &str = "([^"]+)";', cli).group(1)
    assert name == load(None).simulation.name


def test_the_rust_behaviour_names_match_the_scenario_loader() -> None:
    agents = (CRATE / "src" / "agents" / "mod.rs").read_text()
    pairs = dict(re.findall(r'\("(\w+)", "(\w+)"\),', agents))
    assert pairs == rust.BEHAVIOURS


def test_scenario_groups_in_rust_name_packaged_behaviours(tmp_path: Path) -> None:
    from shoal.errors import ScenarioError

    text = (ROOT / "scenarios" / "explorer_supporters.toml").read_text()
    rusty = text.replace('behaviour = "shoal.agents.supporter:Supporter"', 'language = "rust"')
    path = tmp_path / "s.toml"
    path.write_text(rusty)
    groups = load(str(path)).agents
    assert [(g.language, g.behaviour) for g in groups] == [
        ("python", "shoal.agents.explorer:Explorer"), ("rust", "supporter")]
    path.write_text(rusty.replace('language = "rust"',
                                  'language = "rust"\nbehaviour = "shoal.agents.x:Y"'))
    try:
        load(str(path))
    except ScenarioError as exc:
        assert "expected a Rust behaviour" in str(exc) and "agents[1].behaviour" in str(exc)
    else:
        raise AssertionError("a Python behaviour path in a Rust group must be refused")
    path.write_text(rusty.replace('language = "rust"', 'language = "cobol"'))
    try:
        load(str(path))
    except ScenarioError as exc:
        assert "agents[1].language" in str(exc)
    else:
        raise AssertionError("an unknown language must be refused")


def test_run_help_says_per_process_hosts_python_and_rust_groups() -> None:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "shoal.cli", "run", "--help"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    text = " ".join(out.split())
    assert "agents of a Python or Rust group per process" in text
    assert "shoal agent --count K" in text and "host --count K" in text
