"""The clock of a sub-model that moves on its own period, slower than the world's step.

The droplets, the surface slick and the dissolved field each move every ``motion_dt`` (or
``mesh_dt``) seconds while the world steps every ``dt``: each keeps a ``lag``, the seconds since
it last moved, and moves over the whole lag once it reaches the period. One function decides
that for all three, so they agree on the tolerance (a period that is a whole number of steps
must be due on its last step despite rounding) and on the start of the span they move over.
"""

from __future__ import annotations

from dataclasses import dataclass

#: A period reached within this relative margin counts as reached (float sums of ``dt``).
DUE_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class SubStep:
    """Where a sub-model's clock stands after one world step."""

    lag: float  #: seconds since the sub-model last moved, this step included
    due: bool  #: it moves this step, over ``lag`` seconds
    start: float  #: the world time it last moved at: the start of the span it moves over
    time: float  #: the world time after this step

    @property
    def next_lag(self) -> float:
        """The lag to keep in the state: zero once it moved, else the lag so far."""
        return 0.0 if self.due else self.lag


def substep(time: float, lag: float, dt: float, period: float) -> SubStep:
    """The clock after a world step of ``dt`` s from ``time``, ``lag`` s since the last move."""
    lag = lag + dt
    return SubStep(lag, lag >= period * (1.0 - DUE_TOLERANCE), time + dt - lag, time + dt)
