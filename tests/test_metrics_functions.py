"""Closed forms of the analyzer's pure metric functions."""

import math

import numpy as np
import pytest

from shoal.analyzer import functions as fn


@pytest.mark.parametrize("k", [1, 2, 3, 4, 7, 16, 100])
def test_entropy_of_uniform_over_k_states_is_log2_k(k):
    assert fn.shannon_entropy(np.full(k, 3)) == pytest.approx(math.log2(k))
    labels = [f"s{i}" for i in range(k)] * 5
    assert fn.label_entropy(labels) == pytest.approx(math.log2(k))


def test_entropy_of_one_state_is_zero():
    assert fn.shannon_entropy([10]) == 0.0
    assert fn.label_entropy(["hold"] * 11) == 0.0
    assert fn.shannon_entropy([0, 7, 0]) == 0.0


def test_entropy_of_empty_is_zero_and_zero_counts_ignored():
    assert fn.shannon_entropy([]) == 0.0
    assert fn.label_entropy([]) == 0.0
    assert fn.shannon_entropy([1, 0, 1, 0]) == pytest.approx(1.0)


def test_entropy_of_a_skewed_distribution():
    p = np.array([0.5, 0.25, 0.25])
    assert fn.shannon_entropy(p * 8) == pytest.approx(1.5)


def test_label_entropy_with_mixed_types_counts_by_equality():
    assert fn.label_entropy(np.array(["a", 1, "b", "a"], dtype=object)) == pytest.approx(1.5)


def test_binning_by_width_and_origin():
    assert fn.bin_values([0.0, 0.99, 1.0, -0.1, 2.5], width=1.0).tolist() == [0, 0, 1, -1, 2]
    assert fn.bin_values([0.4, 0.6], width=1.0, origin=0.5).tolist() == [-1, 0]
    with pytest.raises(ValueError):
        fn.bin_values([1.0], width=0.0)


def test_binning_by_edges():
    assert fn.bin_values([-5, 0, 4.9, 5, 11], edges=[0, 5, 10]).tolist() == [0, 1, 1, 2, 3]


def test_binned_continuous_entropy():
    values = [0.1, 0.2, 1.1, 1.3, 2.5, 2.6, 3.9, 3.0]  # two per unit bin over 4 bins
    assert fn.label_entropy(fn.bin_values(values, width=1.0)) == pytest.approx(2.0)


def test_spatial_entropy_on_a_grid():
    origin, size = (0.0, 0.0), (4.0, 4.0)
    centres = np.array([[i + 0.5, j + 0.5] for i in range(4) for j in range(4)])
    assert fn.spatial_entropy(centres, origin, size, (4, 4)) == pytest.approx(4.0)
    assert fn.spatial_entropy(centres, origin, size, (2, 2)) == pytest.approx(2.0)
    assert fn.spatial_entropy(centres[:1].repeat(5, 0), origin, size, (4, 4)) == 0.0


def test_grid_counts_clamp_outside_points_into_edge_cells():
    counts = fn.grid_counts([[-10.0, -10.0], [99.0, 99.0], [1.0, 3.0]], (0, 0), (4, 4), (2, 2))
    assert counts.tolist() == [1, 1, 0, 1]  # (0,0), (0,1) [x=1,y=3], (1,1)
    assert fn.grid_counts(np.zeros((0, 2)), (0, 0), (4, 4), (2, 2)).tolist() == [0, 0, 0, 0]


def test_spatial_entropy_in_three_dimensions():
    pts = np.array([[0.5, 0.5, -0.5], [0.5, 0.5, -1.5]])
    assert fn.spatial_entropy(pts, (0, 0, -2), (2, 2, 2), (2, 2, 2)) == pytest.approx(1.0)


