"""The distribution installs one ``shoal`` namespace, subpackages and data included.

With only top-level packages listed, wheels silently drop ``world/physics`` and
``world/terrain``; these tests build a real wheel and read its file list.
"""

from __future__ import annotations

import importlib.resources
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the tracked files (setuptools writes build/ and egg-info into its source)."""
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    copy = tmp_path_factory.mktemp("source")
    for name in tracked:
        if (ROOT / name).is_symlink():  # src/shoal and the package links (see setup.py)
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            os.symlink(os.readlink(ROOT / name), copy / name)
        elif (ROOT / name).is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, copy / name)
    return copy


@pytest.fixture(scope="module")
def wheel_names(source: Path, tmp_path_factory: pytest.TempPathFactory) -> set[str]:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
         "-w", str(out), str(source)],
        check=True, capture_output=True, text=True,
    )
    (wheel,) = out.glob("shoal-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        return set(archive.namelist())


def test_wheel_keeps_every_subpackage(wheel_names: set[str]) -> None:
    for module in (
        "shoal/__init__.py",
        "shoal/world/step.py",
        "shoal/world/physics/collision.py",
        "shoal/world/terrain/__init__.py",
        "shoal/world/sensors/__init__.py",
        "shoal/router/__init__.py",
        "shoal/agents/__init__.py",
        "shoal/analyzer/__init__.py",
        "shoal/scenarios/__init__.py",
        "shoal/protocol/__init__.py",
    ):
        assert module in wheel_names, f"{module} missing from the wheel"


def test_wheel_ships_scenarios_and_vectors(wheel_names: set[str]) -> None:
    assert "shoal/scenarios/explorer_supporters.toml" in wheel_names
    assert any(n.startswith("shoal/protocol/vectors/") and n.endswith(".json") for n in wheel_names)


def test_wheel_installs_no_bare_top_level_modules(wheel_names: set[str]) -> None:
    tops = {name.split("/", 1)[0] for name in wheel_names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"shoal"}


def test_default_scenario_is_a_package_resource() -> None:
    resource = importlib.resources.files("shoal.scenarios") / "explorer_supporters.toml"
    assert resource.is_file()
    assert "[simulation]" in resource.read_text()


def test_an_editable_install_is_a_plain_path_entry_with_no_warning(source: Path,
                                                                  tmp_path: Path) -> None:
    """The build backend's editable wheel: one ``.pth`` line naming ``src/``, and no warning.

    Any warning setuptools emits here is what ``pip install -e`` would print under ``--quiet``
    (issue 10 counted ~90 lines); ``-W error`` turns each into a failure.
    """
    code = ("import os, sys\nos.chdir(sys.argv[1])\nfrom setuptools import build_meta\n"
            "print(build_meta.build_editable(sys.argv[2]))\n")
    out = subprocess.run([sys.executable, "-W", "error", "-c", code, str(source), str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    wheel = tmp_path / out.stdout.strip().splitlines()[-1]
    with zipfile.ZipFile(wheel) as archive:
        pth = [n for n in archive.namelist() if n.endswith(".pth")]
        assert [archive.read(n).decode().strip() for n in pth] == [str(source / "src")]
