"""Height maps from images and .npy files: DISCOVERY's mapping, stretching, and bad files."""

import numpy as np
import pytest
from PIL import Image

from shoal.errors import TerrainError
from shoal.world.terrain import load_heightmap, load_npy, read_gray, resample


def save(tmp_path, array, name="map.png"):
    path = tmp_path / name
    Image.fromarray(np.asarray(array)).save(path)
    return path


def test_discovery_mapping_0_240_255(tmp_path):
    path = save(tmp_path, np.array([[0, 240, 255], [120, 240, 10]], dtype=np.uint8))
    t = load_heightmap(path, 200.0, 100.0)
    # top image row is the north edge (row j = 1)
    assert t.heights[1].tolist() == pytest.approx([-48.0, 0.0, 3.0])
    assert t.heights[0].tolist() == pytest.approx([120 * 0.2 - 48, 0.0, 10 * 0.2 - 48])


def test_scale_and_offset_configurable(tmp_path):
    path = save(tmp_path, np.array([[0, 100], [200, 255]], dtype=np.uint8))
    t = load_heightmap(path, 10.0, 10.0, scale=0.5, offset=-100.0)
    assert sorted(t.heights.ravel().tolist()) == pytest.approx([-100.0, -50.0, 0.0, 27.5])


def test_non_square_image_stretched_to_world_size(tmp_path):
    rng = np.random.default_rng(0)
    gray = rng.integers(0, 256, (5, 17), dtype=np.uint8)  # 17 wide, 5 high
    t = load_heightmap(save(tmp_path, gray), 400.0, 300.0)
    assert t.shape == (5, 17)
    assert t.size_x == pytest.approx(400.0) and t.size_y == pytest.approx(300.0)
    assert t.spacing == pytest.approx((25.0, 75.0))
    # the image's top-left pixel is the north-west vertex
    assert t.height_at([[0.0, 300.0]])[0] == pytest.approx(gray[0, 0] * 0.2 - 48)
    assert t.height_at([[400.0, 0.0]])[0] == pytest.approx(gray[-1, -1] * 0.2 - 48)


def test_rgb_and_rgba_use_their_gray_value(tmp_path):
    rgb = np.zeros((3, 4, 3), dtype=np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 200, 100, 50
    rgb[0, 0] = (240, 240, 240)
    want = Image.fromarray(rgb).convert("L")
    gray = read_gray(save(tmp_path, rgb, "rgb.png"))
    assert np.array_equal(gray, np.asarray(want, dtype=float))
    assert gray[0, 0] == 240.0  # a gray pixel in an RGB image keeps its value
    rgba = np.concatenate([rgb, np.full((3, 4, 1), 7, np.uint8)], axis=2)
    assert np.array_equal(read_gray(save(tmp_path, rgba, "rgba.png")), gray)
    t = load_heightmap(tmp_path / "rgb.png", 30.0, 20.0)
    assert t.heights[-1, 0] == pytest.approx(0.0)


def test_sixteen_bit_images_keep_precision(tmp_path):
    values = np.array([[0, 65535], [61680, 32768]], dtype=np.uint16)  # 61680 = 240 * 257
    path = save(tmp_path, values, "deep.png")
    assert Image.open(path).mode.startswith("I")
    t = load_heightmap(path, 10.0, 10.0)
    assert t.heights[1].tolist() == pytest.approx([-48.0, 3.0])
    assert t.heights[0].tolist() == pytest.approx([0.0, 32768 / 257 * 0.2 - 48])


def test_missing_and_unreadable_files_name_the_file(tmp_path):
    with pytest.raises(TerrainError, match="not found") as info:
        load_heightmap(tmp_path / "nope.png", 10, 10)
    assert "nope.png" in str(info.value)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"definitely not a png")
    with pytest.raises(TerrainError, match="junk.png"):
        load_heightmap(junk, 10, 10)


def test_one_pixel_wide_map_rejected(tmp_path):
    path = save(tmp_path, np.zeros((4, 1), np.uint8), "thin.png")
    with pytest.raises(TerrainError, match="thin.png.*at least 2 x 2"):
        load_heightmap(path, 10, 10)


def test_npy_loader_keeps_metres_and_rows_south_first(tmp_path):
    heights = np.arange(12, dtype=float).reshape(3, 4) - 30
    np.save(tmp_path / "h.npy", heights)
    t = load_npy(tmp_path / "h.npy", size_x=30.0, size_y=20.0)
    assert np.array_equal(t.heights, heights)
    assert t.spacing == pytest.approx((10.0, 10.0))
    assert t.height_at([[0.0, 0.0]])[0] == heights[0, 0]
    t = load_npy(tmp_path / "h.npy", spacing=(2.0, 5.0), scale=2.0, offset=1.0)
    assert np.array_equal(t.heights, heights * 2 + 1) and t.size_x == 6.0


def test_npy_with_nan_names_the_file(tmp_path):
    heights = np.full((3, 3), -10.0)
    heights[1, 2] = np.nan
    np.save(tmp_path / "holes.npy", heights)
    with pytest.raises(TerrainError, match=r"holes\.npy.*NaN.*row 1, column 2"):
        load_npy(tmp_path / "holes.npy")


def test_npy_wrong_shape_and_garbage(tmp_path):
    np.save(tmp_path / "cube.npy", np.zeros((2, 2, 2)))
    with pytest.raises(TerrainError, match=r"cube\.npy.*2-D"):
        load_npy(tmp_path / "cube.npy")
    (tmp_path / "bad.npy").write_bytes(b"garbage")
    with pytest.raises(TerrainError, match=r"bad\.npy"):
        load_npy(tmp_path / "bad.npy")


def test_resample_keeps_extent_and_plane():
    from shoal.world.terrain import Terrain

    gx, gy = np.meshgrid(np.arange(5.0), np.arange(3.0))
    t = Terrain(2 * gx - gy - 10, spacing=(10.0, 20.0))
    r = resample(t, 9, 7)
    assert r.shape == (7, 9) and r.size_x == t.size_x and r.size_y == t.size_y
    vx, vy, vz = r.vertex_positions().T
    assert np.allclose(vz, 2 * vx / 10 - vy / 20 - 10)