def test_range_ratio_on_hand_made_positions():
    leader = np.array([10.0, 10.0, -5.0])
    followers = np.array([[20.0, 10.0, -5.0],    # 10 m east
                          [10.0, 15.0, -5.0],    # 5 m north
                          [13.0, 14.0, -5.0],    # 3-4-5: 5 m
                          [10.0, 10.0, -25.0]])  # 20 m below
    ratios = fn.range_ratios(followers, leader, 10.0)
    assert ratios.tolist() == pytest.approx([1.0, 0.5, 0.5, 2.0])
    per_agent = fn.range_ratios(followers, leader, [10.0, 5.0, 2.5, 40.0])
    assert per_agent.tolist() == pytest.approx([1.0, 1.0, 2.0, 0.5])


def test_range_ratio_against_each_followers_own_leader():
    f = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    leaders = np.array([[3.0, 4.0, 0.0], [100.0, 0.0, 6.0]])
    assert fn.range_ratios(f, leaders, [5.0, 3.0]).tolist() == pytest.approx([1.0, 2.0])


def test_nearest_leader():
    j, d = fn.nearest([[0.0, 0.0, 0.0], [9.0, 0.0, 0.0]], [[10.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert j.tolist() == [1, 0]
    assert d.tolist() == pytest.approx([1.0, 1.0])


def test_connectivity_of_hand_made_graphs():
    # two triangles and an isolated node: 3 components, largest 3 of 7
    src = [0, 1, 2, 3, 4, 5]
    dst = [1, 2, 0, 4, 5, 3]
    count, frac = fn.connectivity(7, src, dst)
    assert count == 3
    assert frac == pytest.approx(3 / 7)
    count, sizes = fn.components(7, src, dst)
    assert sizes.tolist() == [3, 3, 1]


def test_connectivity_of_a_path_is_one_component_and_direction_does_not_matter():
    assert fn.connectivity(5, [0, 2, 2, 4], [1, 1, 3, 3]) == (1, 1.0)


def test_connectivity_with_no_links_is_all_singletons():
    count, frac = fn.connectivity(4, [], [])
    assert (count, frac) == (4, 0.25)


def test_connectivity_restricted_to_alive_nodes_drops_their_edges():
    alive = np.array([True, False, True, True])
    # 0-1-2 is a path only through dead node 1; 2-3 link remains
    count, frac = fn.connectivity(4, [0, 1, 2], [1, 2, 3], alive)
    assert count == 2
    assert frac == pytest.approx(2 / 3)
    assert fn.connectivity(4, [0], [1], np.zeros(4, dtype=bool)) == (0, 0.0)


def test_connectivity_ignores_out_of_range_ids():
    assert fn.connectivity(3, [0, 7, -1], [1, 0, 2], None) == (2, pytest.approx(2 / 3))


def test_compiled_kernels_equal_the_numpy_forms_to_the_bit():
    from shoal.analyzer import kernels

    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(1, 40))
        pos = rng.normal(0.0, 50.0, (n, 3))
        alive = rng.random(n) < 0.8
        cells = tuple(int(c) for c in rng.integers(1, 9, int(rng.integers(2, 4))))
        origin, size = np.array([-60.0, -40.0, -30.0]), np.array([120.0, 90.0, 30.0])
        d = len(cells)
        want = fn.grid_counts(pos[alive][:, :d], origin[:d], size[:d], cells)
        got = kernels.grid_counts(pos, origin, size, np.array(cells, np.int64), alive)
        assert got.tolist() == want.tolist()
        ids = rng.permutation(n)
        leaders, followers = np.sort(ids[: max(1, n // 4)]), np.sort(ids[max(1, n // 4):])
        specified = rng.uniform(1.0, 30.0, followers.size)
        specified[rng.random(followers.size) < 0.1] = np.nan
        ratios, dist = kernels.nearest_ratios(pos, alive, followers, leaders, specified)
        lead = leaders[alive[leaders]]
        live = alive[followers] & np.isfinite(specified)
        want_r = np.full(followers.size, np.nan)
        want_d = np.full(followers.size, np.inf)
        if lead.size and live.any():
            j, dd = fn.nearest(pos[followers[live]], pos[lead])
            want_r[live] = fn.range_ratios(pos[followers[live]], pos[lead][j], specified[live])
            want_d[live] = dd
        np.testing.assert_array_equal(ratios, want_r)
        np.testing.assert_array_equal(dist, want_d)
