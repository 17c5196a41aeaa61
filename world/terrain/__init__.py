"""The seabed: a heightfield of equidistant vertices, its loaders, mesh and line of sight.

Three ways in, as in DISCOVERY: a user height map (:func:`load_heightmap`), a smoothed height
map expanded by diamond–square (:func:`smoothed_heightmap`) and random terrain from four
corners (:func:`random_terrain`); also a ``.npy`` array (:func:`load_npy`) and a flat seabed
(:func:`flat`). :func:`terrain_from_config` reads a scenario's ``[terrain]`` table.
:func:`line_of_sight`, :func:`segment_terrain_hit` and :func:`ray_terrain_distance` test many
segments against the bilinear heightfield at once, by the kernels of the project's one
geometry library, :mod:`~shoal.world.terrain.geometry`. See ``docs/terrain.md``.
"""

from shoal.world.terrain.config import terrain_from_config
from shoal.world.terrain.diamond_square import (
    diamond_square,
    is_two_power_plus_one,
    random_terrain,
    smoothed_heightmap,
)
from shoal.world.terrain.heightfield import Terrain
from shoal.world.terrain.heightmap import (
    DEFAULT_OFFSET,
    DEFAULT_SCALE,
    flat,
    load_heightmap,
    load_npy,
    read_gray,
    resample,
)
from shoal.world.terrain.los import line_of_sight, ray_terrain_distance, segment_terrain_hit

__all__ = [
    "DEFAULT_OFFSET",
    "DEFAULT_SCALE",
    "Terrain",
    "diamond_square",
    "flat",
    "is_two_power_plus_one",
    "line_of_sight",
    "load_heightmap",
    "load_npy",
    "random_terrain",
    "ray_terrain_distance",
    "read_gray",
    "resample",
    "segment_terrain_hit",
    "smoothed_heightmap",
    "terrain_from_config",
]
