"""Every driver step equals the brute-force reference; the drivers agree; physics invariants."""

import numpy as np
import pytest

from sph_core.sim import reference
from sph_core.sim.diagnostics import divergence
from sph_core.sim.drivers import make_driver
from sph_core.sim.scenes import thesis_cube

from helpers import cloud_scene, random_state, rel_err

CPU_DRIVERS = ["numba-serial", "numba-parallel"]
# float64: the only differences are summation order (~1e-15); 1e-9 leaves room
# for cancellation in p = k (rho - rho0).  float32: eps = 6e-8, a few hundred ulps.
TOL = {"f64": 1e-9, "f32": 1e-4}


def one_step(name, scene, x, v):
    d = make_driver(name, scene)
    d.set_state(x, v)
    d.step(1)
    return d.state()


@pytest.mark.parametrize("precision", ["f64", "f32"])
@pytest.mark.parametrize("hash", ["prime", "linear"])
@pytest.mark.parametrize("name", CPU_DRIVERS)
def test_one_step_matches_reference(name, hash, precision):
    scene = thesis_cube(1000, precision=precision, hash=hash, spacing_factor=0.6)
    x, _ = scene.initial_state()
    v = np.random.default_rng(7).normal(scale=0.5, size=x.shape)
    xr, vr, _, _, _ = reference.step(x, v, scene)
    rho_r, p_r = reference.density(xr, scene)
    s = one_step(name, scene, x, v)
    tol = TOL[precision]
    assert rel_err(s.x, xr) < tol
    assert rel_err(s.v, vr) < tol
    assert rel_err(s.rho, rho_r) < tol
    assert rel_err(s.p, p_r) < tol
    assert s.x.dtype == scene.dtype


def test_one_step_matches_reference_with_collisions():
    # particles moving fast towards the walls: the collision branch is exercised
    scene = cloud_scene(n=600, box=(-2.0, 2.0))
    x, v = random_state(scene, seed=5, speed=20.0, margin=0.01)
    xr, vr, _, _, _ = reference.step(x, v, scene)
    for name in CPU_DRIVERS:
        s = one_step(name, scene, x, v)
        assert rel_err(s.x, xr) < 1e-9 and rel_err(s.v, vr) < 1e-9


def test_drivers_agree_after_many_steps():
    scene = thesis_cube(1000, precision="f64", spacing_factor=0.6)
    states = []
    for name in CPU_DRIVERS:
        d = make_driver(name, scene)
        d.step(20)
        states.append(d.state())
    # 20 steps amplify round-off a little (chaotic, but not yet at this horizon)
    assert rel_err(states[0].x, states[1].x) < 1e-9
    assert rel_err(states[0].rho, states[1].rho) < 1e-9


@pytest.mark.parametrize("name", CPU_DRIVERS)
def test_internal_forces_conserve_linear_momentum(name):
    # no gravity, no wall contact: sum_a m a_a = 0 for the symmetric pressure
    # and the viscosity terms, so total momentum is unchanged by a step
    scene = cloud_scene(n=1000, gravity=(0.0, 0.0, 0.0), box=(-20.0, 20.0))
    x, v = random_state(scene, seed=11, speed=0.5)
    x = x * 0.12  # a dense blob near the origin, far from the walls
    s = one_step(name, scene, x, v)
    a_ref = reference.accelerations(x, v, *reference.density(x, scene), scene)
    scale = scene.dt * np.abs(a_ref).sum(axis=0)  # what one step could change
    dp = np.abs(s.v.sum(axis=0) - v.sum(axis=0))
    assert np.all(scale > 0)
    assert np.all(dp < 1e-10 * scale)


@pytest.mark.parametrize("name", CPU_DRIVERS)
def test_same_seed_same_result(name):
    runs = []
    for seed in (4, 4, 5):
        d = make_driver(name, thesis_cube(800, seed=seed))
        d.step(30)
        runs.append(d.state())
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    np.testing.assert_array_equal(runs[0].v, runs[1].v)
    assert not np.array_equal(runs[0].x, runs[2].x)


def test_coincident_particles_give_finite_forces():
    scene = cloud_scene(n=50, precision="f64")
    x, v = random_state(scene, seed=2)
    x[1] = x[0]  # a coincident pair: r = 0 must contribute nothing, not NaN
    for name in CPU_DRIVERS:
        s = one_step(name, scene, x, v)
        assert np.all(np.isfinite(s.x)) and np.all(np.isfinite(s.v))


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_crowded_coincident_particles_match_the_reference(precision):
    # ~60 neighbours each: numba-parallel's buffered force loop (its padding and the
    # coincident pair selected away) against the brute-force reference
    from sph_core.sim.drivers.numba_lists import FORCES_BUFFERED

    scene = cloud_scene(n=400, box=(-1.5, 1.5), precision=precision)
    x, v = random_state(scene, seed=4)
    x[1] = x[0]
    x[7] = x[3]
    xr, vr, _, _, _ = reference.step(x, v, scene)
    d = make_driver("numba-parallel", scene)
    d.set_state(x, v)
    d.step(1)
    assert min(len(n) for n in d.neighbour_lists()) >= FORCES_BUFFERED
    s = d.state()
    assert rel_err(s.x, xr) < TOL[precision] and rel_err(s.v, vr) < TOL[precision]


def test_default_thesis_scene_is_stable_for_500_steps():
    scene = thesis_cube(5000)
    d = make_driver("numba-parallel", scene)
    x0, _ = scene.initial_state()
    for _ in range(10):
        d.step(50)
        s = d.state()
        assert divergence(s, scene) is None, f"step {d.steps_done}: {divergence(s, scene)}"
    # no explosive start and no collapse: densities stay in a band around rho0
    assert 0.9 < s.rho.mean() / scene.rho0 < 1.2
    assert s.rho.max() / scene.rho0 < 2.0


