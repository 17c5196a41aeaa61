"""Modules and functions of the library fit on a few screens (issue 13), read with ``ast``.

A module holds one purpose in at most :data:`MAX_MODULE_LINES` lines; a function fits on a
screen, at most :data:`MAX_FUNCTION_LINES` lines from its ``def`` to its last line (a nested
function counts inside its parent and on its own). The library is every module of the installed
namespace (``src/shoal``, the folders it links), as :mod:`test_import_graph` walks it.

:data:`KNOWN` lists what is still too long, each a strict expected failure: shortening one
makes its test pass, and the strict mark then asks for its line to go.
"""

from __future__ import annotations

import ast

import pytest
from test_import_graph import modules

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60

KNOWN: list[tuple[str, str | None]] = [
    # (module, function; None: the module itself) still too long: none
]


def too_long() -> list[tuple[str, str | None, int]]:
    """Every module and function over its limit, with its length in lines."""
    found = []
    for module, path in sorted(modules().items()):
        text = path.read_text()
        lines = len(text.splitlines())
        if lines > MAX_MODULE_LINES:
            found.append((module, None, lines))
        for node in ast.walk(ast.parse(text, str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    found.append((module, node.name, length))
    return found


def test_the_walk_sees_the_library():
    mods = modules()
    assert "shoal.world.step" in mods and "shoal.agents.runner" in mods


def test_nothing_too_long_beyond_the_known():
    new = [(m, f, n) for m, f, n in too_long() if (m, f) not in KNOWN]
    assert new == [], (f"over {MAX_MODULE_LINES} lines a module or {MAX_FUNCTION_LINES} a "
                       f"function (module, function, lines): {new}")


@pytest.mark.parametrize("known", [pytest.param(k, marks=pytest.mark.xfail(
    strict=True, reason="too long, known to issue 13, not shortened yet")) for k in KNOWN],
    ids=[f"{m.removeprefix('shoal.')}:{f or '<module>'}" for m, f in KNOWN])
def test_known_long_one_is_shortened(known):
    assert known not in [(m, f) for m, f, _ in too_long()]
