"""Acting on the oil (DISCOVERY §1, "burning, skimming, and dispersing"): skimmer and dispersant.

A kind carries a **skimmer** when its ``skim_rate`` (m³/s) is positive and a **dispersant**
sprayer when its ``disperse_rate`` is; each tool has a ``radius`` (m), a ``depth`` (m) and a
``power`` (W) too (``[kinds.<name>]`` keys ``skim_*`` / ``disperse_*``,
:class:`shoal.world.kinds.KindSpec`). An agent switches a tool on for one tick with the act
field ``skim`` / ``disperse`` (protocol/SPEC.md §4.4; absent: off). Per step of dt, after the
slick has moved, every agent with a tool on, in id order (so two tools over the same oil never
both take it):

- works only when its centre is within ``depth`` of the surface (``−z ≤ depth``): a skimmer
  is a surface machine, a sprayer works on the film it can reach;
- finds the oil under its footprint, the disc of ``radius`` around it: patch i contributes
  ``a_i = f_i V_i``, f_i the share of the patch's lens volume inside the disc, by quadrature
  over the lens (8 rings of equal volume × 16 sectors; a patch far smaller than the disc is in
  or out whole, one far larger is resolved to 1/128 of its volume);
- takes ``q = min(rate · dt, Σ a_i)``, shared over the patches in proportion to a_i, so no
  patch gives more than lies under the disc. A patch keeps its mean thickness as it loses oil
  (its radius scales with √V): skimmed water is clean water, so the slick's area shrinks.
  A patch left with under ``EMPTY`` m³ is dropped with its springs (that rest goes with the
  tool that took the patch, so no volume is lost to rounding);
- skimmed oil is **recovered** (``SlickState.recovered_volume``). Dispersed oil is
  ``dispersed_volume``; when the scenario's ``[dissolved]`` field is on and its species is
  ``"oil"``, its mass (``oil_density`` × volume) joins the field at the agent's position
  (trilinear over the water cells, counted in the field's ``released``). With no such field
  (off, salt, or no water cell around the agent) the dispersed oil leaves the model: it is
  entrained as fine droplets that shoal does not follow.

So ``slick + recovered + dispersed + evaporated`` equals the oil that surfaced, to rounding.
A tool switched on by a powered agent that carries it draws its ``power`` for the tick whether
or not it finds oil (the pump runs): the energy cost is ``power · dt`` per tick, drained with
the rest (:func:`shoal.world.step.drain_battery`). No random number is drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from shoal.world.slick.mesh import SlickState

EMPTY = 1e-15  # m³: a patch with less oil than this is gone
TOOLS = ("skim", "disperse")
_RINGS, _SECTORS = 8, 16


def _lens_points() -> np.ndarray:
    """Quadrature points ``(128, 2)`` of a unit lens, each carrying 1/128 of its volume.

    The lens ``h ∝ 1 − ρ²`` holds ``1 − (1 − ρ²)²`` of its volume within radius ρ; ring k sits
    at the volume midpoint ``m = (k + ½) / 8`` of that law, ``ρ = √(1 − √(1 − m))``.
    """
    m = (np.arange(_RINGS) + 0.5) / _RINGS
    rho = np.sqrt(1.0 - np.sqrt(1.0 - m))
    angle = 2.0 * math.pi * (np.arange(_SECTORS) + 0.5) / _SECTORS
    ring, sector = np.meshgrid(rho, angle, indexing="ij")
    return np.column_stack([(ring * np.cos(sector)).ravel(), (ring * np.sin(sector)).ravel()])


LENS_POINTS = _lens_points()


@dataclass(frozen=True, eq=False)
class OilTools:
    """Per-agent tool parameters, arrays ``(N,)``.

    ``<tool>_rate`` m³/s, ``_radius`` m, ``_depth`` m, ``_power`` W for tool in ``skim`` and
    ``disperse``; an agent carries a tool when its rate is positive (:meth:`carries`).
    """

    skim_rate: np.ndarray
    skim_radius: np.ndarray
    skim_depth: np.ndarray
    skim_power: np.ndarray
    disperse_rate: np.ndarray
    disperse_radius: np.ndarray
    disperse_depth: np.ndarray
    disperse_power: np.ndarray

    @classmethod
    def from_bodies(cls, bodies: Any) -> OilTools | None:
        """The tools of ``bodies`` (a BodyModel); None when no kind carries one (costs nothing)."""
        kinds, index = bodies.kinds, bodies.agent_kind
        values = {}
        for tool in TOOLS:
            for what in ("rate", "radius", "depth", "power"):
                name = f"{tool}_{what}"
                table = np.array([float(getattr(k, name)) for k in kinds], dtype=np.float64)
                values[name] = table[index] if kinds else np.zeros(0)
        if not any(values[f"{tool}_rate"].any() for tool in TOOLS):
            return None
        return cls(**values)

    def carries(self, tool: str) -> np.ndarray:
        return getattr(self, f"{tool}_rate") > 0.0

    def power(self, on: dict[str, np.ndarray]) -> np.ndarray | None:
        """The tools' power ``(N,)`` W for the switched-on masks ``on[tool]`` (None: none on)."""
        total = None
        for tool, mask in on.items():
            part = getattr(self, f"{tool}_power") * mask
            total = part if total is None else total + part
        return total


