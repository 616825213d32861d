"""The spatial-hash grid finds exactly the brute-force neighbour sets."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph_core.sim import grid, reference
from sph_core.sim.drivers import make_driver, numba_lists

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


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_the_cell_by_cell_search_matches_brute_force_in_crowded_and_sparse_cells(precision):
    # numba-parallel with linear keys searches cell by cell (candidates copied once per
    # cell, 8 at a time, and masked 64 at a time in vector instructions of the precision's
    # width): a cluster of 1,100 particles in one cell overflows its candidate buffers
    # (SEARCH_CAP, so those cells walk key by key), and 400 more spread over the box
    # fill cells of every count around the copy's threshold (SEARCH_SHARED)
    scene = cloud_scene(n=1500, hash="linear", precision=precision)
    x, v = random_state(scene, seed=11)
    rng = np.random.default_rng(12)
    x[:1100] = rng.uniform(0.3, 0.7, size=(1100, 3))
    x = x.astype(scene.dtype).astype(np.float64)  # the positions the driver holds
    assert 1100 > numba_lists.SEARCH_CAP
    par = make_driver("numba-parallel", scene)
    assert par.by_cell
    par.set_state(x, v)
    s = par.state()
    got = par.neighbour_lists()
    expected = brute_force_sets(x, scene.h)
    assert all(np.array_equal(g, e) for g, e in zip(got, expected))
    rho, _ = reference.density(x, scene)
    np.testing.assert_allclose(s.rho, rho, rtol=1e-12 if precision == "f64" else 1e-5)  # f32: ~1,100 terms
    counts = np.bincount(np.unique(par.cells, return_counts=True)[1])
    assert counts[1 : numba_lists.SEARCH_SHARED].sum() > 0 and counts[numba_lists.SEARCH_SHARED :].sum() > 1


@pytest.mark.parametrize("beyond", [False, True])
def test_counting_sort_is_a_stable_sort_by_key(beyond):
    # numba-parallel's counting sort sums only the keys below `used` (a linear grid's
    # cells); a key at or above it (a particle outside the grid) sorts the whole table
    table, used = 64, 40
    rng = np.random.default_rng(5)
    keys = rng.integers(0, used, size=500)
    if beyond:
        keys[[3, 250]] = [used, table - 1]
    kern = make_driver("numba-parallel", cloud_scene(n=100)).kern
    start = np.full(table + 1, -7, np.int64)  # stale entries from an earlier sort
    perm, fill = np.zeros(keys.size, np.int64), np.zeros(table, np.int64)
    kern.counting_sort(keys, start, perm, fill, used)
    np.testing.assert_array_equal(perm, np.argsort(keys, kind="stable"))
    np.testing.assert_array_equal(start, np.concatenate([[0], np.cumsum(np.bincount(keys, minlength=table))]))


def test_the_search_vector_helpers_copy_mask_and_number_lanes():
    # the search's LLVM vector intrinsics against NumPy, at an offset that is not a
    # multiple of the vector's width; a copy between two dtypes is refused when compiled
    import numba

    @numba.njit
    def helpers(src, dst, idx, limit):
        numba_lists._copy8(src, np.uint64(3), dst, np.uint64(5))
        numba_lists._iota8(np.int64(40), idx, np.uint64(2))
        return numba_lists._below64(src, np.uint64(1), limit)

    src = np.arange(80, dtype=np.float32)[::-1].copy()
    dst, idx = np.zeros(16, np.float32), np.zeros(12, np.int32)
    mask = helpers(src, dst, idx, np.float32(40.5))
    np.testing.assert_array_equal(dst[5:13], src[3:11])
    assert not dst[:5].any() and not dst[13:].any()
    np.testing.assert_array_equal(idx, [0, 0, *range(40, 48), 0, 0])
    expected = sum(1 << lane for lane in range(64) if src[1 + lane] < 40.5)
    assert mask == expected and 0 < expected < 2**64 - 1

    @numba.njit
    def mixed(src, dst):
        numba_lists._copy8(src, np.uint64(0), dst, np.uint64(0))

    with pytest.raises(numba.core.errors.TypingError, match="_copy8 copies between arrays of one dtype"):
        mixed(src, np.zeros(8, np.float64))
