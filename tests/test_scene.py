"""Scene validation, JSON round trip, and the thesis cube's layout."""

import json
import math

import numpy as np
import pytest

from sph_core.sim.scene import Scene
from sph_core.sim.scenes import make_scene, thesis_cube


def test_json_round_trip_is_exact():
    scene = thesis_cube(1234, seed=9, precision="f64", hash="linear")
    again = Scene.from_json(scene.to_json())
    assert again == scene
    keys = json.loads(scene.to_json())
    for k in (
        "n",
        "h",
        "mass",
        "rho0",
        "k",
        "mu",
        "dt",
        "gravity",
        "box_min",
        "box_max",
        "box_velocity",
        "damping",
        "offset",
        "spacing_factor",
        "jitter",
        "seed",
        "precision",
    ):
        assert k in keys
    assert len(keys["gravity"]) == 3


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("n", 0, "n must be >= 1, got 0"),
        ("h", 0.0, "h must be > 0, got 0.0"),
        ("h", -1.0, "h must be > 0, got -1.0"),
        ("dt", 0.0, "dt must be > 0, got 0.0"),
        ("dt", float("nan"), "dt must be finite, got nan"),
        ("k", float("inf"), "k must be finite, got inf"),
        ("mass", -2.0, "mass must be > 0"),
        ("mu", -1.0, "mu must be >= 0"),
        ("damping", 1.5, "damping must be in"),
        ("precision", "f16", "precision must be one of"),
        ("hash", "xor", "hash must be one of"),
        ("table_size", 3, "table_size must be a power of two"),
        ("gravity", (0.0, 1.0), "gravity must have 3 components"),
        ("box_min", (0.0, float("nan"), 0.0), "box_min must be finite"),
        ("jitter", 0.6, "jitter must be in"),
        ("seed", -1, "seed must be >= 0"),
    ],
)
def test_bad_fields_raise_value_error_naming_them(field, value, match):
    base = thesis_cube(100).to_dict()
    base[field] = value
    with pytest.raises(ValueError, match=match.replace("(", r"\(").replace("[", r"\[")):
        Scene.from_dict(base)


def test_block_that_does_not_fit_the_box_is_rejected():
    d = thesis_cube(1000).to_dict()
    d["box_max"] = [d["box_max"][0], 2.0, d["box_max"][2]]
    with pytest.raises(ValueError, match="does not fit the box"):
        Scene.from_dict(d)


def test_unknown_and_missing_keys_are_reported():
    d = thesis_cube(10).to_dict()
    with pytest.raises(ValueError, match="unknown scene keys"):
        Scene.from_dict({**d, "colour": "blue"})
    d.pop("h")
    with pytest.raises(ValueError, match="missing scene keys"):
        Scene.from_dict(d)


def test_unknown_scene_name():
    with pytest.raises(ValueError, match="unknown scene 'pond'"):
        make_scene("pond", 10)


@pytest.mark.parametrize("n", [1, 7, 1000, 1001, 75000])
def test_thesis_cube_layout(n):
    scene = thesis_cube(n)
    m = math.ceil(n ** (1 / 3) - 1e-9)
    assert scene.block_counts == (m, m, m)
    x, v = scene.initial_state()
    assert x.shape == (n, 3) and np.all(v == 0)
    assert np.all(x >= scene.box_min) and np.all(x <= scene.box_max)
    # centred in x and z, resting on the floor
    centre = 0.5 * (np.array(scene.box_min) + np.array(scene.box_max))
    if n >= m * m:
        assert abs(x[:, 0].min() + x[:, 0].max() - 2 * centre[0]) < 0.1 * scene.spacing
    assert x[:, 1].min() < scene.box_min[1] + scene.spacing
    # nearest-neighbour spacing 0.95 h (jitter 1%)
    if n > 1:
        from scipy.spatial import cKDTree

        d, _ = cKDTree(x).query(x, k=2)
        assert np.median(d[:, 1]) == pytest.approx(0.95 * scene.h, rel=0.03)


def test_initial_state_is_seeded():
    a, _ = thesis_cube(500, seed=1).initial_state()
    b, _ = thesis_cube(500, seed=1).initial_state()
    c, _ = thesis_cube(500, seed=2).initial_state()
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_mirror_walls_need_a_static_box_at_least_2h_wide():
    from sph_core.sim.scenes import hydrostatic

    with pytest.raises(ValueError, match="at least 2 h"):
        hydrostatic(8, h=1.0, spacing_factor=0.95)  # a 2-particle-wide tank: 1.9 m < 2 h
    with pytest.raises(ValueError, match="static box"):
        thesis_cube(100, boundary="mirror", box_velocity=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="boundary must be one of"):
        thesis_cube(100, boundary="ghosts")


# ---------------------------------------------------------------- obstacles
@pytest.fixture
def particle_boundary(monkeypatch):
    """A boundary option made of particles (flag PARTICLE_WALLS), as DBC will be: the one
    kind that may hold obstacles.  Removed from the registry after the test."""
    from sph_core.sim import model
    from sph_core.sim.model import Option, boundary

    option = Option(
        "test: walls made of particles",
        flags=dict(MIRROR=0, HYDRO_GHOST=0, PARTICLE_WALLS=1),
        bind=dict(ghost_state=boundary.same_state),
    )
    monkeypatch.setitem(model.CONCEPTS["boundary"].options, "test-particles", option)
    return "test-particles"


