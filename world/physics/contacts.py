"""Agent–agent contacts: spheres that meet during a step bounce off each other.

After the sweep against the seabed, every pair of bodies whose straight paths over the step
bring their centres within the sum of their radii collides, with the seabed's restitution ``e``:

1. **Broad phase** (sweep and prune): the bodies' swept boxes are sorted along x and only
   boxes that overlap in x, y and z are pairs, so a spread-out swarm of N bodies costs
   O(N log N), not O(N²).
2. **Time of impact**: with both centres moving in straight lines from ``x_n`` to the end of
   the sweep, the first fraction s of the step at which their distance is r_i + r_j (a
   quadratic in s). A pair already touching at the start of the step collides at s = 0.
3. **Impulse** along the line of centres n at contact, ``J = −(1 + e) (v_j − v_i)·n /
   (1/m_i + 1/m_j)`` when they approach: momentum m_i v_i + m_j v_j is kept exactly, and so is
   kinetic energy when e = 1; tangential velocities do not change (frictionless spheres). A
   node held in place has no inverse mass: the other body reflects off it. Both bodies fly the
   rest of the step with the new velocities.
4. **Never inside**: an overlap left after a bounce is removed by moving both bodies along n in
   proportion to their inverse masses, which keeps the centre of mass; a body in several
   contacts in one step gets up to ``RELAX_PASSES`` more such passes over all its pairs.

Pairs are resolved in order of their time of impact (ties by the lower index), so a run is the
same for the same state. The masses are the bodies' own (the water they carry is left out of an
impulse, as are the hydrodynamic forces between two hulls close together).
"""

from __future__ import annotations

import math

import numba
import numpy as np

NO_CONTACT = -1
RELAX_PASSES = 4


