"""Brute-force O(N^2) NumPy step: the independent oracle for the drivers.

No grid, no hashing, no sorting, float64 throughout: every pair (a, b) is tested
against the support radius, and mirror-wall ghosts are explicit particles.  The
pair terms are those of :mod:`sph_core.sim.physics` with the scene's model bound in,
evaluated on arrays; the formulas are checked on their own (normalisation,
finite-difference gradient, the property tests of each option) in ``tests/``, so
this module verifies everything a driver adds around them: neighbour search,
images, accumulation, the order of the stages, integration and collisions.
Memory is O(N^2): keep N at a few thousand.

Wall particles (a boundary made of particles, e.g. ``boundary="dbc"``): the arrays
hold the scene's ``n`` fluid particles followed by the walls
(:func:`all_particles`); every pair sum runs over all of them, and :func:`step_state`
moves only the first ``n``.
"""

from __future__ import annotations

import functools
import types

import numpy as np

from sph_core.sim import model as _model
from sph_core.sim import physics
from sph_core.sim import walls as _walls
from sph_core.sim.scene import Scene


@functools.cache
def terms(model: _model.Model) -> types.SimpleNamespace:
    """The physics pair terms with ``model``'s formulas bound, on NumPy arrays."""
    ns = _model.namespace(model, dict(physics.PAIR_TERMS), lambda name, f: f, {**vars(physics), "sqrt": np.sqrt})
    return types.SimpleNamespace(**ns)


def _pairs(x: np.ndarray, h: float, y: np.ndarray | None = None):
    y = x if y is None else y
    d = x[:, None, :] - y[None, :, :]  # r_ab = x_a - y_b
    r2 = np.einsum("abk,abk->ab", d, d)
    return d, r2, r2 < h * h


_mirror_axis = np.vectorize(physics.mirror_axis, otypes=[np.float64, np.float64, np.int64])


def ghosts(x: np.ndarray, scene: Scene):
    """Explicit ghost particles of the mirror boundaries: ``(index, sign, position)``,
    the particle each ghost images, the reflection (per-axis +-1) and its position.
    Empty unless the boundary option mirrors (its flag ``MIRROR``)."""
    idx, sign, pos = [np.zeros(0, np.int64)], [np.zeros((0, 3))], [np.zeros((0, 3))]
    if _model.resolve(scene).flag("MIRROR"):
        for img in range(1, physics.MIRROR_IMAGES + 1):
            parts = [
                _mirror_axis(x[:, d], scene.box_min[d], scene.box_max[d], scene.h, (img >> d) & 1) for d in range(3)
            ]
            ok = np.all([q[2] for q in parts], axis=0).astype(bool)
            idx.append(np.nonzero(ok)[0])
            sign.append(np.stack([q[1][ok] for q in parts], axis=1))
            pos.append(np.stack([q[0][ok] for q in parts], axis=1))
    return np.concatenate(idx), np.concatenate(sign), np.concatenate(pos)


def _ghost_values(x, v, rho, p, scene: Scene, t: float):
    """Positions, velocities, densities and pressures of the fluid particles followed
    by their ghosts (boundary and wall_slip options applied)."""
    T = terms(_model.resolve(scene))
    gi, gs, gx = ghosts(x, scene)
    g = np.asarray(physics.gravity_at(scene, t))
    dp = rho[gi] * ((gx - x[gi]) @ g)  # rho_b g . (x_ghost - x_b)
    rho_g, p_g = T.ghost_state(rho[gi], p[gi], dp, physics.step_params(scene, np.float64))
    # ghost velocity R applied to the image-frame velocity ghost_velocity(v_b, s)
    v_g = gs * T.ghost_velocity(v[gi], gs)
    rho_g = np.broadcast_to(rho_g, rho[gi].shape)
    return (
        np.concatenate([x, gx]),
        np.concatenate([v, v_g]),
        np.concatenate([rho, rho_g]),
        np.concatenate([p, np.broadcast_to(p_g, p[gi].shape)]),
    )


