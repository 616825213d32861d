"""Boundaries made of particles: dynamic boundary conditions (``boundary="dbc"``, fixed
wall particles with continuity density) and extrapolated walls (``boundary="adami"``,
the wall pressure extrapolated from the fluid).  Each driver against the brute-force
reference is in the registry's covering matrix (tests/test_model.py); here the options'
own properties: the walls never move and their density never falls below rho0, the
still tank stays hydrostatic, no fluid enters an obstacle, Adami's wall pressure
continues a hydrostatic column, and the refusals."""

import numpy as np
import pytest

from sph_core.sim import physics, reference
from sph_core.sim.drivers import make_driver
from sph_core.sim.scenes import dam_break, hydrostatic, thesis_cube
from sph_core.sim.walls import wall_particles

from helpers import rel_err

DBC = dict(boundary="dbc", density="continuity")
ADAMI = dict(boundary="adami", density="continuity")
PARTICLE_WALLS = ["dbc", "adami"]


def small_dbc_tank(**kw):
    """216 particles in a tight tank, Wendland kernel at h = 2 spacings, float64 (unless
    ``kw`` says otherwise)."""
    kw = {"precision": "f64", "spacing_factor": 0.5, "kernel": "wendland-c2", "jitter": 0.0, **DBC, **kw}
    scene = thesis_cube(216, **kw)
    return scene.replace(box_min=(1.25, 0.0, 1.25), box_max=(4.75, 6.0, 4.75))


@pytest.mark.parametrize("boundary", PARTICLE_WALLS)
def test_particle_walls_need_continuity_density_and_dbc_refuses_no_slip(boundary):
    with pytest.raises(ValueError, match=rf"boundary='{boundary}' needs density='continuity'"):
        thesis_cube(100, boundary=boundary)
    if boundary == "dbc":  # its walls are at rest in every term: a no-slip choice would change nothing
        needs = r"wall_slip='no-slip' needs boundary in \['mirror', 'mirror-hydrostatic', 'adami'\]"
        with pytest.raises(ValueError, match=needs):
            thesis_cube(100, wall_slip="no-slip", boundary=boundary, density="continuity")
    else:
        assert thesis_cube(100, wall_slip="no-slip", boundary=boundary, density="continuity").wall_slip == "no-slip"


def test_the_drivers_append_the_scene_wall_particles_and_count_them_apart():
    scene = small_dbc_tank()
    d = make_driver("numba-serial", scene)
    walls = wall_particles(scene)
    assert d.info()["n_fluid"] == scene.n and d.info()["n_wall"] == len(walls) > 0
    w = d.wall_state()
    assert np.array_equal(w.x, walls) and len(d.state().x) == scene.n
    # no walls for a boundary that is not made of particles
    plain = make_driver("numba-serial", thesis_cube(216))
    assert plain.info()["n_wall"] == 0 and len(plain.wall_state().x) == 0


def test_wall_density_is_hydrostatic_where_the_fluid_touches_and_rho0_elsewhere():
    scene = hydrostatic(1000, precision="f64", jitter=0.0, **DBC)
    x, _ = scene.initial_state()
    w = wall_particles(scene)
    rho = physics.wall_density(scene, x, w)
    g = abs(scene.gravity[1])
    surface = x[:, 1].max() + 0.5 * scene.spacing
    depth = np.maximum(surface - w[:, 1], 0.0)
    touched = np.min(np.linalg.norm(w[:, None, :] - x[None, ::7, :], axis=2), axis=1) < 0.5 * scene.h
    expected = scene.rho0 + scene.rho0 * g * depth / scene.k  # the linear EOS's inverse
    assert np.allclose(rho[touched], expected[touched], rtol=1e-12)
    assert touched.sum() > 100
    # the side walls above the water and the walls no fluid reaches stay at rho0
    assert np.all(rho[w[:, 1] > surface + scene.h] == scene.rho0)
    assert np.all(rho >= scene.rho0)


