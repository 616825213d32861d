"""Brute-force O(N^2) NumPy step: the independent oracle for the drivers.

No grid, no hashing, no sorting, float64 throughout: every pair (a, b) is
tested against the support radius.  The pair formulas are the ones of
:mod:`sph_core.physics`, evaluated on arrays; they are checked on their own
(normalisation, finite-difference gradient) in ``tests/test_physics.py``, so
this module verifies everything a driver adds around them: neighbour search,
accumulation, the order of the stages, integration and collisions.
Memory is O(N^2): keep N at a few thousand.
"""
from __future__ import annotations

import numpy as np

from . import physics
from .scene import Scene


def _pairs(x: np.ndarray, h: float):
    d = x[:, None, :] - x[None, :, :]  # r_ab = x_a - x_b
    r2 = np.einsum("abk,abk->ab", d, d)
    return d, r2, r2 < h * h


def density(x: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """rho (Poly6 sum, self term included) and p (linear EOS) at positions x."""
    x = np.asarray(x, dtype=np.float64)
    h = scene.h
    _, r2, inside = _pairs(x, h)
    w = np.where(inside, physics.poly6(r2, h * h, physics.poly6_coefficient(h)), 0.0)
    rho = scene.mass * w.sum(axis=1)
    return rho, physics.pressure(rho, scene.rho0, scene.k, physics.pressure_floor(scene))


def accelerations(x, v, rho, p, scene: Scene, t: float = 0.0) -> np.ndarray:
    """Pressure + viscosity + gravity (at time t) accelerations (thesis Eqs. 8-9)."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    h = scene.h
    d, r2, inside = _pairs(x, h)
    pair = inside & (r2 > 0)  # coincident pairs (and the self pair) contribute nothing
    r = np.sqrt(np.where(pair, r2, 1.0))
    fp = np.where(pair, physics.pressure_pair_factor(
        physics.PRESSURE_FORMS[scene.pressure_form], scene.mass, p[:, None], rho[:, None],
        p[None, :], rho[None, :], r, r2, h, h * h, physics.spiky_gradient_coefficient(h),
        physics.poly6_gradient_coefficient(h)), 0.0)
    lap = np.where(pair, physics.viscosity_laplacian(r, h, physics.viscosity_laplacian_coefficient(h)), 0.0)
    fv = physics.viscosity_acceleration_factor(scene.mu, rho[:, None], scene.mass, rho[None, :], lap)
    a_pressure = np.einsum("ab,abk->ak", fp, d)
    a_viscosity = np.einsum("ab,abk->ak", fv, v[None, :, :] - v[:, None, :])
    return a_pressure + a_viscosity + np.asarray(physics.gravity_at(scene, t))


_collide = np.vectorize(physics.collide_axis, otypes=[np.float64, np.float64])


def step(x, v, scene: Scene, t: float = 0.0):
    """One full step from (x, v) at time t: returns (x_new, v_new, rho, p, dt), rho and p
    at the old x, dt the step taken (the scene's, or adaptive)."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    rho, p = density(x, scene)
    a = accelerations(x, v, rho, p, scene, t)
    dt = physics.step_dt(scene, float(np.sqrt((v * v).sum(axis=1).max())),
                         float(np.sqrt((a * a).sum(axis=1).max())))
    v_new = v + dt * a                 # symplectic Euler: velocity first,
    x_new = x + dt * v_new             # then position with the new velocity
    for axis in range(3):
        x_new[:, axis], v_new[:, axis] = _collide(
            x_new[:, axis], v_new[:, axis], scene.box_min[axis], scene.box_max[axis],
            scene.box_velocity[axis], scene.damping, scene.offset)
    return x_new, v_new, rho, p, dt
