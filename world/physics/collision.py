"""Sphere-versus-seabed collision: heightfield narrowing, FCL time of impact, reflection.

Agents are spheres; the seabed is the triangle mesh of :meth:`Terrain.to_mesh` in a python-fcl
bounding-volume hierarchy. One step of collision handling, for every agent at once:

1. **Narrow with the heightfield** (vectorised): the swept sphere from ``p0`` to
   ``p1 = p0 + v dt`` can touch the seabed only if its lowest point, ``min(z0, z1) - r``, is at
   or below the highest vertex of the grid cells its horizontal footprint covers. That maximum
   is an O(1) range-maximum query in a 2-D sparse table of per-cell maxima built once, so steep
   slopes and fast agents are accounted for exactly (a conservative superset, never a miss).
2. **Time of impact with FCL** for the few remaining spheres: the sweep is sampled at intervals
   of at most half a radius (a sphere cannot pass a surface between two samples), the first
   sample that overlaps the mesh is bracketed against the last free one and the contact time is
   found by bisection with FCL's sphere-versus-BVH test, to ~1e-7 m. (python-fcl's
   ``continuousCollide`` crashes with BVH models, so it is not used.)
3. **Reflect** the velocity about the struck triangle's plane, ``v' = v - (1 + e)(v.n) n``
   (``e = 1`` elastic, kinetic energy kept exactly), place the sphere at the free contact
   position and fly the rest of the step with ``v'``; repeat for up to ``max_bounces`` impacts.
4. **Safety projection**: a centre below ``mesh_height + r`` (which can only mean an overlap) is
   pushed out along the triangle's normal to one radius from its plane, and an inward velocity
   is reflected. Agents never end a step inside the seabed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import fcl
import numpy as np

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


def _range_max_table(heights: np.ndarray) -> np.ndarray:
    """Sparse table ``(K, ny-1, nx-1)``: level k holds the max over 2^k x 2^k blocks of cells."""
    cell = np.maximum(
        np.maximum(heights[:-1, :-1], heights[:-1, 1:]),
        np.maximum(heights[1:, :-1], heights[1:, 1:]),
    )
    rows, cols = cell.shape
    levels = [cell]
    size = 1
    while size < max(rows, cols):
        prev = levels[-1]
        jj = np.minimum(np.arange(rows) + size, rows - 1)
        ii = np.minimum(np.arange(cols) + size, cols - 1)
        nxt = np.maximum(np.maximum(prev, prev[:, ii]), np.maximum(prev[jj, :], prev[jj][:, ii]))
        levels.append(nxt)
        size *= 2
    return np.ascontiguousarray(np.stack(levels))


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The seabed's FCL BVH, its triangle normals and the heightfield narrowing table."""

    terrain: Terrain
    restitution: float
    max_bounces: int
    triangle_normals: np.ndarray  # (T, 3) unit upward
    triangle_origin: np.ndarray  # (T, 3) the first vertex of each triangle
    range_max: np.ndarray  # (K, ny-1, nx-1)
    mesh_object: fcl.CollisionObject
    _spheres: dict = field(default_factory=dict, repr=False)

    @property
    def _inv_spacing(self) -> tuple[float, float]:
        dx, dy = self.terrain.spacing
        return 1.0 / dx, 1.0 / dy

    @property
    def _cell_size(self) -> float:
        return float(min(self.terrain.spacing))

    @property
    def _top(self) -> float:
        return float(self.terrain.max_height) + 1e-9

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
        table = _range_max_table(np.asarray(terrain.heights))
        return cls(
            terrain=terrain,
            restitution=float(restitution),
            max_bounces=int(max_bounces),
            triangle_normals=_triangle_normals(vertices, triangles),
            triangle_origin=np.ascontiguousarray(vertices[triangles[:, 0]]),
            range_max=table,
            mesh_object=fcl.CollisionObject(mesh, fcl.Transform()),
        )

    # ------------------------------------------------------------ narrowing
    def candidates(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: spheres whose sweep from ``p0`` to ``p1`` may reach the seabed."""
        low = np.minimum(p0[:, 2], p1[:, 2]) - radius
        near = low <= self._top
        if not near.any():
            return near
        idx = np.flatnonzero(near)
        top = self.neighbourhood_max(p0[idx], p1[idx], radius[idx])
        wide = np.isnan(top)
        if wide.any():
            k = np.flatnonzero(wide)
            top[k] = self.footprint_max(p0[idx[k]], p1[idx[k]], radius[idx[k]])
        near[idx] = low[idx] <= top + 1e-9
        return near

    def neighbourhood_max(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Highest vertex of the 2 x 2 cells from the footprint's south-west corner.

        A footprint at most one cell wide lies within those cells; wider ones get NaN (the
        caller then asks :meth:`footprint_max`).
        """
        terrain = self.terrain
        x = np.minimum(p0[:, 0], p1[:, 0]) - radius
        y = np.minimum(p0[:, 1], p1[:, 1]) - radius
        ny, nx = terrain.shape
        inv_dx, inv_dy = self._inv_spacing
        i = np.minimum(np.maximum(((x - terrain.origin[0]) * inv_dx).astype(np.intp), 0), nx - 2)
        j = np.minimum(np.maximum(((y - terrain.origin[1]) * inv_dy).astype(np.intp), 0), ny - 2)
        top = self.range_max[min(1, self.range_max.shape[0] - 1), j, i]
        extent = np.abs(p1[:, :2] - p0[:, :2]).max(axis=1) + 2.0 * radius
        top[extent > self._cell_size] = np.nan
        return top

    def footprint_max(self, p0: np.ndarray, p1: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Highest vertex ``(K,)`` of the cells under each swept sphere's horizontal footprint."""
        terrain = self.terrain
        (x0, y0), (dx, dy) = terrain.origin, terrain.spacing
        ny, nx = terrain.shape
        lo = np.minimum(p0[:, :2], p1[:, :2]) - radius[:, None]
        hi = np.maximum(p0[:, :2], p1[:, :2]) + radius[:, None]
        scale = np.array([1.0 / dx, 1.0 / dy])
        origin = np.array([x0, y0])
        top_cell = np.array([nx - 2, ny - 2])
        c0 = np.minimum(np.maximum(((lo - origin) * scale).astype(np.intp), 0), top_cell)
        c1 = np.minimum(np.maximum(((hi - origin) * scale).astype(np.intp), 0), top_cell)
        i0, j0 = c0[:, 0], c0[:, 1]
        i1, j1 = c1[:, 0], c1[:, 1]
        width = (c1 - c0).max(axis=1)  # cells covered minus one
        level = np.zeros_like(width)
        wide = width > 0
        if wide.any():
            level[wide] = np.ceil(np.log2(width[wide] + 1.0)).astype(np.intp) - 1
        np.minimum(level, self.range_max.shape[0] - 1, out=level)
        span = np.left_shift(1, level) - 1
        ia = np.maximum(i1 - span, i0)
        ja = np.maximum(j1 - span, j0)
        table = self.range_max
        return np.maximum(
            np.maximum(table[level, j0, i0], table[level, j0, ia]),
            np.maximum(table[level, ja, i0], table[level, ja, ia]),
        )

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
        when the centre is one radius from the plane, confirmed free by FCL a hair earlier.
        None (then the caller bisects) if the first contact is an edge or a vertex.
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
