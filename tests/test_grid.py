"""The spatial-hash grid finds exactly the brute-force neighbour sets."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph_core.sim import grid
from sph_core.sim.drivers import make_driver

from helpers import cloud_scene, random_state


def brute_force_sets(x, h):
    tree = cKDTree(x)
    pairs = tree.query_ball_point(x, r=h * (1 - 1e-12))
    return [np.array(sorted(set(p) - {i})) for i, p in enumerate(pairs)]


@pytest.mark.parametrize("hash", ["prime", "linear"])
@pytest.mark.parametrize("table_size", [0, 4, 1])
def test_grid_finds_same_neighbours_as_brute_force(hash, table_size):
    # a cloud around the origin (negative coordinates) and, with table_size 4 or 1,
    # a table so small that nearly every cell collides with others
    scene = cloud_scene(n=800, hash=hash, table_size=table_size)
    x, v = random_state(scene, seed=3)
    expected = brute_force_sets(x, scene.h)

    par = make_driver("numba-parallel", scene)
    par.set_state(x, v)
    par.state()
    got = par.neighbour_lists()
    assert all(np.array_equal(g, e) for g, e in zip(got, expected))

    ser = make_driver("numba-serial", scene)
    ser.set_state(x, v)
    ser.state()
    np.testing.assert_array_equal(ser.neighbour_counts(), [len(e) for e in expected])


def test_cell_coordinate_floors_negative_positions():
    assert grid.cell_coordinate(-0.5, 1.0) == -1
    assert grid.cell_coordinate(-1.0, 1.0) == -1
    assert grid.cell_coordinate(-1.01, 1.0) == -2
    assert grid.cell_coordinate(0.99, 1.0) == 0
    assert grid.cell_coordinate(2.5, 0.5) == 5


def test_keys_lie_in_table_for_negative_cells():
    for mask in (0, 3, 1023):
        for c in [(-5, -7, -1), (0, 0, 0), (123, -456, 789)]:
            assert 0 <= grid.prime_key(*c, mask) <= mask
            assert 0 <= grid.linear_key(*c, -10, -10, -10, 20, 20, mask) <= mask


def test_default_table_size_is_power_of_two_at_least_2n():
    for n in (1, 2, 3, 1000, 75000):
        t = grid.default_table_size(n)
        assert t >= 2 * n and t & (t - 1) == 0 and t < 4 * n + 2


def test_linear_key_is_consecutive_along_x():
    layout = grid.grid_layout((0, 0, 0), (10, 10, 10), 1.0)
    ox, oy, oz, nx, ny, _ = layout
    ids = [grid.cell_id(cx, 4, 5, ox, oy, oz, nx, ny) for cx in range(-1, 12)]
    assert np.all(np.diff(ids) == 1)
