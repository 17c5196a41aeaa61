"""terrain_from_config: the [terrain] scenario table for every kind, and its errors."""

import numpy as np
import pytest
from PIL import Image

from shoal.errors import ScenarioError, TerrainError
from shoal.rng import stream
from shoal.world.terrain import terrain_from_config

WHERE = "scenarios/x.toml: terrain"


def build(table, tmp_path=None, rng=None):
    return terrain_from_config(table, where=WHERE, base_dir=tmp_path or ".", rng=rng)


def png(tmp_path, gray, name="map.png"):
    Image.fromarray(np.asarray(gray, dtype=np.uint8)).save(tmp_path / name)
    return name


def test_empty_table_is_a_flat_default():
    t = build({})
    assert t.size_x == 256.0 and t.size_y == 256.0
    assert np.all(t.heights == -30.0)


def test_flat_with_origin_and_resolution():
    t = build({"kind": "flat", "depth": 12.5, "size": [40, 20], "origin": [-20, -10],
               "resolution": [5, 3]})  # fmt: skip
    assert t.shape == (3, 5) and t.bounds == pytest.approx((-20, -10, 20, 10))
    assert np.all(t.heights == -12.5)


def test_heightmap_relative_to_base_dir(tmp_path):
    name = png(tmp_path, [[0, 240, 255], [240, 240, 240]])
    t = build({"kind": "heightmap", "path": name, "size": [100, 50]}, tmp_path)
    assert t.heights[1].tolist() == pytest.approx([-48.0, 0.0, 3.0])
    assert t.size_x == 100 and t.size_y == 50
    t = build({"kind": "heightmap", "path": name, "scale": 0.1, "offset": -30,
               "resolution": [5, 3]}, tmp_path)  # fmt: skip
    assert t.shape == (3, 5) and t.heights[2, 0] == pytest.approx(-30.0)


def test_smoothed_from_table_keeps_seeds_and_uses_rng(tmp_path):
    gray = np.random.default_rng(0).integers(0, 256, (5, 5))
    name = png(tmp_path, gray)
    table = {"kind": "smoothed", "path": name, "size": [64, 64], "levels": 3, "noise": 2.0,
             "roughness": 0.7}  # fmt: skip
    a = build(table, tmp_path, rng=np.random.default_rng(1))
    b = build(table, tmp_path, rng=np.random.default_rng(1))
    assert a.shape == (33, 33) and np.array_equal(a.heights, b.heights)
    assert np.array_equal(a.heights[::8, ::8], (gray * 0.2 - 48)[::-1])


def test_random_reproducible_and_seed_key_overrides_rng():
    table = {"kind": "random", "size": [100, 100], "resolution": 33, "roughness": 0.6}
    a = build(table, rng=np.random.default_rng(5))
    b = build(table, rng=np.random.default_rng(5))
    c = build(table, rng=np.random.default_rng(6))
    assert np.array_equal(a.heights, b.heights) and not np.array_equal(a.heights, c.heights)
    fixed = {**table, "seed": 11}
    d = build(fixed, rng=np.random.default_rng(1))
    e = build(fixed, rng=np.random.default_rng(2))
    assert np.array_equal(d.heights, e.heights)
    from shoal.world.terrain import random_terrain

    want = random_terrain(33, 100, 100, 0.6, stream(11, "terrain"))
    assert np.array_equal(d.heights, want.heights)


def test_npy_with_spacing_or_size(tmp_path):
    heights = np.linspace(-40, -10, 12).reshape(3, 4)
    np.save(tmp_path / "h.npy", heights)
    t = build({"kind": "npy", "path": "h.npy", "spacing": [2.0, 3.0]}, tmp_path)
    assert np.array_equal(t.heights, heights) and t.size_x == 6.0 and t.size_y == 6.0
    t = build({"kind": "npy", "path": "h.npy", "size": [30, 20]}, tmp_path)
    assert t.spacing == pytest.approx((10.0, 10.0))


@pytest.mark.parametrize(
    "table, key, problem",
    [
        ({"kind": "lava"}, "kind", "expected one of"),
        ({"kind": "flat", "levels": 3}, "levels", "unknown key"),
        ({"kind": "flat", "size": [10]}, "size", "expected [x, y]"),
        ({"kind": "flat", "size": [10, -1]}, "size", "positive"),
        ({"kind": "flat", "depth": "deep"}, "depth", "expected a number"),
        ({"kind": "flat", "depth": -3}, "depth", ">= 0"),
        ({"kind": "random", "roughness": 2.0, "seed": 1}, "roughness", "<= 1"),
        ({"kind": "random", "resolution": 100, "seed": 1}, "resolution", "2^k + 1"),
        ({"kind": "random"}, "seed", "give a seed"),
        ({"kind": "heightmap"}, "path", "expected a file path"),
        ({"kind": "smoothed", "path": "m.png", "levels": 1.5}, "levels", "integer"),
        ({"kind": "flat", "origin": [0, float("nan")]}, "origin", "finite"),
    ],
)
def test_bad_values_name_the_key(table, key, problem):
    with pytest.raises(ScenarioError) as info:
        build(table)
    assert info.value.where == f"{WHERE}.{key}"
    assert problem in info.value.problem


def test_file_problems_name_the_table_and_the_file(tmp_path):
    with pytest.raises(TerrainError) as info:
        build({"kind": "heightmap", "path": "missing.png"}, tmp_path)
    assert WHERE in str(info.value) and "missing.png" in str(info.value)
    name = png(tmp_path, np.zeros((6, 8)), "wrong.png")
    with pytest.raises(TerrainError, match=r"wrong\.png.*8 x 6"):
        build({"kind": "smoothed", "path": name}, tmp_path, rng=np.random.default_rng(0))
    bad = np.zeros((3, 3))
    bad[0, 0] = np.nan
    np.save(tmp_path / "nan.npy", bad)
    with pytest.raises(TerrainError, match=r"nan\.npy.*NaN"):
        build({"kind": "npy", "path": "nan.npy"}, tmp_path)


def test_committed_reef_map_is_reproducible_and_usable():
    from pathlib import Path

    import shoal.scenarios
    from shoal.scenarios.make_reef import reef_gray

    folder = Path(shoal.scenarios.__file__).parent
    gray = np.asarray(Image.open(folder / "reef.png"))
    assert gray.shape == (65, 65) and np.array_equal(gray, reef_gray())
    assert gray.max() < 240  # entirely below sea level
    # the worked example of docs/terrain.md
    table = {"kind": "smoothed", "path": "reef.png", "size": [256.0, 256.0],
             "origin": [0.0, 0.0], "levels": 2, "noise": 0.8, "roughness": 0.55, "seed": 7}
    t = terrain_from_config(table, where="reef.toml: terrain", base_dir=folder, rng=None)
    assert t.shape == (257, 257) and t.spacing == (1.0, 1.0)
    assert np.array_equal(t.heights[::4, ::4], (gray * 0.2 - 48.0)[::-1])
    assert t.max_height < 0
