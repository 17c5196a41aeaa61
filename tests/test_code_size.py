"""Modules and functions of the library fit on a few screens (issue 13), read with ``ast``.

A module holds one purpose in at most :data:`MAX_MODULE_LINES` lines; a function fits on a
screen, at most :data:`MAX_FUNCTION_LINES` lines from its ``def`` to its last line (a nested
function counts inside its parent and on its own). The library is every module of the installed
namespace (``src/shoal``, the folders it links), as :mod:`test_import_graph` walks it.
Nothing is exempt: every module and function that issue 13 found too long has been shortened.
"""

from __future__ import annotations

import ast

from test_import_graph import modules

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60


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


def test_nothing_is_too_long():
    found = too_long()
    assert found == [], (f"over {MAX_MODULE_LINES} lines a module or {MAX_FUNCTION_LINES} a "
                         f"function (module, function, lines): {found}")
