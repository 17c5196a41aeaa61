"""The range rule of an act's ``thrust`` and ``fins`` (SPEC §4.4), written once.

Every component is a fraction in [-1, 1]: of the kind's ``thrust_max`` along a body axis, or of
a fin's full deflection. The Python SDK clips what it sends into it, the world clips what
arrives outside it and says so (``shoal.world.actions``; its fast path for acts that need no
clipping, ``shoal.world.runtime.ingress``, asks the same question) and ``shoal conform`` warns
about an agent that sends values outside it. All of them ask here.
"""

from __future__ import annotations

LOW = -1.0
HIGH = 1.0


def within(*components: float) -> bool:
    """Whether every component is in [-1, 1] (False for a NaN)."""
    for x in components:
        if not LOW <= x <= HIGH:
            return False
    return True


def clip(x: float) -> float:
    """``x`` clipped into [-1, 1] (a NaN stays NaN: what it means is the caller's to say)."""
    return HIGH if x > HIGH else LOW if x < LOW else x
