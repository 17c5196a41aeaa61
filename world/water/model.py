"""The water column: temperature and salinity profiles, TEOS-10 properties, current and wind.

Profiles are functions of depth d = −z (metres, z up, sea level z = 0):

- **temperature**: a surface mixed layer at ``temperature_surface`` down to
  ``mixed_layer_depth`` h_m, a thermocline of thickness h_t, then ``temperature_deep``. With
  ``profile = "linear"`` the thermocline is a straight line from h_m to h_m + h_t; with
  ``profile = "tanh"`` (the default) it is the smooth
  ``T(d) = T_s + (T_d − T_s) · ½ (1 + tanh(4 (d − h_m − h_t/2) / h_t))``, whose 2 %–98 % change
  lies within [h_m, h_m + h_t].
- **salinity** (Practical Salinity, PSU): the same shape between ``salinity_surface`` and
  ``salinity_deep`` over a halocline (``halocline_depth``/``halocline_thickness``, defaulting
  to the thermocline's).
- Either profile may instead be given as a measured cast, ``temperature_profile`` /
  ``salinity_profile = [[depth, value], ...]``, interpolated linearly and held beyond its ends.

Every seawater property comes from TEOS-10 through ``gsw``: sea pressure ``p_from_z`` (dbar,
excluding the atmosphere), Absolute Salinity ``SA_from_SP``, Conservative Temperature
``CT_from_t``, in-situ density ``rho``, conductivity ``C_from_SP`` (mS/cm) and
``sound_speed``. Physics asks for density and current every step for every agent, so the
column is tabulated once at construction every ``table_step`` metres down to ``max_depth`` and
looked up by linear interpolation; deeper points are computed with ``gsw`` directly, points above
the sea surface get the surface values. ``sound_speed`` may be fixed instead (e.g. 1500 m/s).

The current is a :class:`~shoal.world.water.currents.CurrentField`; ``wind`` (m/s, 10 m above the
surface) drives the slick's drift. ``viscosity`` (dynamic, Pa·s) is a constant: TEOS-10 has no
viscosity function.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gsw
import numba
import numpy as np

from shoal.errors import ScenarioError
from shoal.world import tables as cfg
from shoal.world.water.currents import CurrentField

WATER_KEYS = (
    "temperature_surface", "temperature_deep", "mixed_layer_depth", "thermocline_thickness",
    "profile", "salinity_surface", "salinity_deep", "halocline_depth", "halocline_thickness",
    "temperature_profile", "salinity_profile", "latitude", "longitude", "sound_speed",
    "viscosity", "wind", "max_depth", "table_step", "current",
)
PROPERTIES = ("temperature", "salinity", "pressure", "density", "conductivity", "sound_speed")


def layer_shape(depth: np.ndarray, top: float, thickness: float, profile: str) -> np.ndarray:
    """From 0 above ``top`` to 1 below ``top + thickness``: the thermo/halocline's shape."""
    if thickness <= 0.0:
        return (depth > top).astype(np.float64)
    if profile == "linear":
        return np.clip((depth - top) / thickness, 0.0, 1.0)
    return 0.5 * (1.0 + np.tanh(4.0 * (depth - top - 0.5 * thickness) / thickness))


@dataclass(frozen=True)
class Profile:
    """One property against depth: a layered (surface, deep, top, thickness) or a cast."""

    surface: float
    deep: float
    top: float
    thickness: float
    shape: str = "tanh"
    cast: np.ndarray | None = None  # (n, 2) [depth, value], depths ascending

    def at_depth(self, depth: np.ndarray) -> np.ndarray:
        if self.cast is not None:
            return np.interp(depth, self.cast[:, 0], self.cast[:, 1])
        s = layer_shape(depth, self.top, self.thickness, self.shape)
        return self.surface + (self.deep - self.surface) * s


def _accessor(name: str, what: str) -> Callable[[WaterModel, Any], np.ndarray]:
    """A ``WaterModel`` method that looks property ``name`` up at heights ``z (K,)``.

    The six accessors differ only in the column they read, so they are made here from their
    name and meaning rather than written out six times.
    """

    def at(self: WaterModel, z: Any) -> np.ndarray:
        return self._lookup(name, z)

    at.__doc__ = f"{what} at heights ``z (K,)`` metres."
    return at