@numba.njit(cache=True, nogil=True)
def candidate_pairs(start: np.ndarray, end: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Pairs ``(P, 2)`` (i < j) whose swept boxes over the step overlap in x, y and z."""
    n = start.shape[0]
    lo = np.empty((n, 3))
    hi = np.empty((n, 3))
    for i in range(n):
        for a in range(3):
            lo[i, a] = min(start[i, a], end[i, a]) - radius[i]
            hi[i, a] = max(start[i, a], end[i, a]) + radius[i]
    order = np.argsort(lo[:, 0], kind="mergesort")
    pairs = []
    for u in range(n):
        i = order[u]
        for w in range(u + 1, n):
            j = order[w]
            if lo[j, 0] > hi[i, 0]:
                break
            if (lo[j, 1] <= hi[i, 1] and lo[i, 1] <= hi[j, 1]
                    and lo[j, 2] <= hi[i, 2] and lo[i, 2] <= hi[j, 2]):
                pairs.append((min(i, j), max(i, j)))
    out = np.empty((len(pairs), 2), dtype=np.int64)
    for k in range(len(pairs)):
        out[k, 0], out[k, 1] = pairs[k]
    return out


@numba.njit(cache=True, nogil=True)
def impact_fraction(start: np.ndarray, end: np.ndarray, i: int, j: int, reach: float) -> float:
    """First fraction of the step at which centres ``i`` and ``j`` are ``reach`` apart, or −1."""
    c = 0.0
    a = 0.0
    b = 0.0
    for k in range(3):
        d0 = start[j, k] - start[i, k]
        dd = (end[j, k] - end[i, k]) - d0
        a += dd * dd
        b += 2.0 * d0 * dd
        c += d0 * d0
    c -= reach * reach
    if c <= 0.0:
        return 0.0
    if a == 0.0:
        return -1.0
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return -1.0
    s = (-b - math.sqrt(disc)) / (2.0 * a)
    return s if 0.0 <= s <= 1.0 else -1.0


@numba.njit(cache=True, nogil=True)
def resolve(start, pos, vel, radius, inv_mass, restitution, dt, contact, normal) -> int:
    """Collide every pair that meets this step, in place; returns the number of contacts.

    ``start``/``pos`` ``(N, 3)`` are the centres at the start and the end of the sweep, ``vel``
    the velocities; ``contact (N,)`` gets the other body's index and ``normal (N, 3)`` the unit
    normal pointing from it to this body, for every body in a contact.
    """
    pairs = candidate_pairs(start, pos, radius)
    times = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        times[k] = impact_fraction(start, pos, pairs[k, 0], pairs[k, 1],
                                   radius[pairs[k, 0]] + radius[pairs[k, 1]])
    count = 0
    for k in np.argsort(times, kind="mergesort"):
        s = times[k]
        if s < 0.0:
            continue
        i, j = pairs[k, 0], pairs[k, 1]
        if inv_mass[i] + inv_mass[j] == 0.0:
            continue
        _bounce(start, pos, vel, inv_mass, restitution, dt, s, i, j, normal)
        _separate(pos, radius, inv_mass, i, j)
        contact[i], contact[j] = j, i
        count += 1
    for _ in range(RELAX_PASSES if count > 1 else 0):
        moved = False
        for k in range(pairs.shape[0]):
            i, j = pairs[k, 0], pairs[k, 1]
            if inv_mass[i] + inv_mass[j] > 0.0:
                moved |= _separate(pos, radius, inv_mass, i, j)
        if not moved:
            break
    return count


@numba.njit(cache=True, nogil=True)
def _bounce(start, pos, vel, inv_mass, restitution, dt, s, i, j, normal) -> None:
    """The impulse at the contact of ``i`` and ``j`` (fraction ``s``), then the rest of the step."""
    pi = start[i] + (pos[i] - start[i]) * s
    pj = start[j] + (pos[j] - start[j]) * s
    d = pj - pi
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    n = d / dist if dist > 0.0 else np.array([0.0, 0.0, 1.0])
    approach = (vel[j, 0] - vel[i, 0]) * n[0] + (vel[j, 1] - vel[i, 1]) * n[1] \
        + (vel[j, 2] - vel[i, 2]) * n[2]
    if approach < 0.0:
        impulse = -(1.0 + restitution) * approach / (inv_mass[i] + inv_mass[j])
        vel[i] -= impulse * inv_mass[i] * n
        vel[j] += impulse * inv_mass[j] * n
        rest = (1.0 - s) * dt
        if inv_mass[i] > 0.0:
            pos[i] = pi + vel[i] * rest
        if inv_mass[j] > 0.0:
            pos[j] = pj + vel[j] * rest
    normal[i] = -n
    normal[j] = n


@numba.njit(cache=True, nogil=True)
def _separate(pos, radius, inv_mass, i, j) -> bool:
    """Move ``i`` and ``j`` apart along their line of centres until they just touch."""
    d = pos[j] - pos[i]
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    overlap = radius[i] + radius[j] - dist
    if overlap <= 0.0:
        return False
    n = d / dist if dist > 0.0 else np.array([0.0, 0.0, 1.0])
    total = inv_mass[i] + inv_mass[j]
    pos[i] -= overlap * (inv_mass[i] / total) * n
    pos[j] += overlap * (inv_mass[j] / total) * n
    return True


def collide_agents(start: np.ndarray, pos: np.ndarray, vel: np.ndarray, radius: np.ndarray,
                   inv_mass: np.ndarray, restitution: float,
                   dt: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Resolve agent–agent contacts in ``pos``/``vel`` (in place): (contact, normal, count).

    ``contact (N,)`` is the index of the body each one struck this step, or ``NO_CONTACT``;
    ``normal (N, 3)`` the unit normal of that contact, pointing at the body.
    """
    n = pos.shape[0]
    contact = np.full(n, NO_CONTACT, dtype=np.int64)
    normal = np.zeros((n, 3))
    if n < 2:
        return contact, normal, 0
    count = resolve(start, pos, vel, radius, inv_mass, float(restitution), float(dt), contact,
                    normal)
    return contact, normal, int(count)


def warm_up() -> None:
    """Compile (or load from numba's cache) the contact kernels now, not in the first step."""
    start = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    collide_agents(start, start + np.array([[0.3, 0.0, 0.0], [-0.3, 0.0, 0.0]]),
                   np.array([[30.0, 0.0, 0.0], [-30.0, 0.0, 0.0]]), np.full(2, 0.3),
                   np.ones(2), 1.0, 0.01)
