"""Sphere-versus-seabed collision: heightfield narrowing, FCL time of impact, reflection.

Agents are spheres; the seabed is the triangle mesh of :meth:`Terrain.to_mesh` in a python-fcl
bounding-volume hierarchy. One step of collision handling, for every agent at once:

1. **Narrow with the heightfield** (vectorised, :mod:`.narrowing`): only sweeps whose lowest
   point reaches the highest seabed vertex under their footprint go on (never misses).
2. **Time of impact with FCL** for the few remaining spheres: the sweep is sampled at intervals
   of at most half a radius (a sphere cannot pass a surface between two samples). At the first
   sample that overlaps the mesh, a face contact's time is exact (centre one radius from the
   struck triangle's plane, confirmed free by FCL); otherwise it is bracketed against the last
   free sample and found by bisection with FCL's sphere-versus-BVH test, to ~1e-7 m.
   (python-fcl's ``continuousCollide`` crashes with BVH models, so it is not used.)
3. **Reflect** the velocity about the struck triangle's plane, ``v' = v - (1 + e)(v.n) n``
   (``e = 1`` elastic, kinetic energy kept exactly), place the sphere at the free contact
   position and fly the rest of the step with ``v'``; repeat for up to ``max_bounces`` impacts.
4. **Never inside**: a sphere that starts overlapping is pushed out along contact faces'
   normals first; :meth:`CollisionModel.settle` does the same for bodies moved by constraints
   after the sweep; a final safety projection pushes a centre below ``mesh_height + r`` (which
   can only mean an overlap) out along the triangle's normal. Agents never end a step inside
   the seabed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import fcl
import numpy as np

from shoal.world.physics.narrowing import SeabedNarrowing

if TYPE_CHECKING:
    from shoal.world.terrain import Terrain

#: Position resolution of the time-of-impact bisection, metres.
TOI_TOLERANCE = 1e-7
#: Sweep samples are at most this many radii apart.
SAMPLE_SPACING = 0.5


def _triangle_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return normal


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The seabed's FCL BVH, its triangle normals and the heightfield narrowing table."""

    terrain: Terrain
    restitution: float
    max_bounces: int
    triangle_normals: np.ndarray  # (T, 3) unit upward
    triangle_origin: np.ndarray  # (T, 3) the first vertex of each triangle
    narrowing: SeabedNarrowing
    mesh_object: fcl.CollisionObject
    _spheres: dict = field(default_factory=dict, repr=False)

    @classmethod
    def build(
        cls, terrain: Terrain, restitution: float = 1.0, *, max_bounces: int = 4
    ) -> CollisionModel:
        """Build the BVH of ``terrain.to_mesh()`` (~0.5 s for 257 x 257) and the tables."""
        if not 0.0 <= restitution <= 1.0:
            raise ValueError(f"restitution must be in [0, 1], got {restitution}")
        vertices, triangles = terrain.to_mesh()
        mesh = fcl.BVHModel()
        mesh.beginModel(len(vertices), len(triangles))
        mesh.addSubModel(vertices, triangles)
        mesh.endModel()
        return cls(
            terrain=terrain,
            restitution=float(restitution),
            max_bounces=int(max_bounces),
            triangle_normals=_triangle_normals(vertices, triangles),
            triangle_origin=np.ascontiguousarray(vertices[triangles[:, 0]]),
            narrowing=SeabedNarrowing.build(terrain),
            mesh_object=fcl.CollisionObject(mesh, fcl.Transform()),
        )

    # ------------------------------------------------------------ narrowing
    def candidates(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: spheres whose sweep from ``p0`` to ``p1`` may reach the seabed."""
        return self.narrowing.candidates(p0, p1, radius)

    # ------------------------------------------------------------ FCL queries
    def _sphere(self, radius: float) -> fcl.CollisionObject:
        sphere = self._spheres.get(radius)
        if sphere is None:
            sphere = fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform())
            self._spheres[radius] = sphere
        return sphere

    def _overlaps(self, sphere: fcl.CollisionObject, centre: np.ndarray) -> bool:
        sphere.setTranslation(centre)
        return fcl.collide(sphere, self.mesh_object, _BOOL_REQUEST, fcl.CollisionResult()) > 0

    def _contact_triangles(self, sphere: fcl.CollisionObject, centre: np.ndarray) -> list[int]:
        sphere.setTranslation(centre)
        result = fcl.CollisionResult()
        fcl.collide(sphere, self.mesh_object, _CONTACT_REQUEST, result)
        return [max(c.b1, c.b2) for c in result.contacts]

    def overlaps(self, pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """``(K,)`` bool: spheres at ``pos (K, 3)`` that overlap the seabed mesh (FCL)."""
        radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(pos),))
        pairs = zip(np.asarray(pos, dtype=np.float64), radius, strict=True)
        return np.array([self._overlaps(self._sphere(float(r)), p) for p, r in pairs], dtype=bool)

    # ------------------------------------------------------------ one sweep
    def _sweep_one(
        self, p: np.ndarray, v: np.ndarray, dt: float, radius: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Fly one sphere for ``dt`` from a free position; return (pos, vel, last normal)."""
        sphere = self._sphere(radius)
        e = self.restitution
        remaining = dt
        normal = None
        for _ in range(self.max_bounces + 1):
            seg = v * remaining
            length = math.sqrt(float(seg @ seg))
            if length == 0.0:
                break
            samples = max(1, math.ceil(length / (SAMPLE_SPACING * radius)))
            free, hit = 0.0, None
            for k in range(1, samples + 1):
                s = k / samples
                if self._overlaps(sphere, p + s * seg):
                    hit = s
                    break
                free = s
            if hit is None:
                p = p + seg
                break
            n, tri = self._struck_normal(sphere, p + hit * seg, v)
            face = self._face_contact(sphere, p, seg, length, radius, free, hit, n, tri)
            if face is None and free == 0.0 and self._overlaps(sphere, p):
                # started inside (placed there, or moved by a constraint): push out first
                p, v, pushed = self._push_out(sphere, p, v, radius)
                normal = pushed if pushed is not None else normal
                continue
            if face is None:
                steps = max(4, math.ceil(math.log2(length * (hit - free) / TOI_TOLERANCE)))
                for _ in range(min(steps, 40)):
                    mid = 0.5 * (free + hit)
                    if self._overlaps(sphere, p + mid * seg):
                        hit = mid
                    else:
                        free = mid
                n, _ = self._struck_normal(sphere, p + hit * seg, v)
            else:
                free = face
            p = p + free * seg
            remaining *= 1.0 - free
            if n is None:  # touching but no face opposes the motion: stop at contact
                break
            v = v - (1.0 + e) * float(v @ n) * n
            normal = n
        # After max_bounces + 1 impacts the rest of the step is dropped: the sphere stays at its
        # last free contact position with its reflected velocity.
        return p, v, normal

    def _push_out(
        self, sphere: fcl.CollisionObject, p: np.ndarray, v: np.ndarray, radius: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Move an overlapping sphere out along contact faces' normals until FCL finds it free.

        Each round pushes the centre to one radius (plus the tolerance) from the plane of the
        contact triangle it is deepest behind, and reflects a velocity into that face.
        """
        normal = None
        for _ in range(16):
            triangles = self._contact_triangles(sphere, p)
            if not triangles:
                break
            normals = self.triangle_normals[triangles]
            depth = np.einsum("ij,ij->i", normals, p - self.triangle_origin[triangles])
            k = int(np.argmin(depth))
            n = normals[k]
            p = p + (radius - depth[k] + TOI_TOLERANCE) * n
            vn = float(v @ n)
            if vn < 0.0:
                v = v - (1.0 + self.restitution) * vn * n
            normal = n.copy()
        return p, v, normal

    def settle(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        radius: np.ndarray,
        idx: np.ndarray,
        impact: np.ndarray,
        normal: np.ndarray,
    ) -> None:
        """Push spheres ``idx`` out of the seabed if they overlap it (in place, FCL-exact).

        For bodies moved after the sweep by a constraint (world edges, moorings).
        """
        for i in idx:
            sphere = self._sphere(float(radius[i]))
            if self._overlaps(sphere, pos[i]):
                pos[i], vel[i], n = self._push_out(sphere, pos[i], vel[i], float(radius[i]))
                if n is not None:
                    impact[i] = True
                    normal[i] = n

    def _face_contact(
        self,
        sphere: fcl.CollisionObject,
        p: np.ndarray,
        seg: np.ndarray,
        length: float,
        radius: float,
        free: float,
        hit: float,
        n: np.ndarray | None,
        tri: int,
    ) -> float | None:
        """Sweep parameter just before the sphere touches the struck face's plane, or None.

        Exact for a face contact (the common case, including resting on the seabed): the time
        when the centre is one radius from the plane, confirmed by FCL free a hair earlier and
        touching a hair later (so the touch point is on the triangle, not on its plane beyond
        an edge). None (then the caller bisects) if the first contact is an edge or a vertex.
        """
        if n is None:
            return None
        gap = float(n @ (p - self.triangle_origin[tri])) - radius
        closing = -float(n @ seg)
        if gap < 0.0 or closing <= 0.0:
            return None
        s = gap / closing - TOI_TOLERANCE / length
        if not free <= s < hit or self._overlaps(sphere, p + s * seg):
            return None
        after = s + 3.0 * TOI_TOLERANCE / length
        if after < hit and not self._overlaps(sphere, p + after * seg):
            return None
        return s

    def _struck_normal(
        self, sphere: fcl.CollisionObject, centre: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray | None, int]:
        """The contact triangle that most opposes ``v``: (its normal or None if none does, id)."""
        triangles = self._contact_triangles(sphere, centre)
        if not triangles:
            return None, -1
        normals = self.triangle_normals[triangles]
        approach = normals @ v
        k = int(np.argmin(approach))
        return (normals[k].copy() if approach[k] < 0.0 else None), triangles[k]

    # ------------------------------------------------------------ the phase
    def resolve(
        self,
        pos0: np.ndarray,
        vel: np.ndarray,
        dt: float,
        radius: np.ndarray,
        active: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Move spheres from ``pos0`` with ``vel`` for ``dt`` against the seabed.

        Returns new ``pos (N, 3)``, ``vel (N, 3)``, ``impact (N,)`` and ``impact_normal (N, 3)``.
        Spheres with ``active`` False are moved freely (they still get the safety projection).
        Inputs are not modified.
        """
        pos1 = pos0 + vel * dt
        n = len(pos0)
        impact = np.zeros(n, bool)
        normal = np.zeros((n, 3))
        near = self.candidates(pos0, pos1, radius)
        if not near.any():  # every sweep stays above the highest seabed vertex beneath it
            return pos1, vel, impact, normal
        vel_out = vel.copy()
        sweep = near if active is None else near & active
        for i in np.flatnonzero(sweep):
            p, v, nrm = self._sweep_one(pos0[i], vel[i], dt, float(radius[i]))
            pos1[i] = p
            vel_out[i] = v
            if nrm is not None:
                impact[i] = True
                normal[i] = nrm
        idx = np.flatnonzero(near)
        self.project_out(pos1, vel_out, radius, impact, normal, idx)
        return pos1, vel_out, impact, normal

    def project_out(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        radius: np.ndarray,
        impact: np.ndarray,
        normal: np.ndarray,
        idx: np.ndarray,
    ) -> None:
        """Safety projection of spheres ``idx``, in place on the caller's fresh arrays.

        Only spheres the narrowing kept (``idx``) can be inside: every other one ended above the
        highest vertex under its footprint.
        """
        terrain = self.terrain
        xy = pos[idx, :2]
        height = terrain.mesh_height_at(xy)
        inside = pos[idx, 2] < height + radius[idx]
        if not inside.any():
            return
        xy, height, idx = xy[inside], height[inside], idx[inside]
        nrm = terrain.normal_at(xy)
        depth = (pos[idx, 2] - height) * nrm[:, 2]  # distance to the triangle's plane
        pos[idx] += (radius[idx] - depth + TOI_TOLERANCE)[:, None] * nrm
        vn = np.einsum("ij,ij->i", vel[idx], nrm)
        into = vn < 0.0
        if into.any():
            k = idx[into]
            vel[k] -= ((1.0 + self.restitution) * vn[into])[:, None] * nrm[into]
            impact[k] = True
            normal[k] = nrm[into]


_BOOL_REQUEST = fcl.CollisionRequest()
_CONTACT_REQUEST = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