def density(x: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Summation density (kernel sum with the ghosts, self term included) and the EOS
    pressure at positions x."""
    x = np.asarray(x, dtype=np.float64)
    T = terms(_model.resolve(scene))
    P = physics.step_params(scene, np.float64)
    _, r2, inside = _pairs(x, scene.h, np.concatenate([x, ghosts(x, scene)[2]]))
    w = np.where(inside, T.pair_density(P.mass, np.minimum(r2, P.h2), P), 0.0)
    rho = w.sum(axis=1)
    return rho, pressure(rho, scene)


def pressure(rho: np.ndarray, scene: Scene) -> np.ndarray:
    """The scene's EOS at densities rho."""
    P = physics.step_params(scene, np.float64)
    return terms(_model.resolve(scene)).pressure(rho, P)


def rates(x, v, rho, p, scene: Scene, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations (pressure + viscosity + gravity at time t) and the density diffusion's
    d rho/dt (zeros without diffusion); the continuity equation's own rate is
    :func:`continuity_rate`, taken with the velocities after the kick."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    T = terms(_model.resolve(scene))
    g = np.asarray(physics.gravity_at(scene, t))
    P = physics.step_params(scene, np.float64)._replace(gx=g[0], gy=g[1], gz=g[2])
    xb, vb, rhob, pb = _ghost_values(x, v, rho, p, scene, t)
    d, r2, inside = _pairs(x, scene.h, xb)
    pair = inside & (r2 > 0)  # coincident pairs (and the self pair) contribute nothing
    r = np.sqrt(np.where(pair, r2, 1.0))
    r2 = np.where(pair, r2, 1.0)
    vab = v[:, None, :] - vb[None, :, :]
    vr = np.einsum("abk,abk->ab", vab, d)
    fp, fr, fv, rate = T.pair_rates(P, P.mass, rho[:, None], p[:, None], rhob[None, :], pb[None, :], r, r2, vr, d @ g)
    fr = np.where(pair, fr + fp, 0.0)
    fv = np.where(pair, fv, 0.0)
    acc = np.einsum("ab,abk->ak", fr, d) - np.einsum("ab,abk->ak", fv, vab) + g
    drho = np.zeros(len(x))
    if _model.resolve(scene).flag("DIFFUSION"):
        drho = np.where(pair, rate, 0.0).sum(axis=1)
    return acc, drho


def continuity_rate(x, v, rho, p, scene: Scene, t: float = 0.0) -> np.ndarray:
    """sum_b m_b v_ab . grad W_ab (ghosts included) at positions x, velocities v."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    T = terms(_model.resolve(scene))
    P = physics.step_params(scene, np.float64)
    xb, vb, _, _ = _ghost_values(x, v, rho, p, scene, t)
    d, r2, inside = _pairs(x, scene.h, xb)
    pair = inside & (r2 > 0)
    r2 = np.where(pair, r2, 1.0)
    vr = np.einsum("abk,abk->ab", v[:, None, :] - vb[None, :, :], d)
    rate = T.pair_continuity_rate(P.mass, np.sqrt(r2), r2, vr, P)
    return np.where(pair, rate, 0.0).sum(axis=1)


def accelerations(x, v, rho, p, scene: Scene, t: float = 0.0) -> np.ndarray:
    """Pressure + viscosity + gravity (at time t) accelerations."""
    return rates(x, v, rho, p, scene, t)[0]


_collide = np.vectorize(physics.collide_axis, otypes=[np.float64, np.float64])


def all_particles(x, v, scene: Scene):
    """Positions and velocities of the fluid (x, v: shape (n, 3)) followed by the scene's
    fixed wall particles at rest (:func:`sph_core.sim.walls.of_scene`; none unless the
    boundary is made of particles)."""
    w = _walls.of_scene(scene)
    return np.concatenate([np.asarray(x, np.float64), w]), np.concatenate([np.asarray(v, np.float64), np.zeros_like(w)])


def initial_density_all(x, scene: Scene) -> np.ndarray:
    """Continuity density's starting density of every particle of ``x`` (fluid, then
    walls): :func:`~sph_core.sim.physics.initial_density` and
    :func:`~sph_core.sim.physics.wall_density`."""
    n = scene.n
    return np.concatenate([physics.initial_density(scene, x[:n]), physics.wall_density(scene, x[:n], x[n:])])


def extrapolate_walls(x, rho, p, scene: Scene, t: float = 0.0):
    """Extrapolated walls (flag ``EXTRAPOLATED_WALLS``, ``boundary="adami"``): ``(rho, p)``
    with every wall particle's (those past the scene's ``n``) replaced by
    :func:`~sph_core.sim.physics.wall_state` of its sums over the fluid within h
    (:func:`~sph_core.sim.physics.pair_wall_share`, gravity at time t); unchanged for
    another boundary."""
    model = _model.resolve(scene)
    rho = np.array(rho, dtype=np.float64)
    p = np.array(p, dtype=np.float64)
    if not model.flag("EXTRAPOLATED_WALLS"):
        return rho, p
    n = scene.n
    T = terms(model)
    g = np.asarray(physics.gravity_at(scene, t))
    P = physics.step_params(scene, np.float64)._replace(gx=g[0], gy=g[1], gz=g[2])
    d, r2, inside = _pairs(np.asarray(x[n:], np.float64), scene.h, np.asarray(x[:n], np.float64))
    w, wp = T.pair_wall_share(rho[None, :n], p[None, :n], np.minimum(r2, P.h2), d @ g, P)
    rho[n:], p[n:] = T.wall_state(np.where(inside, w, 0.0).sum(axis=1), np.where(inside, wp, 0.0).sum(axis=1), P)
    return rho, p


def viscous_velocities(x, v, scene: Scene) -> np.ndarray:
    """The velocities the force pass reads: ``v`` with, for no-slip extrapolated walls
    (flags ``EXTRAPOLATED_WALLS`` and ``NO_SLIP``), every wall particle's (those past the
    scene's ``n``) replaced by its ghost velocity
    (:func:`~sph_core.sim.physics.wall_velocity` of its sums over the fluid within h);
    ``v`` itself for another model."""
    model = _model.resolve(scene)
    v = np.array(v, dtype=np.float64)
    if not (model.flag("EXTRAPOLATED_WALLS") and model.flag("NO_SLIP")):
        return v
    n = scene.n
    T = terms(model)
    P = physics.step_params(scene, np.float64)
    _, r2, inside = _pairs(np.asarray(x[n:], np.float64), scene.h, np.asarray(x[:n], np.float64))
    w = np.where(inside, T.kernel_w(np.minimum(r2, P.h2), P), 0.0)
    sv = w @ v[:n]  # (walls, 3): sum_f W_wf v_f
    v[n:] = np.stack(T.wall_velocity(sv[:, 0], sv[:, 1], sv[:, 2], w.sum(axis=1)), axis=1)
    return v


def step(x, v, scene: Scene, t: float = 0.0, rho=None):
    """One full step from (x, v) at time t: returns (x_new, v_new, rho, p, dt), rho and p
    at the old x (summation) or the carried density ``rho`` (continuity; default the
    scene's initial density), dt the step taken (the scene's, or adaptive).  For
    continuity density the new density is ``rho + dt * rates(...)[1]``: see
    :func:`step_state`."""
    x_new, v_new, rho0, p, dt, _ = step_state(x, v, scene, t, rho)
    return x_new, v_new, rho0, p, dt


def step_state(x, v, scene: Scene, t: float = 0.0, rho=None):
    """:func:`step` that also returns the density after the step (continuity: integrated;
    summation: None, it follows from the new positions).  Particles past the scene's
    ``n`` are fixed walls (:func:`all_particles`): they keep x and v, and their density
    is integrated and floored at rho0 (DBC), or extrapolated from the fluid before the
    forces and again after the step (:func:`extrapolate_walls`), with the no-slip ghost
    velocity in the force pass alone (:func:`viscous_velocities`)."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    continuity = _model.resolve(scene).flag("CONTINUITY")
    moving = np.arange(len(x)) < scene.n
    if continuity:
        rho = initial_density_all(x, scene) if rho is None else np.asarray(rho, np.float64)
        rho, p = extrapolate_walls(x, rho, pressure(rho, scene), scene, t)
    else:
        rho, p = density(x, scene)
    a, drho = rates(x, viscous_velocities(x, v, scene), rho, p, scene, t)
    a = np.where(moving[:, None], a, 0.0)  # a wall particle never moves
    dt = physics.step_dt(scene, float(np.sqrt((v * v).sum(axis=1).max())), float(np.sqrt((a * a).sum(axis=1).max())))
    v_new = v + dt * a  # symplectic Euler: velocity first,
    x_new = x + dt * v_new  # then position (and density) with the new velocity
    if continuity:
        drho = drho + continuity_rate(x, v_new, rho, p, scene, t)
    for axis in range(3):
        xc, vc = _collide(
            x_new[:, axis],
            v_new[:, axis],
            scene.box_min[axis],
            scene.box_max[axis],
            scene.box_velocity[axis],
            scene.damping,
            scene.offset,
        )
        x_new[:, axis] = np.where(moving, xc, x[:, axis])
        v_new[:, axis] = np.where(moving, vc, v[:, axis])
    rho_new = None
    if continuity:
        rho_new = rho + dt * drho
        rho_new = np.where(moving, rho_new, np.maximum(rho_new, scene.rho0))
        rho_new = extrapolate_walls(x_new, rho_new, pressure(rho_new, scene), scene, t + dt)[0]
    return x_new, v_new, rho, p, dt, rho_new
