"""The README's worked example runs as written, and its commands exist."""

from __future__ import annotations

import re
from pathlib import Path

from shoal.agents import Reading
from shoal.cli import COMMANDS

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_the_behaviour_example_dives_and_holds() -> None:
    code = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    diver = namespace["Diver"]()
    assert diver.act(Reading(0, 1, 0.0, {"pressure": 5.0})).thrust[2] < 0  # shallow: go down
    assert diver.act(Reading(0, 1, 0.0, {"pressure": 40.0})).thrust[2] > 0  # deep: go up
    assert diver.act(Reading(0, 1, 0.0, {"pressure": None})).thrust[2] == 0


def test_every_shoal_command_in_the_readme_exists() -> None:
    inline = re.findall(r"`shoal ([a-z]+)", README)
    blocks = re.findall(r"^shoal ([a-z]+)", README, re.M)
    used = set(inline) | set(blocks)
    assert used, "the README names no commands"
    assert used <= set(COMMANDS), sorted(used - set(COMMANDS))
