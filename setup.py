"""Install the repository's folders as one import namespace, ``shoal``, from ``src/``.

The folders follow the design card (``world/``, ``router/``, ``agents/python/``, ...) while the
installed packages are ``shoal.world``, ``shoal.router``, ``shoal.agents``, ... so that nothing
installs a bare ``world`` or ``router`` module. The mapping lives in the tree itself, as
symbolic links: ``src/shoal`` links to ``shoal/``, and ``shoal/world``, ``shoal/router``,
``shoal/agents``, ``shoal/analyzer``, ``shoal/scenarios``, ``shoal/protocol`` link to the
folders. So ``src/`` is a plain src layout: an editable install is one ``.pth`` line naming
``src/`` (no import hook, and so no setuptools notice about folders of the working directory
shadowing the package: a regular package on the path always wins over a stray ``shoal/``
folder), and ``python -m shoal.cli`` works from the repository root with no install at all.

``protocol/vectors`` and ``scenarios/studies`` hold only data (no ``__init__.py``); Python can
still import them as namespace packages, so they are found as packages whose files are package
data (setuptools warns about an importable folder left out of ``packages``).

``world/runtime/_native.abi3.so`` is built by ``make rust`` (agents/rust/shoal-native), never
by this file, and not packaged (a wheel of this file is pure Python): the editable install finds
it in the tree; without it the world runs its message loop in Python and says so.
"""

from setuptools import find_namespace_packages, setup

PACKAGES = [name for name in find_namespace_packages(where="src", include=["shoal*"])
            if "__pycache__" not in name]

setup(
    packages=PACKAGES,
    package_dir={"": "src"},
    package_data={
        "shoal.scenarios": ["*.toml", "*.png", "*.npy"],
        "shoal.protocol": ["*.md"],
        "shoal.protocol.vectors": ["*.json"],
        "shoal.scenarios.studies": ["*.toml"],
    },
    include_package_data=True,
)
