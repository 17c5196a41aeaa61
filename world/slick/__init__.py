"""The surface oil slick: a weight–spring mesh of oil patches fed by the surfacing droplets.

:mod:`.model` is the scenario's ``[slick]`` table (:class:`SlickModel`) and the mesh's physics
(:func:`step_slick`: join, spreading, springs, drift, evaporation) with the thickness and
summary queries; :mod:`.mesh` is the mesh's state (:class:`SlickState`) and its bookkeeping
(nodes, springs, joining oil, lens thickness). The names below are the package's interface.
"""

from shoal.world.slick.mesh import SlickState, initial_slick
from shoal.world.slick.model import (
    SlickModel,
    drift_velocity,
    fay_rate,
    slick_centroid,
    slick_spread,
    slick_thickness_at,
    slick_volume,
    step_slick,
)

__all__ = ["SlickModel", "SlickState", "drift_velocity", "fay_rate", "initial_slick",
           "slick_centroid", "slick_spread", "slick_thickness_at", "slick_volume", "step_slick"]
