"""numba-parallel's Verlet list (``Scene.skin``): pairs within h + skin, rebuilt only when a
particle has moved more than skin / 2 since the last build; the same physics as a new list
every step (skin 0) up to summation order."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph_core.sim.drivers import make_driver
from sph_core.sim.scenes import dam_break, spheric_test2, thesis_cube

from helpers import cloud_scene, random_state, rel_err


def brute_force_sets(x, h):
    tree = cKDTree(x)
    pairs = tree.query_ball_point(x, r=h * (1 - 1e-12))
    return [np.array(sorted(set(p) - {i})) for i, p in enumerate(pairs)]


def test_skin_is_validated_and_off_by_default():
    scene = thesis_cube(100)
    assert scene.skin == 0.0
    assert spheric_test2(dx=0.1).skin == pytest.approx(0.2 * spheric_test2(dx=0.1).h)  # its own default
    assert spheric_test2(dx=0.1, skin=0.0).skin == 0.0
    with pytest.raises(ValueError, match="skin must be >= 0, got -0.5"):
        scene.replace(skin=-0.5)
    with pytest.raises(ValueError, match="skin must be a number"):
        scene.replace(skin="wide")
    assert make_driver("numba-parallel", scene).info()["skin"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize(
    "make, steps",
    [
        # mirror walls (their ghost walks read the last build's grid), ~24 neighbours
        (lambda: dam_break(resolution=10, precision="f64"), 20),
        # collide walls, the thesis lattice falling onto the floor (0.5 g t^2 > skin / 2)
        (lambda: thesis_cube(2000, precision="f64"), 40),
        # DBC wall particles and a box obstacle (continuity, diffusion, adaptive dt): its own skin
        (lambda: spheric_test2(dx=0.1, precision="f64"), 60),
    ],
    ids=["dam-break", "thesis-cube", "spheric-test2"],
)
def test_skin_gives_the_same_trajectory_as_a_new_list_every_step(make, steps):
    scene = make().replace(skin=0.0)
    ref = make_driver("numba-parallel", scene)
    ver = make_driver("numba-parallel", scene.replace(skin=0.2 * scene.h))
    ref.step(steps)
    ver.step(steps)
    rebuilds = ver.info()["list_rebuilds"]
    assert ref.info()["list_rebuilds"] == steps
    (a, wa), (b, wb) = ref.states(), ver.states()
    for field in ("x", "v", "rho", "p"):  # f64: summation order only
        assert rel_err(getattr(b, field), getattr(a, field)) < 1e-9, field
        if len(wa.x) and field != "v":  # wall particles: fixed, their density by continuity
            assert rel_err(getattr(wb, field), getattr(wa, field)) < 1e-9, field
    assert ver.neighbours_mean() == ref.neighbours_mean()
    assert 1 <= rebuilds < steps


def test_rebuilds_are_fewer_than_steps_but_follow_the_movement():
    scene = cloud_scene(n=800, gravity=(0.0, 0.0, 0.0), k=10.0, mu=1.0)  # soft: the velocities rule
    x, v = random_state(scene, seed=5, speed=2.0)
    drv = make_driver("numba-parallel", scene.replace(skin=0.3))
    drv.set_state(x, v)  # |v| ~ 3.5 m/s, dt 5 ms: skin / 2 = 0.15 m in ~10 steps for the fastest
    drv.step(1)
    assert drv.info()["list_rebuilds"] == 1
    drv.step(39)
    rebuilds = drv.info()["list_rebuilds"]
    assert 2 <= rebuilds < 40
    still = make_driver("numba-parallel", scene.replace(skin=0.3))
    still.set_state(x, 0.01 * v)  # no gravity, nearly at rest
    still.step(5)
    assert still.info()["list_rebuilds"] <= 2


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_the_list_between_rebuilds_holds_every_neighbour_of_a_fresh_search(precision):
    scene = cloud_scene(n=800, precision=precision, gravity=(0.0, 0.0, 0.0), hash="linear", k=10.0, mu=1.0)
    x, v = random_state(scene, seed=9, speed=1.0)
    drv = make_driver("numba-parallel", scene.replace(skin=0.4))
    drv.set_state(x, v)
    checked = 0
    for _ in range(30):
        drv.step(1)
        before = drv.list_rebuilds
        drv._grid()  # the next step's grid stage: a rebuild only if one is due
        if drv.list_rebuilds != before or np.array_equal(drv.x, drv.x_built):
            continue  # just rebuilt: nothing to check between rebuilds
        checked += 1
        drv._density()
        xs = np.empty_like(drv.x)
        xs[drv.ids] = drv.x  # particle order
        expected = brute_force_sets(xs.astype(np.float64), scene.h)
        got = drv.neighbour_lists()
        assert all(np.array_equal(g, e) for g, e in zip(got, expected))
        counts = np.empty_like(drv.near_count)
        counts[drv.ids] = drv.near_count
        np.testing.assert_array_equal(counts, [len(e) for e in expected])
    assert checked >= 5


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_the_list_built_cell_by_cell_holds_the_pairs_within_the_reach(precision):
    # with linear keys and cells of the reach crowded enough, the Verlet list is built by the
    # search cell by cell at the reach: a cluster of 1,100 particles in one cell (more
    # candidates than SEARCH_CAP: walked key by key), cells with one particle, and the
    # grid's edge, all against a k-d tree at the reach (bounds widened by f32 round-off)
    scene = cloud_scene(n=1500, precision=precision, hash="linear", box=(-6.0, 6.0)).replace(skin=0.4)
    x, v = random_state(scene, seed=21)
    x[:1100] = np.random.default_rng(22).uniform(0.2, 1.0, size=(1100, 3))
    drv = make_driver("numba-parallel", scene)
    assert drv.list_by_cell and drv.info()["search"] == "verlet, built cell by cell"
    drv.set_state(x, v)
    drv._grid()
    reach = float(drv.R.h)
    xp = x.astype(scene.dtype).astype(np.float64)
    inner = brute_force_sets(xp, reach * (1 - 1e-5))
    outer = brute_force_sets(xp, reach * (1 + 1e-5))
    for s in range(scene.n):
        got = set(drv.ids[drv.nbr[s, : drv.nbr_count[s]]].tolist())
        i = drv.ids[s]
        assert set(inner[i].tolist()) <= got <= set(outer[i].tolist()), i
    counts = np.bincount(np.unique(drv.cells, return_counts=True)[1])
    assert counts[1] > 0 and counts.size > 1100  # lone particles and the cluster's cell
    # prime keys, and mirror walls (whose ghost walks need the grid's cells), build particle by particle
    for other in (thesis_cube(500, hash="prime"), dam_break(resolution=8, hash="linear", boundary="mirror")):
        drv = make_driver("numba-parallel", other.replace(skin=0.2 * other.h))
        assert drv.info()["search"] == "verlet, built particle by particle"


def test_a_skin_widens_the_key_table_to_the_lists_grid_within_a_bound():
    # linear keys with a skin: the table becomes the Verlet list's grid (a power of 2) where
    # the scene's is smaller, up to LIST_TABLE_PER_PARTICLE cells per particle
    from sph_core.sim.drivers.numba_lists import LIST_TABLE_PER_PARTICLE

    scene = thesis_cube(10000, hash="linear")
    plain = make_driver("numba-parallel", scene)
    wide = make_driver("numba-parallel", scene.replace(skin=0.4 * scene.h))
    assert plain.table_size == scene.table_size < wide.table_size == wide.info()["table_size"]
    assert wide.table_size & (wide.table_size - 1) == 0 and wide.mask == wide.table_size - 1
    assert wide.list_keys_used <= wide.table_size < 2 * wide.list_keys_used
    assert wide.info()["search"] == "verlet, built cell by cell"
    # a few particles in a large box: too many cells per particle, so the scene's table
    far = cloud_scene(n=100, hash="linear", box=(-50.0, 50.0)).replace(skin=0.4)
    drv = make_driver("numba-parallel", far)
    assert drv.table_size == far.table_size and drv.info()["search"] == "verlet, built particle by particle"
    assert (100.0 / 1.4) ** 3 > LIST_TABLE_PER_PARTICLE * 100
