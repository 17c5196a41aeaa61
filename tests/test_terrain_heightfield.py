"""Terrain: bilinear heights, triangle normals and the mesh, against closed forms."""

import numpy as np
import pytest
from reference import heightfield as reference

from shoal.errors import TerrainError
from shoal.world.terrain import Terrain, flat


def plane(a=0.3, b=-0.2, c=-20.0, shape=(6, 9), spacing=(2.0, 3.0), origin=(10.0, -5.0)):
    ny, nx = shape
    x = origin[0] + spacing[0] * np.arange(nx)
    y = origin[1] + spacing[1] * np.arange(ny)
    gx, gy = np.meshgrid(x, y)
    return Terrain(a * gx + b * gy + c, origin=origin, spacing=spacing)


def random_grid(seed=0, shape=(7, 11)):
    rng = np.random.default_rng(seed)
    return Terrain(rng.uniform(-40, -5, shape), origin=(-3.0, 4.0), spacing=(1.5, 2.5))


def test_sizes_and_properties():
    t = random_grid()
    assert t.shape == (7, 11)
    assert t.size_x == pytest.approx(10 * 1.5)
    assert t.size_y == pytest.approx(6 * 2.5)
    assert t.bounds == pytest.approx((-3.0, 4.0, 12.0, 19.0))
    assert t.min_height == t.heights.min() and t.max_height == t.heights.max()
    assert t.heights.dtype == np.float64 and not t.heights.flags.writeable


def test_height_exact_at_vertices():
    t = random_grid()
    verts = t.vertex_positions()
    assert np.array_equal(t.height_at(verts[:, :2]), verts[:, 2])
    assert np.allclose(t.height_at(verts[:, :2]), t.heights.ravel(), rtol=0, atol=1e-12)


def test_height_linear_along_edges():
    t = random_grid(1)
    (x0, y0), (dx, dy) = t.origin, t.spacing
    s = np.linspace(0, 1, 11)
    # along x between vertices (i=3, j=2) and (i=4, j=2)
    xy = np.column_stack([x0 + (3 + s) * dx, np.full_like(s, y0 + 2 * dy)])
    want = t.heights[2, 3] + s * (t.heights[2, 4] - t.heights[2, 3])
    assert np.allclose(t.height_at(xy), want, atol=1e-12)
    # along y between (i=5, j=1) and (i=5, j=2)
    xy = np.column_stack([np.full_like(s, x0 + 5 * dx), y0 + (1 + s) * dy])
    want = t.heights[1, 5] + s * (t.heights[2, 5] - t.heights[1, 5])
    assert np.allclose(t.height_at(xy), want, atol=1e-12)


def test_height_bilinear_in_cell_centre_and_clamped_outside():
    t = random_grid(2)
    (x0, y0), (dx, dy) = t.origin, t.spacing
    centre = [[x0 + 2.5 * dx, y0 + 3.5 * dy]]
    assert t.height_at(centre)[0] == pytest.approx(t.heights[3:5, 2:4].mean())
    far = [[x0 - 100, y0 - 100], [x0 + 1e4, y0 + 1e4], [x0 + 2 * dx, y0 - 50]]
    assert np.allclose(t.height_at(far), [t.heights[0, 0], t.heights[-1, -1], t.heights[0, 2]])


def test_height_reproduces_a_plane_everywhere():
    t = plane()
    rng = np.random.default_rng(3)
    x0, y0, x1, y1 = t.bounds
    xy = np.column_stack([rng.uniform(x0, x1, 500), rng.uniform(y0, y1, 500)])
    assert np.allclose(t.height_at(xy), 0.3 * xy[:, 0] - 0.2 * xy[:, 1] - 20.0, atol=1e-10)
    assert np.allclose(t.mesh_height_at(xy), 0.3 * xy[:, 0] - 0.2 * xy[:, 1] - 20.0, atol=1e-10)


def test_height_accepts_leading_shapes():
    t = random_grid()
    xy = np.zeros((4, 5, 2))
    assert t.height_at(xy).shape == (4, 5)


def test_normals_of_tilted_plane_equal_closed_form():
    a, b = 0.3, -0.2
    t = plane(a, b)
    rng = np.random.default_rng(4)
    x0, y0, x1, y1 = t.bounds
    xy = np.column_stack([rng.uniform(x0, x1, 200), rng.uniform(y0, y1, 200)])
    want = np.array([-a, -b, 1.0]) / np.sqrt(a * a + b * b + 1)
    assert np.allclose(t.normal_at(xy), want, atol=1e-12)


