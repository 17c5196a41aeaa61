"""Insoluble contaminants: oil droplets released from sources, rising to the surface slick.

:mod:`.model` is the scenario's ``[contaminants]`` table (:class:`ContaminantModel`, its
:class:`DropletSource` list); :mod:`.particles` holds the droplets (:class:`ParticleState`),
steps them (:func:`step_particles`: release, motion, seabed, surface) and answers concentration
queries; :mod:`.droplets` is the physics of one droplet (drag law, terminal slip, the exact
velocity update). The names below are the package's interface.
"""

from shoal.world.contaminants.model import ContaminantModel, DropletSource
from shoal.world.contaminants.particles import (
    ParticleState,
    SurfacedOil,
    droplet_concentration_at,
    initial_particles,
    oil_volume_fraction_at,
    step_particles,
)

__all__ = ["ContaminantModel", "DropletSource", "ParticleState", "SurfacedOil",
           "droplet_concentration_at", "initial_particles", "oil_volume_fraction_at",
           "step_particles"]
