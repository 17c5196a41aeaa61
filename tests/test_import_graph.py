"""No import circles among the project's modules (issue 13), read from the source with ``ast``.

Every ``import`` and ``from ... import`` of a ``shoal`` module counts, wherever it is written:
at the top, inside a function (a lazy import hides a circle from the interpreter, not from a
reader) or under ``if TYPE_CHECKING``. An import of a module's own package (``from shoal.world
import water`` inside ``shoal.world.step``) counts as an edge to the module named, never to the
package's ``__init__``, which Python has already started importing.
There are none: the circles issue 13 found are all broken.
"""

from __future__ import annotations

import ast
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "src" / "shoal"
SKIP_DIRS = {"__pycache__", "target", "vectors", "studies"}


def modules() -> dict[str, Path]:
    """Every module of the installed namespace, by dotted name (``src/shoal`` links the folders)."""
    found = {}
    for folder, dirs, files in os.walk(ROOT, followlinks=True):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS]
        for name in files:
            if name.endswith(".py"):
                path = Path(folder) / name
                parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
                if parts[-1] == "__init__":
                    parts.pop()
                found[".".join(parts)] = path
    return found


def imported(module: str, path: Path) -> set[str]:
    """Dotted names of everything ``module`` imports, anywhere in its file."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = module if path.name == "__init__.py" else module.rpartition(".")[0]
                for _ in range(node.level - 1):
                    package = package.rpartition(".")[0]
                base = f"{package}.{base}" if base else package
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def graph() -> dict[str, set[str]]:
    """Module -> the project's modules it imports (a name resolves to its longest module)."""
    mods = modules()

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges: dict[str, set[str]] = {m: set() for m in mods}
    for module, path in mods.items():
        for name in imported(module, path):
            target = resolve(name) if name.startswith("shoal") else None
            if target and target != module and not module.startswith(target + "."):
                edges[module].add(target)
    return edges


def circles(edges: dict[str, set[str]]) -> list[tuple[str, ...]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(tuple(sorted(component)))
    return found


def test_the_graph_sees_the_packages():
    edges = graph()
    assert "shoal.world.step" in edges and "shoal.router.core" in edges
    assert "shoal.router.media" in edges["shoal.router.config"]


def test_no_import_circle():
    found = circles(graph())
    assert found == [], f"import circles: {found}"