def test_normals_follow_each_triangle():
    # one cell: v00=0, v10=1, v01=0, v11=3 (heights), unit spacing
    t = Terrain(np.array([[0.0, 1.0], [0.0, 3.0]]))
    se = t.normal_at([[0.8, 0.2]])[0]  # triangle (v00, v10, v11): z = x + 2y
    nw = t.normal_at([[0.2, 0.8]])[0]  # triangle (v00, v11, v01): z = 3x
    assert np.allclose(se, np.array([-1.0, -2.0, 1.0]) / np.sqrt(6))
    assert np.allclose(nw, np.array([-3.0, 0.0, 1.0]) / np.sqrt(10))
    assert np.allclose(np.linalg.norm(t.normal_at(np.random.default_rng(0).random((50, 2))),
                                      axis=1), 1.0)  # fmt: skip


def test_mesh_counts_consistency_and_upward_normals():
    t = random_grid(5, shape=(5, 8))
    ny, nx = t.shape
    verts, tris = t.to_mesh()
    assert verts.shape == (nx * ny, 3) and verts.dtype == np.float64
    assert tris.shape == (2 * (nx - 1) * (ny - 1), 3) and tris.dtype == np.int32
    assert tris.min() == 0 and tris.max() == nx * ny - 1
    # vertices agree with the bilinear height
    assert np.array_equal(t.height_at(verts[:, :2]), verts[:, 2])
    # counter-clockwise seen from above: upward normals
    p = verts[tris]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (normal[:, 2] > 0).all()
    # every triangle's plane normal equals normal_at at its centroid
    centroid = p.mean(axis=1)
    unit = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.allclose(t.normal_at(centroid[:, :2]), unit, atol=1e-12)
    assert np.allclose(t.mesh_height_at(centroid[:, :2]), centroid[:, 2], atol=1e-12)
    # each cell's two triangles share its diagonal and cover it exactly once
    area = 0.5 * np.abs(normal[:, 2])  # cross product of the horizontal edges
    assert area.sum() == pytest.approx(t.size_x * t.size_y)


@pytest.mark.parametrize(
    "heights, problem",
    [
        (np.array([[0.0, np.nan], [0.0, 0.0]]), "NaN"),
        (np.array([[0.0, np.inf], [0.0, 0.0]]), "NaN or infinite"),
        (np.zeros((1, 5)), "too small"),
        (np.zeros(5), "2-D"),
    ],
)
def test_bad_heights_raise_terrain_error_naming_source(heights, problem):
    with pytest.raises(TerrainError, match=problem) as info:
        Terrain(heights, source="survey.npy")
    assert "survey.npy" in str(info.value)


def test_bad_spacing_rejected():
    with pytest.raises(TerrainError, match="spacing"):
        Terrain(np.zeros((2, 2)), spacing=(0.0, 1.0))


def test_input_array_is_copied():
    h = np.zeros((3, 3))
    t = Terrain(h)
    h[1, 1] = 5.0
    assert t.heights[1, 1] == 0.0


def test_flat():
    t = flat(25.0, 100.0, 50.0)
    assert t.size_x == 100.0 and t.size_y == 50.0
    assert np.all(t.height_at([[3.0, 4.0], [99.0, 1.0]]) == -25.0)
    assert np.allclose(t.normal_at([[3.0, 4.0]]), [[0, 0, 1]])
    with pytest.raises(TerrainError, match="below sea level"):
        flat(-30.0)


def test_compiled_mesh_queries_equal_the_numpy_reference_bit_for_bit():
    t = random_grid(3, shape=(9, 13))
    rng = np.random.default_rng(8)
    x0, y0, x1, y1 = t.bounds
    # inside, outside (clamped to the edge), on vertices, on the diagonals and the far edges
    xy = np.column_stack([rng.uniform(x0 - 4, x1 + 4, 5000), rng.uniform(y0 - 4, y1 + 4, 5000)])
    gx, gy = np.meshgrid(x0 + 1.5 * np.arange(11), y0 + 2.5 * np.arange(7))
    vertices = np.column_stack([gx.ravel(), gy.ravel()])
    steps = np.linspace(0, 10, 41)
    diagonal = np.column_stack([x0 + 1.5 * steps, y0 + 2.5 * steps])
    for points in (xy, vertices, diagonal, np.array([[x1, y1], [x0, y1], [x1, y0]])):
        assert np.array_equal(t.mesh_height_at(points), reference.triangle_slopes(t, points)[2])
        assert np.array_equal(t.normal_at(points), reference.normal_at(t, points))
    grid = xy[:12].reshape(3, 4, 2)  # any leading shape
    assert t.mesh_height_at(grid).shape == (3, 4) and t.normal_at(grid).shape == (3, 4, 3)
    assert np.array_equal(t.mesh_height_at(grid), reference.triangle_slopes(t, grid)[2])


def test_mesh_queries_of_a_nan_point_are_nan():
    t = random_grid()
    assert np.isnan(t.mesh_height_at([[np.nan, 5.0]])).all()
    assert np.isnan(t.normal_at([[1.0, np.nan]])).all()