# thesis_cube(8, box_factor=4): a 7.6 x 3.8 x 7.6 m box; the block's cells x, z in
# [2.85, 4.75], y in [0, 1.9]
CORNER = [[0.0, 0.0, 0.0], [1.9, 2.85, 1.9]]


def test_obstacles_round_trip_through_json(particle_boundary):
    scene = thesis_cube(8, box_factor=4.0, boundary=particle_boundary).replace(
        obstacles=(CORNER, [[5.0, 0.0, 5.0], [6.0, 3.8, 7.6]])
    )
    assert scene.obstacles == (((0.0, 0.0, 0.0), (1.9, 2.85, 1.9)), ((5.0, 0.0, 5.0), (6.0, 3.8, 7.6)))
    assert all(isinstance(c, float) for box in scene.obstacles for corner in box for c in corner)
    assert json.loads(scene.to_json())["obstacles"] == [CORNER, [[5.0, 0.0, 5.0], [6.0, 3.8, 7.6]]]
    assert Scene.from_json(scene.to_json()) == scene
    # none by default, and a scene's JSON without the key (an older record) reads as none
    d = thesis_cube(8).to_dict()
    assert d.pop("obstacles") == []
    assert Scene.from_dict(d).obstacles == ()


@pytest.mark.parametrize(
    "value,match",
    [
        ("box", "obstacles must be a list of boxes"),
        ([[0.0, 0.0, 0.0]], r"obstacles\[0\] must be a box"),
        ([[[0, 0, 0], [1, 1]]], r"obstacles\[0\] max corner must have 3 components, got \[1, 1\]"),
        ([[[0, 0, 0], [1, 1, "1"]]], r"obstacles\[0\] max corner must be a 3-vector of numbers, got \[1, 1, '1'\]"),
        ([[[0, 0, True], [1, 1, 1]]], r"obstacles\[0\] min corner must be a 3-vector of numbers"),
        ([[[0, 0, 0], [1, float("inf"), 1]]], r"obstacles\[0\] max corner must be finite"),
        (
            [CORNER, [[1, 1, 1], [1, 2, 2]]],
            r"obstacles\[1\] must have min < max on every axis, got \[\[1.0, 1.0, 1.0\]",
        ),
        (
            [[[0, 0, 0], [1, 4.0, 1]]],
            r"obstacles\[0\] \[\[0.0, 0.0, 0.0\], \[1.0, 4.0, 1.0\]\] is not inside the container",
        ),
        ([[[-0.1, 0, 0], [1, 1, 1]]], r"obstacles\[0\] .* is not inside the container .* on axis 0"),
        ([[[2.0, 0, 2.0], [3.0, 1.0, 3.0]]], r"obstacles\[0\] .* overlaps the initial fluid block"),
        ([[[2.0, 1.8, 2.0], [3.0, 3.0, 3.0]]], r"overlaps the initial fluid block"),
    ],
)
def test_bad_obstacles_raise_value_error_naming_them(particle_boundary, value, match):
    d = thesis_cube(8, box_factor=4.0, boundary=particle_boundary).to_dict()
    d["obstacles"] = value
    with pytest.raises(ValueError, match=match):
        Scene.from_dict(d)


def test_an_obstacle_may_touch_the_fluid_block_and_the_walls(particle_boundary):
    # resting on the floor and against a wall, touching the block's cells at x = 2.85
    scene = thesis_cube(8, box_factor=4.0, boundary=particle_boundary).replace(
        obstacles=([[0.0, 0.0, 0.0], [2.85, 1.9, 7.6]], [[2.85, 1.9, 2.85], [4.75, 3.8, 4.75]])
    )
    assert len(scene.obstacles) == 2


@pytest.mark.parametrize("boundary", ["collide", "mirror", "mirror-hydrostatic"])
def test_obstacles_need_a_boundary_made_of_particles(boundary):
    from sph_core.sim import model

    assert not model.CONCEPTS["boundary"].options[boundary].flags["PARTICLE_WALLS"]
    with pytest.raises(ValueError) as err:
        thesis_cube(8, box_factor=4.0, boundary=boundary).replace(obstacles=(CORNER,))
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith("obstacles (1 box) need a boundary made of particles")
    assert f"boundary={boundary!r} cannot hold them" in message


@pytest.mark.parametrize("factor", [0.01, 0.03])
def test_a_support_radius_larger_than_the_container_is_refused(factor):
    from sph_core.sim.scenes import spheric_test2, thesis_cube

    with pytest.raises(ValueError, match=r"h = .* is larger than the container, 1 m across on axis 1"):
        spheric_test2(dx=0.1, spacing_factor=factor)
    with pytest.raises(ValueError, match="the support radius must fit the domain"):
        thesis_cube(1000, spacing_factor=factor)
    # at the bound and inside it, as before
    assert spheric_test2(dx=0.1, spacing_factor=0.1).h == pytest.approx(1.0)
    assert thesis_cube(1000, spacing_factor=0.3).h == 1.0