@dataclass(frozen=True)
class WaterModel:
    """Water column properties against z, the current field and the wind. Frozen.

    All ``*_at(z)`` methods take z ``(K,)`` metres (negative below sea level) and return
    ``(K,)`` arrays; ``current_at(pos (K, 3), t)`` returns ``(K, 3)`` m/s.
    """

    temperature: Profile = Profile(18.0, 10.0, 20.0, 30.0)
    salinity: Profile = Profile(35.0, 35.0, 20.0, 30.0)
    latitude: float = 0.0
    longitude: float = 0.0
    fixed_sound_speed: float | None = None
    viscosity: float = 1.08e-3
    wind: np.ndarray = field(default_factory=lambda: np.zeros(2))
    current: CurrentField = field(default_factory=CurrentField.none)
    max_depth: float = 500.0
    table_step: float = 0.1
    _table: dict[str, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = max(int(np.ceil(self.max_depth / self.table_step)) + 1, 2)
        depths = np.arange(n) * self.table_step
        table = self.column(depths)
        table["depth"] = depths
        for values in table.values():
            values.setflags(write=False)
        object.__setattr__(self, "_table", table)

    def column(self, depth: np.ndarray) -> dict[str, np.ndarray]:
        """Every property computed directly with ``gsw`` at depths ``(K,)`` metres (>= 0)."""
        depth = np.asarray(depth, dtype=np.float64)
        t = self.temperature.at_depth(depth)
        sp = self.salinity.at_depth(depth)
        p = gsw.p_from_z(-depth, self.latitude)
        sa = gsw.SA_from_SP(sp, p, self.longitude, self.latitude)
        ct = gsw.CT_from_t(sa, t, p)
        if self.fixed_sound_speed is None:
            c = gsw.sound_speed(sa, ct, p)
        else:
            c = np.full(depth.shape, self.fixed_sound_speed)
        return {
            "temperature": t,
            "salinity": sp,
            "pressure": np.asarray(p, dtype=np.float64),
            "density": np.asarray(gsw.rho(sa, ct, p), dtype=np.float64),
            "conductivity": np.asarray(gsw.C_from_SP(sp, t, p), dtype=np.float64),
            "sound_speed": np.asarray(c, dtype=np.float64),
        }

    def _lookup(self, name: str, z: Any) -> np.ndarray:
        """Linear interpolation in the uniform depth table (an index, not a search).

        One compiled pass (:func:`_interpolate`; the tests compare it with the numpy version of
        the same arithmetic, ``tests/reference/water.py``): physics and three sensors look up
        every tick, and for a few agents eight small numpy calls cost several times one pass.
        """
        z = np.ascontiguousarray(z, dtype=np.float64)  # one compiled signature
        values = self._table[name]
        out = np.empty(z.shape)
        if _interpolate(values, 1.0 / self.table_step, z.reshape(-1), out.reshape(-1)):
            depth = np.maximum(-z, 0.0)
            deep = depth > self._table["depth"][-1]
            out[deep] = self.column(depth[deep])[name]
        return out

    density_at = _accessor("density", "In-situ density (kg/m³)")
    pressure_dbar_at = _accessor("pressure", "Sea pressure (dbar, absolute minus 10.1325 dbar; 0 "
                                             "at the surface)")
    temperature_at = _accessor("temperature", "In-situ temperature (°C, ITS-90)")
    salinity_at = _accessor("salinity", "Practical Salinity (PSU)")
    conductivity_at = _accessor("conductivity", "Electrical conductivity (mS/cm)")
    sound_speed_at = _accessor("sound_speed", "Speed of sound (m/s; ``fixed_sound_speed`` if "
                                              "configured)")

    def current_at(self, pos: Any, t: float) -> np.ndarray:
        """Water velocity ``(K, 3)`` m/s at ``pos (K, 3)`` and simulated time ``t`` s."""
        return self.current.velocity_at(pos, t)

    def surface_current_at(self, xy: Any, t: float) -> np.ndarray:
        """Horizontal water velocity ``(K, 2)`` at the sea surface (z = 0) above ``xy (K, 2)``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        pos = np.zeros((xy.shape[0], 3))
        pos[:, :2] = xy
        return self.current.velocity_at(pos, t)[:, :2]

    @classmethod
    def from_config(
        cls,
        table: Mapping[str, Any] | None,
        *,
        where: str,
        deepest: float | None = None,
        rng: np.random.Generator | None = None,
    ) -> WaterModel:
        """Parse the scenario's ``[water]`` table (``None`` or ``{}`` gives the defaults).

        ``deepest`` (metres, positive) is the terrain's deepest point: the property table then
        reaches 10 m below it unless ``max_depth`` is given. ``rng`` is used only by a generated
        current grid.
        """
        table = {} if table is None else table
        cfg.check_keys(table, WATER_KEYS, where=where)
        shape = cfg.choice(table, "profile", "tanh", ("tanh", "linear"), where=where)
        h_m = cfg.number(table, "mixed_layer_depth", 20.0, where=where, minimum=0.0)
        h_t = cfg.number(table, "thermocline_thickness", 30.0, where=where, minimum=0.0)
        temperature = Profile(
            surface=cfg.number(table, "temperature_surface", 18.0, where=where, minimum=-2.5),
            deep=cfg.number(table, "temperature_deep", 10.0, where=where, minimum=-2.5),
            top=h_m, thickness=h_t, shape=shape,
            cast=_cast(table, "temperature_profile", where=where, lowest=-2.5),
        )
        salinity = Profile(
            surface=cfg.number(table, "salinity_surface", 35.0, where=where, minimum=0.0),
            deep=cfg.number(table, "salinity_deep", 35.0, where=where, minimum=0.0),
            top=cfg.number(table, "halocline_depth", h_m, where=where, minimum=0.0),
            thickness=cfg.number(table, "halocline_thickness", h_t, where=where, minimum=0.0),
            shape=shape,
            cast=_cast(table, "salinity_profile", where=where, lowest=0.0),
        )
        default_depth = 500.0 if deepest is None else max(float(deepest), 0.0) + 10.0
        fixed_c = None
        if "sound_speed" in table:
            fixed_c = cfg.number(table, "sound_speed", 1500.0, where=where, positive=True)
        return cls(
            temperature=temperature,
            salinity=salinity,
            latitude=cfg.number(table, "latitude", 0.0, where=where, minimum=-90, maximum=90),
            longitude=cfg.number(table, "longitude", 0.0, where=where, minimum=-360, maximum=360),
            fixed_sound_speed=fixed_c,
            viscosity=cfg.number(table, "viscosity", 1.08e-3, where=where, positive=True),
            wind=cfg.vector(table, "wind", (0.0, 0.0), 2, where=where),
            current=CurrentField.from_config(
                cfg.subtable(table, "current", where=where), where=f"{where}.current", rng=rng
            ),
            max_depth=cfg.number(table, "max_depth", default_depth, where=where, positive=True),
            table_step=cfg.number(table, "table_step", 0.1, where=where, positive=True),
        )


def _cast(table: Mapping[str, Any], key: str, *, where: str, lowest: float) -> np.ndarray | None:
    if key not in table:
        return None
    cast = cfg.array(table[key], (None, 2), where=f"{where}.{key}")
    if cast.shape[0] == 0 or np.any(np.diff(cast[:, 0]) <= 0.0) or cast[0, 0] < 0.0:
        raise ScenarioError(
            f"{where}.{key}", "expected [[depth, value], ...] with depths >= 0, strictly ascending"
        )
    if np.any(cast[:, 1] < lowest):
        raise ScenarioError(f"{where}.{key}", f"expected values >= {lowest}")
    return cast


@numba.njit(cache=True, nogil=True)
def _interpolate(values, inv_step, z, out):
    """``out[k]``: ``values`` (tabulated every ``1 / inv_step`` m) at depth ``max(-z[k], 0)``.

    The arithmetic of the numpy reference (``tests/reference/water.py``) point by point.
    Returns True when some point lies below the table's last depth: the caller computes those
    directly.
    """
    last = values.shape[0] - 2
    deepest = (values.shape[0] - 1) / inv_step
    beyond = False
    for k in range(z.shape[0]):
        depth = -z[k]
        if depth < 0.0:
            depth = 0.0
        if not depth <= deepest * (1.0 - 1e-12):  # conservative: the caller re-checks
            beyond = True
        f = depth * inv_step
        i = int(f) if f < last else last
        low = values[i]
        out[k] = low + (values[i + 1] - low) * (f - i)
    return beyond
