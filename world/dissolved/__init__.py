"""Soluble contaminants: a dissolved concentration field on a 3-D grid over the terrain.

Optional per scenario (``[dissolved]``); absent, the world carries no field and pays nothing.
:mod:`.config` parses the table and builds the grid, :mod:`.transport` holds the advection and
diffusion kernels, :mod:`.field` the state and the step. See docs/water.md.
"""

from shoal.world.dissolved.config import DissolvedModel, DissolvedSource
from shoal.world.dissolved.field import (
    DissolvedState,
    concentration_at,
    initial_dissolved,
    step_dissolved,
    total_mass,
)

__all__ = [
    "DissolvedModel", "DissolvedSource", "DissolvedState", "concentration_at",
    "initial_dissolved", "step_dissolved", "total_mass",
]