def switched_on(tools: OilTools | None, actions: Any, acting: np.ndarray) -> dict[str, np.ndarray]:
    """The tools each acting agent switched on this tick and carries: ``{tool: (N,) bool}``."""
    if tools is None:
        return {}
    on = {}
    for tool in TOOLS:
        asked = getattr(actions, tool, None)
        if asked is not None:
            mask = asked & acting & tools.carries(tool)
            if mask.any():
                on[tool] = mask
    return on


def under_disc(slick: SlickState, volume: np.ndarray, radius: np.ndarray, centre: np.ndarray,
               reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Active patches under the disc (``centre (2,)``, ``reach`` m) and their oil there (m³)."""
    idx = np.flatnonzero(slick.node_active & (volume > 0.0))
    if idx.size == 0:
        return idx, np.zeros(0)
    gap = slick.node_pos[idx] - centre
    near = np.hypot(gap[:, 0], gap[:, 1]) < reach + radius[idx]
    idx, gap = idx[near], gap[near]
    if idx.size == 0:
        return idx, np.zeros(0)
    points = gap[:, None, :] + radius[idx, None, None] * LENS_POINTS[None, :, :]
    inside = np.einsum("ijk,ijk->ij", points, points) <= reach * reach
    return idx, volume[idx] * inside.mean(axis=1)


def respond(model: Any, slick: SlickState, dissolved: Any, pos: np.ndarray,
            on: dict[str, np.ndarray], dt: float) -> tuple[SlickState, Any]:
    """Apply the switched-on tools ``on`` at agent positions ``pos (N, 3)`` for ``dt`` s.

    Returns the new slick (with ``recovered_volume`` / ``dispersed_volume`` grown) and the
    dissolved state (with the dispersed oil's mass, when it is an oil field). See the module
    docstring for the law.
    """
    tools: OilTools = model.oil_tools
    if not on or slick.node_pos.shape[0] == 0 or not slick.node_active.any():
        return slick, dissolved
    volume, radius = slick.node_volume.copy(), slick.node_radius.copy()
    taken = {tool: np.zeros(pos.shape[0]) for tool in on}
    for i in np.flatnonzero(np.logical_or.reduce(list(on.values()))):
        for tool, mask in on.items():
            if mask[i] and -pos[i, 2] <= getattr(tools, f"{tool}_depth")[i]:
                taken[tool][i] = _take(slick, volume, radius, pos[i, :2],
                                       getattr(tools, f"{tool}_radius")[i],
                                       getattr(tools, f"{tool}_rate")[i] * dt)
    gone = slick.node_active & (volume <= 0.0) & (slick.node_volume > 0.0)  # emptied now
    active, springs = slick.node_active, slick.spring_active
    if gone.any():
        active = slick.node_active & ~gone
        volume[gone], radius[gone] = 0.0, 0.0
        springs = slick.spring_active & ~gone[slick.spring_nodes].any(axis=1)
    dispersed = taken.get("disperse")
    if dispersed is not None and dispersed.any():
        dissolved = _dissolve(model, dissolved, pos, dispersed)
    return replace(
        slick, node_volume=volume, node_radius=radius, node_active=active, spring_active=springs,
        recovered_volume=slick.recovered_volume + float(taken.get("skim", np.zeros(1)).sum()),
        dispersed_volume=slick.dispersed_volume + float(0.0 if dispersed is None
                                                        else dispersed.sum()),
    ), dissolved


def _take(slick: SlickState, volume: np.ndarray, radius: np.ndarray, centre: np.ndarray,
          reach: float, most: float) -> float:
    """Take up to ``most`` m³ from under the disc, in place; returns the volume taken."""
    idx, there = under_disc(slick, volume, radius, centre, reach)
    available = float(there.sum())
    if available <= 0.0 or most <= 0.0:
        return 0.0
    share = min(most / available, 1.0)
    before = volume[idx]
    after = before - share * there
    emptied = after < EMPTY
    after[emptied] = 0.0
    volume[idx] = after
    radius[idx] *= np.sqrt(after / before)
    return float(np.sum(before - after))


def _dissolve(model: Any, dissolved: Any, pos: np.ndarray, dispersed: np.ndarray) -> Any:
    """The dissolved state with the dispersed oil's mass added at each agent, if it takes oil."""
    field = getattr(model, "dissolved", None)
    if (field is None or dissolved is None or field.species != "oil"
            or not getattr(model.features, "dissolved", True)):
        return dissolved
    from shoal.world.dissolved.config import corner_weights

    who = np.flatnonzero(dispersed)
    index, weight = corner_weights(field, pos[who])
    mass = dispersed[who] * model.slick.oil_density * (weight.sum(axis=1) > 0.0)
    conc = dissolved.concentration.copy()
    np.add.at(conc.reshape(-1), index.ravel(),
              (weight * mass[:, None]).ravel() / field.cell_volume)
    return replace(dissolved, concentration=conc, released=dissolved.released + float(mass.sum()))
