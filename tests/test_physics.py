"""The kernels and pair terms of physics.py against analytic and numerical facts."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import integrate

from sph_core.sim import physics


@pytest.mark.parametrize("h", [0.05, 1.0, 3.0])
def test_poly6_integrates_to_one(h):
    # int_0^h 4 pi r^2 W(r) dr = 1: the normalisation of Eq. 20
    P = SimpleNamespace(h=h, h2=h * h, w_c=physics.poly6_coefficient(h))
    total, _ = integrate.quad(lambda r: 4 * math.pi * r * r * physics.poly6(r * r, P), 0, h)
    assert total == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("h", [0.1, 1.0])
def test_spiky_integrates_to_one(h):
    c = physics.spiky_coefficient(h)
    total, _ = integrate.quad(lambda r: 4 * math.pi * r * r * physics.spiky(r, h, c), 0, h)
    assert total == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("h", [0.1, 1.0])
def test_spiky_gradient_matches_finite_difference(h):
    # grad W(r_ab) = g * r_ab; compare each component with a central difference of W(|r|)
    rng = np.random.default_rng(0)
    cw, cg = physics.spiky_coefficient(h), physics.spiky_gradient_coefficient(h)
    P = SimpleNamespace(h=h, h2=h * h, grad_c=cg)
    eps = 1e-6 * h
    for _ in range(50):
        r_vec = rng.normal(size=3)
        r_vec *= rng.uniform(0.05, 0.95) * h / np.linalg.norm(r_vec)
        r = np.linalg.norm(r_vec)
        analytic = physics.spiky_gradient(r, r * r, P) * r_vec
        fd = np.array(
            [
                (
                    physics.spiky(np.linalg.norm(r_vec + eps * e), h, cw)
                    - physics.spiky(np.linalg.norm(r_vec - eps * e), h, cw)
                )
                / (2 * eps)
                for e in np.eye(3)
            ]
        )
        # central differences are O(eps^2); 1e-6 relative is far above round-off here
        np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-9 * abs(cg) * h**2)


def test_viscosity_laplacian_is_non_negative_on_support():
    h = 0.7
    r = np.linspace(0, h, 1001)
    lap = physics.viscosity_laplacian(r, SimpleNamespace(h=h, visc_c=physics.viscosity_laplacian_coefficient(h)))
    assert np.all(lap >= 0)
    assert lap[-1] == 0 and lap[0] > 0


def test_pressure_is_linear_eos():
    free = SimpleNamespace(rho0=1000.0, k=50.0, p_min=physics.NO_PRESSURE_FLOOR)
    clamped = SimpleNamespace(rho0=1000.0, k=50.0, p_min=0.0)
    assert physics.pressure(1010.0, free) == pytest.approx(500.0)
    assert physics.pressure(990.0, free) == pytest.approx(-500.0)
    assert physics.pressure(990.0, clamped) == 0.0  # clamped EOS
    assert physics.pressure(1010.0, clamped) == pytest.approx(500.0)


def test_pressure_pair_term_is_antisymmetric():
    # swapping a and b flips r_ab, so the factor must be the same for both orders
    r, h = 0.4, 1.0
    c, cv = physics.spiky_gradient_coefficient(h), physics.viscosity_laplacian_coefficient(h)
    P = SimpleNamespace(h=h, h2=h * h, grad_c=c, visc_c=cv, mu=1.0)
    f_ab, _, fv_ab, _ = physics.pair_rates(P, 2.0, 1010.0, 30.0, 1030.0, 70.0, r, r * r, 0.1, 0.0)
    f_ba, _, fv_ba, _ = physics.pair_rates(P, 2.0, 1030.0, 70.0, 1010.0, 30.0, r, r * r, 0.1, 0.0)
    assert f_ab == pytest.approx(f_ba)
    assert f_ab > 0  # positive pressures push a away from b (along r_ab)
    # the viscous factor of v_b - v_a: m_b mu lap W / (rho_a rho_b), the same both ways
    assert fv_ab == pytest.approx(fv_ba) and fv_ab > 0


def test_collision_reflects_and_damps_relative_to_container():
    x, v = physics.collide_axis(-0.2, -3.0, 0.0, 1.0, 1.0, 0.5, 0.001)
    assert x == pytest.approx(0.001)
    assert v == pytest.approx((-3.0 - 1.0) * -0.5 + 1.0)  # 3.0
    x, v = physics.collide_axis(1.5, 2.0, 0.0, 1.0, 0.0, 0.25, 0.01)
    assert (x, v) == (pytest.approx(0.99), pytest.approx(-0.5))
    assert physics.collide_axis(0.5, 2.0, 0.0, 1.0, 0.0, 0.25, 0.01) == (0.5, 2.0)


def test_lattice_mass_gives_rest_density():
    # independent check: sum the lattice directly with the reference density
    from sph_core.sim import reference
    from sph_core.sim.scenes import thesis_cube

    for factor in (0.95, 0.6):
        scene = thesis_cube(1000, spacing_factor=factor, precision="f64", jitter=0.0)
        x, _ = scene.initial_state()
        rho, _ = reference.density(x, scene)
        centre = np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1))
        assert rho[centre] == pytest.approx(scene.rho0, rel=1e-12)


def test_mirror_axis_images_in_the_wall_within_h():
    h, lo, hi = 1.0, 0.0, 5.0
    assert physics.mirror_axis(0.3, lo, hi, h, 0) == (0.3, 1.0, 1)  # no flip: itself
    assert physics.mirror_axis(0.3, lo, hi, h, 1) == (-0.3, -1.0, 1)  # image in the wall at lo
    assert physics.mirror_axis(4.6, lo, hi, h, 1) == pytest.approx((5.4, -1.0, 1))
    assert physics.mirror_axis(2.0, lo, hi, h, 1)[2] == 0  # no wall within h: no image