@pytest.mark.slow
@pytest.mark.parametrize("name", CPU_DRIVERS)
@pytest.mark.parametrize(
    "variant",
    [
        dict(dt_mode="adaptive", dt=0.005),
        dict(gravity_ramp_s=0.5),
        dict(boundary="mirror", gravity_ramp_s=0.5),
    ],
)
def test_model_variants_match_reference(name, variant):
    # the adaptive time step and the gravity ramp (the mirror walls see the ramped
    # gravity too) take the same path through every driver as through the reference;
    # the model's options are checked in tests/test_model.py
    scene = thesis_cube(1000, precision="f64", spacing_factor=0.6, **variant)
    x, _ = scene.initial_state()
    v = np.random.default_rng(9).normal(scale=0.5, size=x.shape)
    d = make_driver(name, scene)
    d.set_state(x, v)
    d.time = 0.2
    d.step(1)
    s = d.state()
    xr, vr, _, _, dt = reference.step(x, v, scene, t=0.2)
    assert d.last_dt == pytest.approx(dt, rel=1e-12)
    if variant.get("dt_mode") == "adaptive":
        assert dt < scene.dt  # the bounds bite at this stiffness
    assert rel_err(s.x, xr) < 1e-9 and rel_err(s.v, vr) < 1e-9


def test_numba_cache_folder_follows_the_physics_source_and_the_model():
    # Numba keys its cache on a function's own file; ours adds physics.py, grid.py and the
    # model registry, and one subfolder per model (the kernels are compiled per model), so
    # an edited formula or another model can never be served from a stale kernel
    import numba

    from sph_core.sim import model
    from sph_core.sim.drivers import numba_build

    folder = numba_build._cache_dir()
    assert "numba-" in folder
    thesis = numba_build.build(model.resolve(thesis_cube(100)))
    other = numba_build.build(model.resolve(thesis_cube(100, kernel="wendland-c2")))
    assert thesis.serial_density._cache._cache_path.startswith(folder)
    assert thesis.cache_dir != other.cache_dir
    assert numba.config.CACHE_DIR != folder  # the user's setting is left as it was


@pytest.mark.slow
def test_compiled_kernels_do_not_depend_on_what_the_cache_holds(tmp_path):
    # Formulas are inlined at Numba's IR level.  Without that, a kernel compiled while
    # its callees came from the cache (filled by another driver in another process)
    # was different machine code from one compiled with them, and the trajectories
    # differed in the last bit and then chaotically.  And numba-parallel's fastmath
    # leaves out reassociation: Numba optimises a parallel kernel loaded from its cache
    # otherwise than one it has just compiled, and with reassociation allowed the two
    # summed Fourtakas's diffusion (rho_a - rho_b - rho0 g.r / c0^2, a difference of
    # nearly equal terms at rest) in different orders: DBC walls' densities differed in
    # the last bit after one step between a cold and a warm cache.
    import os
    import subprocess
    import sys

    def run(driver, cache, scene="thesis_cube(800)", steps=200):
        code = (
            "from sph_core.sim.scenes import thesis_cube, hydrostatic\n"
            "from sph_core.sim.drivers import make_driver\n"
            f"d = make_driver('{driver}', {scene}); d.step({steps})\n"
            "s = d.state()\n"
            "print(repr(float(s.v.astype(float).sum())), repr(float(s.rho.astype(float).sum())))\n"
        )
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout

    run("numba-serial", tmp_path / "a")  # fills cache a with the shared formulas
    after_other = run("numba-parallel", tmp_path / "a")
    fresh = run("numba-parallel", tmp_path / "b")
    warm = run("numba-parallel", tmp_path / "b")
    assert after_other == fresh == warm
    walls = "hydrostatic(1000, boundary='dbc')"  # continuity density + Fourtakas diffusion
    assert run("numba-parallel", tmp_path / "c", walls, 20) == run("numba-parallel", tmp_path / "c", walls, 20)


@pytest.mark.parametrize("name", CPU_DRIVERS)
def test_mirror_walls_continue_the_lattice_into_the_walls(name):
    # The tank's lattice lies half a spacing from the walls, so its mirror images are
    # the lattice continued: every particle away from the free surface then has the
    # infinite-lattice density rho0 (the mass is calibrated on it), corners included.
    # With collisions only, the layer at a wall misses a fifth of its kernel.
    from sph_core.sim.scenes import hydrostatic
    from sph_core.study.ladder import HYDRO_FOOT

    for boundary, wall_ratio in (("mirror", 1.0), ("collide", None)):
        scene = hydrostatic(1000, **{**HYDRO_FOOT, "boundary": boundary}, jitter=0.0, precision="f64")
        s = make_driver(name, scene).state()
        below = s.x[:, 1] < s.x[:, 1].max() - scene.h  # farther than h from the surface
        ratio = s.rho[below] / scene.rho0
        if wall_ratio:
            np.testing.assert_allclose(ratio, wall_ratio, rtol=1e-12)
        else:
            assert ratio.min() < 0.6  # the corners: three walls cut the kernel


def test_thesis_preset_is_bit_identical_to_the_code_before_the_model_registry():
    # tests/data: numba-serial (strict IEEE order, one thread), thesis cube N = 1000, seed 0,
    # f32, 40 steps, saved by `run` at commit 5e2f68a, the last before the model registry
    from pathlib import Path

    golden = np.load(Path(__file__).parent / "data" / "thesis_cube_1000_40steps_numba_serial.npz")
    d = make_driver("numba-serial", thesis_cube(1000))
    d.step(40)
    s = d.state()
    for key in ("x", "v", "rho", "p"):
        np.testing.assert_array_equal(getattr(s, key), golden[key], err_msg=key)
