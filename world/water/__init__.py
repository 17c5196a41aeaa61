"""The water column and its currents.

:mod:`.model` is the scenario's ``[water]`` table as a :class:`WaterModel`: temperature and
salinity profiles, TEOS-10 density and sound speed tabulated by depth, viscosity, wind and the
current; :mod:`.currents` is that current (:class:`CurrentField`: uniform, sheared, tidal,
gridded). The names below are the package's interface.
"""

from shoal.world.water.currents import CurrentField
from shoal.world.water.model import Profile, WaterModel, layer_shape

__all__ = ["CurrentField", "Profile", "WaterModel", "layer_shape"]
