"""Loading what a scenario names as ``"module:attr"``: a sensor, a channel medium, a metric.

Every extension point names its object the same way, so every one fails the same way: a spec
that is not ``"module:attr"``, or a module that does not import, is a
:class:`~shoal.errors.ScenarioError` naming the scenario key (``where``) and the spec. What the
object must be is the caller's check: each extension point knows its own type.
"""

from __future__ import annotations

import importlib
from typing import Any

from shoal.errors import ScenarioError


def load_attr(spec: object, *, where: str, what: str) -> Any:
    """The attribute ``spec`` (``"module:attr"``) names, or None if the module lacks it.

    ``what`` says what the spec should name (``"a Sensor"``), for the error message.
    """
    if not isinstance(spec, str):
        raise ScenarioError(where, f"expected \"module:attr\" naming {what}, got {spec!r}")
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ScenarioError(where, f"expected \"module:attr\" naming {what}, got {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ScenarioError(where, f"cannot import {module_name!r} for {spec!r}: {exc} (the "
                            "module must be installed or on PYTHONPATH)") from exc
    return getattr(module, attr, None)
