"""Diamond–square: smoothed height maps keep their seeds, random terrain is reproducible."""

import numpy as np
import pytest
from PIL import Image

from shoal.errors import TerrainError
from shoal.world.terrain import (
    diamond_square,
    is_two_power_plus_one,
    random_terrain,
    smoothed_heightmap,
)


def neighbour_roughness(h):
    """Mean absolute height difference between 4-neighbours."""
    return 0.5 * (np.abs(np.diff(h, axis=0)).mean() + np.abs(np.diff(h, axis=1)).mean())


def laplacian_std(h):
    lap = h[1:-1, :-2] + h[1:-1, 2:] + h[:-2, 1:-1] + h[2:, 1:-1] - 4 * h[1:-1, 1:-1]
    return lap.std()


def test_two_power_plus_one():
    assert [n for n in range(40) if is_two_power_plus_one(n)] == [3, 5, 9, 17, 33]


def test_seeds_stay_exact_and_shape_grows():
    rng = np.random.default_rng(0)
    seeds = rng.uniform(-40, -10, (5, 9))
    out = diamond_square(seeds, 3, 2.0, 0.7, np.random.default_rng(1))
    assert out.shape == (4 * 8 + 1, 8 * 8 + 1)
    assert np.array_equal(out[::8, ::8], seeds)
    assert np.isfinite(out).all()


def test_no_noise_on_a_plane_interpolates_the_plane():
    gx, gy = np.meshgrid(np.arange(3.0), np.arange(3.0))
    out = diamond_square(2 * gx + 3 * gy, 2, 0.0, 0.5, np.random.default_rng(0))
    fx, fy = np.meshgrid(np.arange(9) / 4, np.arange(9) / 4)
    assert np.allclose(out, 2 * fx + 3 * fy)


def test_noise_bounded_by_amplitudes():
    seeds = np.zeros((2, 2))
    out = diamond_square(seeds, 4, 1.0, 0.5, np.random.default_rng(3))
    assert np.abs(out).max() <= 1 + 0.5 + 0.25 + 0.125 + 1e-12


def test_random_terrain_reproducible_per_seed_and_differs_across_seeds():
    a = random_terrain(65, 100, 100, 0.6, np.random.default_rng(42))
    b = random_terrain(65, 100, 100, 0.6, np.random.default_rng(42))
    c = random_terrain(65, 100, 100, 0.6, np.random.default_rng(43))
    assert np.array_equal(a.heights, b.heights)
    assert not np.allclose(a.heights, c.heights)
    assert a.shape == (65, 65) and a.size_x == 100 and a.size_y == 100


def test_random_terrain_around_depth_within_relief():
    t = random_terrain(129, 256, 256, 0.5, np.random.default_rng(5), depth=30, relief=20)
    # corners in -30 ± 10 and displacements summing below 10 * (1 + 1/2 + ...) = 20
    assert -60 < t.min_height and t.max_height < 0
    assert abs(t.heights.mean() + 30) < 10


@pytest.mark.parametrize("measure", [neighbour_roughness, laplacian_std])
def test_roughness_changes_measured_roughness_monotonically(measure):
    values = [0.3, 0.45, 0.6, 0.75, 0.9, 1.0]
    for seed in range(3):
        measured = [
            measure(random_terrain(129, 128, 128, r, np.random.default_rng(seed)).heights)
            for r in values
        ]
        assert all(np.diff(measured) > 0), measured


def test_random_terrain_needs_two_power_plus_one():
    with pytest.raises(TerrainError, match="2\\^k \\+ 1"):
        random_terrain(100, 10, 10, 0.5, np.random.default_rng(0))


def test_bad_roughness_rejected():
    with pytest.raises(TerrainError, match="roughness"):
        random_terrain(9, 10, 10, 1.5, np.random.default_rng(0))


def gray_map(tmp_path, width, height, name="seed.png", seed=0):
    gray = np.random.default_rng(seed).integers(100, 240, (height, width), dtype=np.uint8)
    path = tmp_path / name
    Image.fromarray(gray).save(path)
    return path, gray


def test_smoothed_map_keeps_seed_values_at_original_vertices(tmp_path):
    path, gray = gray_map(tmp_path, 9, 5)  # 9 wide, 5 high
    t = smoothed_heightmap(path, 320.0, 160.0, 2, 1.5, np.random.default_rng(0))
    assert t.shape == (17, 33)
    assert t.size_x == pytest.approx(320.0) and t.size_y == pytest.approx(160.0)
    # original pixel (row r from the top, column c) sits at vertex (row 4 * (4 - r), col 4 c)
    assert np.array_equal(t.heights[::4, ::4], (gray * 0.2 - 48.0)[::-1])
    x = 40.0 * np.arange(9)
    y = 40.0 * np.arange(5)
    gx, gy = np.meshgrid(x, y[::-1])
    assert np.array_equal(t.height_at(np.stack([gx, gy], -1)), gray * 0.2 - 48.0)
    # and noise really moved the new vertices
    plain = smoothed_heightmap(path, 320.0, 160.0, 2, 0.0, np.random.default_rng(0))
    assert not np.allclose(t.heights, plain.heights)


def test_smoothed_map_reproducible_per_seed(tmp_path):
    path, _ = gray_map(tmp_path, 5, 5)
    a = smoothed_heightmap(path, 64, 64, 3, 1.0, np.random.default_rng(9), roughness=0.8)
    b = smoothed_heightmap(path, 64, 64, 3, 1.0, np.random.default_rng(9), roughness=0.8)
    c = smoothed_heightmap(path, 64, 64, 3, 1.0, np.random.default_rng(10), roughness=0.8)
    assert np.array_equal(a.heights, b.heights) and not np.array_equal(a.heights, c.heights)


@pytest.mark.parametrize("width, height", [(8, 9), (9, 10), (6, 6), (2, 3)])
def test_smoothed_map_rejects_shapes_not_two_power_plus_one(tmp_path, width, height):
    path, _ = gray_map(tmp_path, width, height, name=f"bad_{width}x{height}.png")
    with pytest.raises(TerrainError) as info:
        smoothed_heightmap(path, 100, 100, 2, 1.0, np.random.default_rng(0))
    message = str(info.value)
    assert f"bad_{width}x{height}.png" in message
    assert f"{width} x {height}" in message
    assert "2^k + 1" in message and "65" in message


def test_smoothed_npy_seed(tmp_path):
    seeds = np.random.default_rng(1).uniform(-30, -10, (3, 5))
    np.save(tmp_path / "s.npy", seeds)
    t = smoothed_heightmap(tmp_path / "s.npy", 40, 20, 1, 0.5, np.random.default_rng(0))
    assert np.array_equal(t.heights[::2, ::2], seeds)
