"""Map the repository's folders into one import namespace, ``shoal``.

The folders follow the design card (``world/``, ``router/``, ``agents/python/``, ...) while the
installed packages are ``shoal.world``, ``shoal.router``, ``shoal.agents``, ... so that nothing
installs a bare ``world`` or ``router`` module. Subpackages are found per folder: listing only the
top-level packages would make wheels silently drop ``world/physics`` and ``world/terrain``.
"""

from setuptools import find_packages, setup

FOLDERS = {
    "shoal": "shoal",
    "shoal.world": "world",
    "shoal.router": "router",
    "shoal.agents": "agents/python",
    "shoal.analyzer": "analyzer",
    "shoal.scenarios": "scenarios",
    "shoal.protocol": "protocol",
}


def _packages_and_dirs() -> tuple[list[str], dict[str, str]]:
    packages: list[str] = []
    package_dir: dict[str, str] = {}
    for name, folder in FOLDERS.items():
        packages.append(name)
        package_dir[name] = folder
        for sub in find_packages(where=folder):
            full = f"{name}.{sub}"
            packages.append(full)
            package_dir[full] = f"{folder}/{sub.replace('.', '/')}"
    return packages, package_dir


PACKAGES, PACKAGE_DIR = _packages_and_dirs()

setup(
    packages=PACKAGES,
    package_dir=PACKAGE_DIR,
    package_data={
        "shoal.scenarios": ["*.toml", "*.png", "*.npy", "studies/*.toml"],
        "shoal.protocol": ["*.md", "vectors/*.json"],
    },
    include_package_data=True,
)