@pytest.mark.parametrize("boundary", PARTICLE_WALLS)
@pytest.mark.parametrize("driver", ["numba-serial", "numba-parallel"])
def test_walls_never_move_and_their_density_stays_at_or_above_rho0(driver, boundary):
    # the column falls onto the floor: the walls are pushed, never moved, and their
    # density (DBC: floored at rho0; Adami: the EOS's at a pressure floored at 0) rises
    # under the impact
    scene = small_dbc_tank(dt=0.002, boundary=boundary)
    d = make_driver(driver, scene)
    x0 = d.wall_state().x.copy()
    rho_start = d.wall_state().rho.copy()
    x, v = scene.initial_state()
    d.set_state(x + np.array([0.0, 0.5, 0.0]), v)  # dropped half a metre
    d.step(150)
    w = d.wall_state()
    assert np.array_equal(w.x, x0) and not w.v.any()
    assert np.all(w.rho >= scene.rho0)
    assert w.rho.max() > rho_start.max()
    assert np.all(np.isfinite(d.state().x))


@pytest.mark.parametrize("boundary", PARTICLE_WALLS)
def test_f32_drivers_match_the_reference_with_the_fluid_against_the_walls(boundary):
    scene = small_dbc_tank(precision="f32", boundary=boundary)
    x, _ = scene.initial_state()
    v = np.random.default_rng(4).normal(scale=0.5, size=x.shape)
    v[:, 1] -= 2.0  # onto the floor
    xa, va = reference.all_particles(x, v, scene)
    xr, vr, _, _, _, rho_r = reference.step_state(xa, va, scene)
    n = scene.n
    for name in ("numba-serial", "numba-parallel"):
        d = make_driver(name, scene)
        d.set_state(x, v)
        d.step(1)
        s, w = d.state(), d.wall_state()
        assert rel_err(s.x, xr[:n]) < 1e-4 and rel_err(s.v, vr[:n]) < 1e-4, name
        assert rel_err(w.rho, rho_r[n:]) < 1e-4, name


