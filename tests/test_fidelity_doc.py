"""docs/fidelity.md stays true: every test it names exists, every page it links to exists.

The page is where a reviewer starts, so a renamed or deleted test must not leave a row citing
a check that no longer runs.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "fidelity.md"
TEST_REF = re.compile(r"`(tests/[\w/]+\.py)?::(test_\w+)`")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def named_tests() -> list[tuple[int, str, str]]:
    """(line, file, function) for each `tests/x.py::f` and each `::g` after it on the line."""
    found = []
    for number, line in enumerate(PAGE.read_text().splitlines(), start=1):
        current = None
        for match in TEST_REF.finditer(line):
            current = match.group(1) or current
            assert current, f"docs/fidelity.md:{number}: `::{match.group(2)}` names no file"
            found.append((number, current, match.group(2)))
    return found


def functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}


def test_the_page_names_tests() -> None:
    assert len(named_tests()) > 50


@pytest.mark.parametrize(("line", "file", "name"), named_tests())
def test_every_named_test_exists(line: int, file: str, name: str) -> None:
    path = ROOT / file
    assert path.is_file(), f"docs/fidelity.md:{line}: {file} does not exist"
    assert name in functions(path), f"docs/fidelity.md:{line}: {file} has no {name}"


def test_every_linked_page_exists() -> None:
    for target in LINK.findall(PAGE.read_text()):
        if "://" not in target:
            assert (PAGE.parent / target).exists(), f"docs/fidelity.md links to missing {target}"
