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


def _pairs(x: np.ndarray, h: float, y: np.ndarray | None = None):
    y = x if y is None else y
    d = x[:, None, :] - y[None, :, :]  # r_ab = x_a - y_b
    r2 = np.einsum("abk,abk->ab", d, d)
    return d, r2, r2 < h * h


_mirror_axis = np.vectorize(physics.mirror_axis, otypes=[np.float64, np.float64, np.int64])


def ghosts(x: np.ndarray, scene: Scene):
    """Explicit ghost particles of ``boundary="mirror"``: ``(index, sign, position)``,
    the particle each ghost images, the reflection (per-axis +-1) and its position.
    Empty for ``boundary="collide"``."""
    idx, sign, pos = [np.zeros(0, np.int64)], [np.zeros((0, 3))], [np.zeros((0, 3))]
    if scene.boundary == "mirror":
        for img in range(1, physics.MIRROR_IMAGES + 1):
            parts = [_mirror_axis(x[:, d], scene.box_min[d], scene.box_max[d], scene.h,
                                  (img >> d) & 1) for d in range(3)]
            ok = np.all([q[2] for q in parts], axis=0).astype(bool)
            idx.append(np.nonzero(ok)[0])
            sign.append(np.stack([q[1][ok] for q in parts], axis=1))
            pos.append(np.stack([q[0][ok] for q in parts], axis=1))
    return np.concatenate(idx), np.concatenate(sign), np.concatenate(pos)


def density(x: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """rho (Poly6 sum, self term included) and p (linear EOS) at positions x."""
    x = np.asarray(x, dtype=np.float64)
    h = scene.h
    _, r2, inside = _pairs(x, h, np.concatenate([x, ghosts(x, scene)[2]]))
    w = np.where(inside, physics.poly6(r2, h * h, physics.poly6_coefficient(h)), 0.0)
    rho = scene.mass * w.sum(axis=1)
    return rho, physics.pressure(rho, scene.rho0, scene.k, physics.pressure_floor(scene))


def accelerations(x, v, rho, p, scene: Scene, t: float = 0.0) -> np.ndarray:
    """Pressure + viscosity + gravity (at time t) accelerations (thesis Eqs. 8-9)."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    h = scene.h
    gi, gs, gx = ghosts(x, scene)  # ghosts: the imaged particle's rho and p, mirrored v
    pb, rhob, vb = (np.concatenate([p, p[gi]]), np.concatenate([rho, rho[gi]]),
                    np.concatenate([v, v[gi] * gs]))
    d, r2, inside = _pairs(x, h, np.concatenate([x, gx]))
    pair = inside & (r2 > 0)  # coincident pairs (and the self pair) contribute nothing
    r = np.sqrt(np.where(pair, r2, 1.0))
    fp = np.where(pair, physics.pressure_pair_factor(
        physics.PRESSURE_FORMS[scene.pressure_form], scene.mass, p[:, None], rho[:, None],
        pb[None, :], rhob[None, :], r, r2, h, h * h, physics.spiky_gradient_coefficient(h),
        physics.poly6_gradient_coefficient(h)), 0.0)
    lap = np.where(pair, physics.viscosity_laplacian(r, h, physics.viscosity_laplacian_coefficient(h)), 0.0)
    fv = physics.viscosity_acceleration_factor(scene.mu, rho[:, None], scene.mass, rhob[None, :], lap)
    a_pressure = np.einsum("ab,abk->ak", fp, d)
    a_viscosity = np.einsum("ab,abk->ak", fv, vb[None, :, :] - v[:, None, :])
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