@pytest.mark.slow
@pytest.mark.parametrize("boundary", PARTICLE_WALLS)
def test_still_tank_with_particle_walls_meets_the_tank_tolerances(boundary):
    # the still tank's default model with particle walls for its mirror walls, to t = 2 s:
    # both tolerances of the report's cheapest-model table hold
    from analysis.accuracy import TOLERANCES
    from sph_core.study.sweep import compute_case

    case = {"sweep": "test", "scene": "hydrostatic", "driver": "numba-parallel", "t_end": 2.0}
    rec = compute_case({**case, "params": {"n": 1000, "boundary": boundary}})
    assert rec["status"] == "ok", rec
    m = rec["metrics"]
    for scene, key, tol, _what in TOLERANCES:
        if scene == "hydrostatic":
            assert m[key] <= tol, (key, m[key])
    assert m["height_m"] == pytest.approx(hydrostatic(1000).extra["depth"], rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("boundary", PARTICLE_WALLS)
def test_no_fluid_particle_enters_an_obstacle_in_the_dam_break(boundary):
    # the Martin & Moyce column surges into a box on the bed (full slab width, a high):
    # at every tenth step of the impact no fluid particle lies inside the box.  DBC holds
    # the fluid about a spacing off (its known gap): the box is its wall particles' lattice
    # cells.  Adami's walls hold the fluid where the lattice continues, half a spacing from
    # the face, and the impact presses a particle past the face, by how far depending on the
    # trajectory's last bits (0.08 to 0.31 spacing over seeds 0-3, before and after the
    # buffered force loop, measured): the box is shrunk by half a spacing, to the plane of
    # the outer wall layer, so entering means reaching the wall particles themselves
    a = 0.05715
    scene = dam_break(resolution=8, slab=4, boundary=boundary, density="continuity")
    box = ((2.0 * a, 0.0, 0.0), (2.5 * a, 0.5 * a, scene.box_max[2]))
    scene = scene.replace(obstacles=(box,))
    d = make_driver("numba-parallel", scene)
    margin = 0.0 if boundary == "dbc" else 0.5 * scene.spacing
    lo, hi = np.array(box[0]) + margin, np.array(box[1]) - margin
    lo[1] = box[0][1]  # the bed: no margin where the box stands on the floor
    hit = 0
    reached = False
    while d.time < 0.18:  # the front reaches the box at ~0.09 s and climbs it
        d.step(10)
        x = d.state().x
        inside = np.all((x > lo) & (x < hi), axis=1)
        hit = max(hit, int(inside.sum()))
        reached |= bool(np.any(x[:, 0] > lo[0] - scene.h))
    assert reached, "the surge never reached the obstacle"
    assert hit == 0
    assert np.all(d.wall_state().rho >= scene.rho0)


def test_every_eos_inverse_gives_back_its_pressure():
    # eos_density (the wall density of extrapolated walls) inverts eos_pressure wherever
    # the EOS is one-to-one (the clamped EOS above rho0)
    from sph_core.sim import model
    from sph_core.sim.model import eos

    for name, opt in eos.OPTIONS.items():
        scene = hydrostatic(1000, eos=name)
        P = physics.step_params(scene, np.float64)
        rho = scene.rho0 * np.linspace(1.0 if name == "clamped" else 0.97, 1.05, 9)
        f = {n: model.copy_function(opt.bind[n], {"sqrt": np.sqrt}) for n in ("eos_pressure", "eos_density")}
        assert np.allclose(f["eos_density"](f["eos_pressure"](rho, P), P), rho, rtol=1e-12, atol=0), name
        # the host's hydrostatic start: p above the EOS's pressure at rho0 (a background too)
        p = np.linspace(0.0, 0.04, 5) * scene.rho0 * scene.k
        got = f["eos_pressure"](physics.density_at_pressure(scene, p), P) - f["eos_pressure"](scene.rho0, P)
        assert np.allclose(got, p, rtol=1e-9, atol=1e-9 * scene.rho0 * scene.k), name


def _extrapolated_at_rest(scene):
    """(fluid x, every particle's x, rho, p) of the scene's starting state at rest, the
    walls extrapolated by the reference."""
    x, _ = scene.initial_state()
    xa, _ = reference.all_particles(x, np.zeros_like(x), scene)
    rho_all = reference.initial_density_all(xa, scene)
    return (x, xa, *reference.extrapolate_walls(xa, rho_all, reference.pressure(rho_all, scene), scene))


def test_adami_wall_pressure_continues_the_hydrostatic_column():
    # at rest (hydrostatic start, no jitter) the floor's wall particles under the water
    # extrapolate p = rho0 g d, d their depth below the surface, within 0.2 %: the
    # gravity term carries the fluid's pressure across the wall layers; above the water
    # the walls are dry (p = 0, rho = rho0)
    scene = hydrostatic(1000, precision="f64", jitter=0.0, **ADAMI)
    x, xa, rho, p = _extrapolated_at_rest(scene)
    n = scene.n
    w, p_w = xa[n:], p[n:]
    surface = x[:, 1].max() + 0.5 * scene.spacing
    lo, hi = x.min(axis=0), x.max(axis=0)
    under = (w[:, 1] < lo[1]) & np.all((w[:, [0, 2]] >= lo[[0, 2]]) & (w[:, [0, 2]] <= hi[[0, 2]]), axis=1)
    expected = scene.rho0 * abs(scene.gravity[1]) * (surface - w[:, 1])
    assert under.sum() > 100
    assert np.max(np.abs(p_w[under] / expected[under] - 1.0)) < 2e-3
    dry = w[:, 1] > surface + scene.h
    assert dry.sum() > 100 and np.all(p_w[dry] == 0) and np.all(rho[n:][dry] == scene.rho0)
    # in a driver (jittered: on the exact lattice some fluid particles sit at r = h from
    # a wall particle, where its Shepard ratio jumps from 0 with the last bit of r)
    scene = hydrostatic(1000, precision="f64", **ADAMI)
    _, _, rho, p = _extrapolated_at_rest(scene)
    walls = make_driver("numba-parallel", scene).wall_state()
    assert rel_err(walls.p, p[n:]) < 1e-12 and rel_err(walls.rho, rho[n:]) < 1e-12


def _velocity_after_one_step(driver, scene, x, u):
    """Every fluid particle's velocity after one step from x at the uniform velocity u."""
    d = make_driver(driver, scene)
    d.set_state(x, np.broadcast_to(u, x.shape).copy())
    d.step(1)
    assert not d.wall_state().v.any()  # the kick put the walls back at rest
    return d.state().v


@pytest.mark.parametrize("driver", ["numba-serial", "numba-parallel"])
def test_adami_no_slip_walls_double_the_wall_drag_on_a_uniform_flow(driver):
    # A uniform flow u along the floor of a still tank (Laplacian viscosity): the fluid's
    # own viscous terms vanish (v_b - v_a = 0), so the walls' alone change the velocity.
    # A wall at rest pulls with fv (0 - u); Adami's no-slip ghost moves at -u (the
    # Shepard average of a uniform field), pulling with fv (-u - u): twice as hard, per
    # particle.  The pressure terms are the same in both and cancel against u = 0.
    u = np.array([0.3, 0.0, -0.2])
    free = small_dbc_tank(boundary="adami", dt=0.001)
    slip = free.replace(wall_slip="no-slip")
    x, _ = free.initial_state()
    xa, va = reference.all_particles(x, np.broadcast_to(u, x.shape), slip)
    ghost = reference.viscous_velocities(xa, va, slip)[free.n :]
    wet = np.linalg.norm(xa[free.n :, None, :] - x[None, :, :], axis=2).min(axis=1) < free.h
    assert wet.sum() > 100 and (~wet).sum() > 100
    assert np.allclose(ghost[wet], -u, rtol=0, atol=1e-12) and not ghost[~wet].any()
    rest = _velocity_after_one_step(driver, free, x, 0.0 * u)
    drag_free = _velocity_after_one_step(driver, free, x, u) - u - rest
    drag_slip = _velocity_after_one_step(driver, slip, x, u) - u - rest
    near = np.linalg.norm(drag_free, axis=1) > 1e-6  # the fluid within h of a wall
    assert near.sum() > 50
    assert np.all(drag_free[near] @ u < 0)  # a drag: against the flow
    assert rel_err(drag_slip, 2.0 * drag_free) < 1e-9


@pytest.mark.parametrize(("name", "skin"), [("numba-serial", 0.0), ("numba-parallel", 0.0), ("numba-parallel", 0.2)])
@pytest.mark.parametrize("boundary", PARTICLE_WALLS)
def test_reading_the_state_between_steps_changes_no_bit_of_the_run(name, skin, boundary):
    """A state read between steps (the probes' every millisecond) evaluates only what it
    returns (a carried density: its pressure alone): a run read every few steps ends bit
    for bit where an unread one does, and each pressure read is the one the step's own
    grid and density pass give at that state."""
    from sph_core.sim.drivers.base import in_particle_order

    scene = small_dbc_tank(dt=0.002, boundary=boundary, precision="f32")
    scene = scene.replace(skin=skin * scene.h)

    def run(read: bool):
        d = make_driver(name, scene)
        x, v = scene.initial_state()
        d.set_state(x + np.array([0.0, 0.5, 0.0]), v)  # dropped: the walls are hit
        for k in range(60):
            d.step(1)
            if read and k % 3 == 0:
                fluid, walls = d.states()
                p_read = np.concatenate([fluid.p, walls.p])
                if k in (30, 57):  # what the step's own passes give there
                    d._grid()
                    d._density()
                    (p_pass,) = in_particle_order(d.ids, d.p)
                    np.testing.assert_array_equal(p_read, p_pass)
        return d.states()

    read, unread = run(True), run(False)
    for a, b in zip(read, unread):
        for field in ("x", "v", "rho", "p"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert np.abs(read[1].p).max() > 0  # the walls were pushed
