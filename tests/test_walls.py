"""Wall particles (sph_core.sim.walls): the container's layers and the obstacles, on the
fluid's lattice, against hand counts and the geometry they must cover."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph_core.sim import model
from sph_core.sim.model import Option, boundary
from sph_core.sim.scenes import dam_break, hydrostatic, thesis_cube
from sph_core.sim.walls import container_particles, default_layers, obstacle_particles, wall_particles


@pytest.fixture
def particle_boundary(monkeypatch):
    """A boundary option made of particles (flag PARTICLE_WALLS), as DBC will be: only it
    lets a Scene hold obstacles.  Removed from the registry after the test."""
    option = Option(
        "test: walls made of particles",
        flags=dict(MIRROR=0, HYDRO_GHOST=0, PARTICLE_WALLS=1),
        bind=dict(ghost_state=boundary.same_state),
    )
    monkeypatch.setitem(model.CONCEPTS["boundary"].options, "test-particles", option)
    return "test-particles"


def small_tank():
    """thesis_cube(8): 2 x 2 x 2 particles at 0.95 m in a 3.8 m box, i.e. 4 x 4 x 4 cells
    of dx = 0.95 m; h = 1 m, so ceil(h / dx) = 2 layers."""
    return thesis_cube(8)


def test_wall_count_of_a_small_tank_matches_a_hand_count():
    scene = small_tank()
    assert scene.spacing == pytest.approx(0.95) and scene.box_max == pytest.approx((3.8, 3.8, 3.8))
    # open top: the floor, 2 layers of (4 + 2 + 2)^2 = 64 sites; each of the 4 rows of
    # cells up the side walls, a ring of 8^2 - 4^2 = 48 sites
    assert len(wall_particles(scene)) == 2 * 64 + 4 * 48 == 320
    # closed: the lid adds what the floor has
    assert len(wall_particles(scene, open_top=False)) == 320 + 128
    # one layer: floor 6^2, rings 6^2 - 4^2 = 20
    assert len(wall_particles(scene, layers=1)) == 36 + 4 * 20


def test_the_layers_default_to_the_support_over_dx():
    scene = small_tank()  # h = 1 m: the support radius (every kernel is zero at r >= h)
    for dx, layers in ((0.95, 2), (0.5, 2), (0.3, 4), (1.0, 1), (0.25, 4)):
        assert default_layers(scene, dx) == layers == math.ceil(scene.h / dx - 1e-9)
        w = wall_particles(scene, dx)
        below = np.unique(np.round(w[w[:, 1] < scene.box_min[1], 1] / dx, 6))
        assert len(below) == layers, (dx, below)
    assert default_layers(hydrostatic(1000), hydrostatic(1000).spacing) == 3  # h = 3 spacings


@pytest.mark.parametrize("make", [lambda: hydrostatic(1000), lambda: dam_break(resolution=4), small_tank])
def test_walls_continue_the_fluid_lattice_a_spacing_from_the_fluid(make):
    scene = make()
    w = wall_particles(scene)
    x, _ = scene.initial_state()
    dx = scene.spacing
    # the fluid's sites and the walls are one lattice: wall - block_min is a whole number of dx
    steps = (w - np.asarray(scene.block_min)) / dx
    assert np.allclose(steps, np.round(steps), atol=1e-6)
    # the first layer dx/2 outside the plane, the fluid dx/2 inside: a spacing apart (jitter 1 %)
    d, _ = cKDTree(w).query(x)
    assert d.min() >= 0.5 * dx
    if scene.name != "thesis-cube":  # these rest against the walls
        assert d.min() == pytest.approx(dx, rel=0.03)


def test_every_wall_is_covered_by_its_layers():
    scene = hydrostatic(1000)
    dx, layers = scene.spacing, default_layers(scene, scene.spacing)
    lo, hi = np.asarray(scene.box_min), np.asarray(scene.box_max)
    for open_top in (True, False):
        w = container_particles(scene, dx, open_top=open_top)
        # none inside the container
        assert not np.any(np.all((w > lo) & (w < hi), axis=1))
        # a point anywhere in the wall region (within layers * dx outside a wall) has a wall
        # particle within its lattice cell's half-diagonal, so within dx
        rng = np.random.default_rng(0)
        top = hi[1] + (0.0 if open_top else layers * dx)
        p = rng.uniform(lo - layers * dx, [hi[0] + layers * dx, top, hi[2] + layers * dx], size=(20000, 3))
        p = p[~np.all((p >= lo) & (p <= hi), axis=1)]
        d, _ = cKDTree(w).query(p)
        assert d.max() <= 0.5 * math.sqrt(3) * dx * (1 + 1e-9)
        # and on a row of sites out through each wall, a particle at each of the layers' depths
        tree = cKDTree(w)
        site = lo + 2.5 * dx
        walls = [(a, s) for a in range(3) for s in (-1, 1) if open_top is False or (a, s) != (1, 1)]
        for axis, side in walls:
            plane = hi[axis] if side > 0 else lo[axis]
            for depth in np.arange(layers) + 0.5:
                q = site.copy()
                q[axis] = plane + side * depth * dx
                d, _ = tree.query(q)
                assert d < 1e-9, (axis, side, depth)
        if open_top:  # no lid: nothing above the container
            assert w[:, 1].max() < hi[1]


def test_an_obstacle_is_filled_solid(particle_boundary):
    # thesis_cube(8) at box_factor 4: 8 x 4 x 8 cells of 0.95 m; the block's cells span
    # x, z in [2.85, 4.75], y in [0, 1.9]; an obstacle in the corner, 2 x 3 x 2 cells
    dx = 0.95
    box = ((0.0, 0.0, 0.0), (2 * dx, 3 * dx, 2 * dx))
    scene = thesis_cube(8, box_factor=4.0, boundary=particle_boundary).replace(obstacles=(box,))
    o = obstacle_particles(scene, dx)
    expect = [((i + 0.5) * dx, (j + 0.5) * dx, (k + 0.5) * dx) for i in range(2) for j in range(3) for k in range(2)]
    assert sorted(map(tuple, np.round(o, 9))) == sorted(tuple(np.round(e, 9)) for e in expect)
    # every lattice site inside the box is taken, none outside it
    assert np.all((o > box[0]) & (o < box[1]))
    walls = wall_particles(scene)
    assert len(walls) == len(container_particles(scene, dx)) + 12
    # its faces a half spacing in; the fluid a spacing from it at least (half from the face)
    x, _ = scene.initial_state()
    assert cKDTree(o).query(x)[0].min() >= 0.5 * dx
    # two overlapping boxes: each site once
    twice = scene.replace(obstacles=(box, ((dx, 0.0, 0.0), (3 * dx, dx, dx))))
    assert len(obstacle_particles(twice, dx)) == 12 + 1


def test_an_obstacle_thinner_than_half_a_spacing_is_refused(particle_boundary):
    scene = thesis_cube(8, box_factor=4.0, boundary=particle_boundary).replace(
        obstacles=(((0.1, 0.0, 0.0), (0.4, 1.0, 1.0)),)
    )
    with pytest.raises(ValueError, match=r"obstacles\[0\] .* thinner than half the spacing"):
        wall_particles(scene)


@pytest.mark.parametrize(
    "dx,layers,match", [(0.0, None, "dx must be"), (0.5, 0, "layers must be"), (0.5, 1.5, "layers")]
)
def test_bad_arguments_are_refused(dx, layers, match):
    with pytest.raises(ValueError, match=match):
        wall_particles(small_tank(), dx, layers)
