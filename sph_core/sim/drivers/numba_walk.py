"""The Numba kernels both drivers share, and numba-serial's passes.

A particle's cell id and key (:class:`Table`: what a neighbour walk reads of the grid),
the integration (symplectic Euler with the box collisions; kick and drift for
continuity density), the neighbour walk around a point over its 27 cells and the mirror
ghosts' share (:func:`_walk`, :func:`_ghost_sums`, :func:`_add_ghosts`), and
numba-serial's kernels, built on them; numba-parallel's kernels
(:mod:`sph_core.sim.drivers.numba_lists`) reuse the grid helpers, the integration and
the ghost pass.  Plain functions, compiled per model by
:func:`sph_core.sim.drivers.numba_build.build`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from sph_core.sim import physics as _phys
from sph_core.sim.drivers.numba_build import _PARALLEL, _SOURCES, _both, _compiled, _opts, inline

# The names bound in each model's compiled namespace (sph_core.sim.model.namespace): the
# model's flags and formulas, the pair terms and the grid's functions.  Imported so that
# the linter checks every other name; the compiled copies read the namespace's own.
from sph_core.sim.grid import LINEAR, cell_coordinate, cell_id, linear_key, prime_key
from sph_core.sim.model.placeholders import (
    CONTINUITY,
    DIFFUSION,
    HYDRO_GHOST,
    MIRROR,
    PARTICLE_WALLS,
    VISCOSITY_ALONG_R,
)
from sph_core.sim.physics import (
    collide_axis,
    ghost_dp,
    ghost_state,
    ghost_velocity,
    mirror_axis,
    pair_continuity_rate,
    pair_density,
    pair_rates,
    pair_wall_share,
    pressure,
    wall_state,
    wall_velocity,
)

MIRROR_IMAGES = _phys.MIRROR_IMAGES
# what a neighbour walk sums
DENSITY, PRESSURE, VISCOSITY, CONTINUITY_RATE, WALL_STATE, WALL_VELOCITY = 0, 1, 2, 3, 4, 5


class Table(NamedTuple):
    """What a neighbour walk reads of the grid, in one argument.

    The key function and the container's cell grid (``hash_id``: grid.PRIME or
    grid.LINEAR, ``layout`` = (ox, oy, oz, nx, ny), ``mask``), each particle's cell id
    (``cells``, per slot), the bucket of each key, slots ``lo_of[key] ..
    hi_of[key + hi_off]``, and how a slot maps to a particle: through ``order`` where
    ``indirect`` (numba-serial's argsort; its data stay in particle order), the slot
    itself otherwise (numba-parallel's data are sorted by key).  ``cell``: the size of
    the cells (h; h + skin for numba-parallel's Verlet list, whose grid is that of the
    last build: a particle has moved at most skin / 2 since, so every particle within
    h of a point still lies in the 27 cells around it).  ``ids``: the particle in each
    slot, of which those below ``nf`` are fluid (the others fixed wall particles).
    """

    hash_id: int
    layout: np.ndarray
    mask: int
    cells: np.ndarray
    order: np.ndarray
    lo_of: np.ndarray
    hi_of: np.ndarray
    hi_off: int
    indirect: bool
    cell: float  # the cells' size: h, or numba-parallel's Verlet reach h + skin
    ids: np.ndarray
    nf: int


@inline
def _cell(x, i, h):
    return cell_coordinate(x[i, 0], h), cell_coordinate(x[i, 1], h), cell_coordinate(x[i, 2], h)


@inline
def _id(cx, cy, cz, layout):
    return cell_id(cx, cy, cz, layout[0], layout[1], layout[2], layout[3], layout[4])


@inline
def _key(cx, cy, cz, hash_id, layout, mask):
    """The cell's key: grid.linear_key or grid.prime_key, masked to the table."""
    if hash_id == LINEAR:
        return linear_key(cx, cy, cz, layout[0], layout[1], layout[2], layout[3], layout[4], mask)
    return prime_key(cx, cy, cz, mask)


@inline
def _cells_and_keys(x, i, P, hash_id, layout, mask):
    cx, cy, cz = _cell(x, i, P.h)
    return _id(cx, cy, cz, layout), _key(cx, cy, cz, hash_id, layout, mask)


# ============================================================================
# The integration, shared by both drivers (serial_* and parallel_*)
# ============================================================================


@inline
def _integrate_one(x, v, acc, i, P):
    """Symplectic Euler (v += dt a; x += dt v), then box collisions, for particle i
    (summation density; continuity density splits it: kick, continuity pass, drift)."""
    lo = (P.lo_x, P.lo_y, P.lo_z)
    hi = (P.hi_x, P.hi_y, P.hi_z)
    vb = (P.vb_x, P.vb_y, P.vb_z)
    for d in range(3):
        vd = v[i, d] + P.dt * acc[i, d]
        xd = x[i, d] + P.dt * vd
        xd, vd = collide_axis(xd, vd, lo[d], hi[d], vb[d], P.damping, P.offset)
        x[i, d] = xd
        v[i, d] = vd


@inline
def _fixed(ids, i, nf):
    """Whether slot i holds a fixed wall particle (particle id >= nf; flag PARTICLE_WALLS)."""
    return PARTICLE_WALLS != 0 and ids[i] >= nf


@_both
def integrate(x, v, acc, ids, nf, P):
    """Summation density: :func:`_integrate_one` for every particle but the fixed walls."""
    for i in prange(x.shape[0]):
        if not _fixed(ids, i, nf):
            _integrate_one(x, v, acc, i, P)


@_both
def kick(v, acc, ids, nf, P):
    """Continuity density, first part of the step: v += dt a; a fixed wall particle is
    put (back) at rest, v = 0, after the force pass that read its no-slip ghost velocity."""
    for i in prange(v.shape[0]):
        if _fixed(ids, i, nf):
            for d in range(3):
                v[i, d] = 0.0
        else:
            for d in range(3):
                v[i, d] += P.dt * acc[i, d]


@_both
def drift(x, v, rho, drho, ids, nf, P):
    """Continuity density, after the kick and the continuity pass: x += dt v, box
    collisions, rho += dt drho/dt; a fixed wall particle only integrates its density,
    floored at rho0 (DBC)."""
    lo = (P.lo_x, P.lo_y, P.lo_z)
    hi = (P.hi_x, P.hi_y, P.hi_z)
    vb = (P.vb_x, P.vb_y, P.vb_z)
    for i in prange(x.shape[0]):
        if _fixed(ids, i, nf):
            rho[i] = max(rho[i] + P.dt * drho[i], P.rho0)
        else:
            for d in range(3):
                xd = x[i, d] + P.dt * v[i, d]
                xd, vd = collide_axis(xd, v[i, d], lo[d], hi[d], vb[d], P.damping, P.offset)
                x[i, d] = xd
                v[i, d] = vd
            rho[i] += P.dt * drho[i]


@_both
def eos(rho, p, P):
    """p = EOS(rho) for every particle: the pressure of a carried (continuity) density,
    as the density pass computes it."""
    for i in prange(rho.shape[0]):
        p[i] = pressure(rho[i], P)


# ============================================================================
# The neighbour walk around a point and the ghosts' share, shared by both drivers
# ============================================================================


@inline
def _neighbour(x, v, rho, p, P, i, j, q, s, ghost):
    """What a (with image point q and reflection s) sees of b = j: the pair vector
    q - x_b, b's (or its ghost's) density, pressure and image-frame velocity."""
    rx = q[0] - x[j, 0]
    ry = q[1] - x[j, 1]
    rz = q[2] - x[j, 2]
    rho_j = rho[j]
    p_j = p[j]
    vx = v[j, 0]
    vy = v[j, 1]
    vz = v[j, 2]
    if MIRROR:
        if ghost:
            if HYDRO_GHOST:
                cx = x[i, 0] + q[0] - 2.0 * x[j, 0]
                cy = x[i, 1] + q[1] - 2.0 * x[j, 1]
                cz = x[i, 2] + q[2] - 2.0 * x[j, 2]
                dp = ghost_dp(rho[j], s[0], s[1], s[2], cx, cy, cz, P)
                rho_j, p_j = ghost_state(rho[j], p[j], dp, P)
            vx = ghost_velocity(v[j, 0], s[0])
            vy = ghost_velocity(v[j, 1], s[1])
            vz = ghost_velocity(v[j, 2], s[2])
    return rx, ry, rz, rho_j, p_j, vx, vy, vz


@inline
def _walk(x, v, rho, p, P, G, i, q, u, s, self_j, what):
    """Visit every particle b within h of the point q (27 cells of table G); sum
    ``what`` for a = i: DENSITY, the PRESSURE acceleration (and the density diffusion),
    the VISCOSITY acceleration, the CONTINUITY_RATE d rho/dt, the WALL_STATE sums of
    an extrapolated wall particle over the fluid (physics.pair_wall_share, in s0, s1),
    or its WALL_VELOCITY sums (sum v W per axis in s0, s1, s2, sum W in s3).

    q, u: the query point and velocity, x[i] and v[i] for the particle itself (then
    ``self_j = i``), or an image of them in the walls with reflection s (``self_j = -1``:
    b stands for its ghost, and the particle's own ghost counts).
    Returns (s0, s1, s2, s3, neighbours): the density in s0, or the acceleration
    vector in the image frame and d rho/dt in s3.
    """
    cx = cell_coordinate(q[0], G.cell)
    cy = cell_coordinate(q[1], G.cell)
    cz = cell_coordinate(q[2], G.cell)
    s0 = P.h2 - P.h2  # zeros in the driver's precision
    s1 = s0
    s2 = s0
    s3 = s0
    count = 0
    ghost = self_j < 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                key = _key(cx + dx, cy + dy, cz + dz, G.hash_id, G.layout, G.mask)
                first = G.lo_of[key]
                if first < 0:
                    continue
                target = _id(cx + dx, cy + dy, cz + dz, G.layout)
                for jj in range(first, G.hi_of[key + G.hi_off]):
                    j = jj
                    if G.indirect:
                        j = G.order[jj]
                    if G.cells[j] != target:
                        continue  # another cell sharing this key
                    rx = q[0] - x[j, 0]
                    ry = q[1] - x[j, 1]
                    rz = q[2] - x[j, 2]
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= P.h2:
                        continue
                    if what == WALL_STATE:
                        if G.ids[j] < G.nf:  # the fluid's share only
                            gr = P.gx * rx + P.gy * ry + P.gz * rz
                            w, wp = pair_wall_share(rho[j], p[j], r2, gr, P)
                            s0 += w
                            s1 += wp
                        continue
                    if what == WALL_VELOCITY:
                        if G.ids[j] < G.nf:
                            w = kernel_w(r2, P)  # noqa: F821 - bound by the model
                            s0 += w * v[j, 0]
                            s1 += w * v[j, 1]
                            s2 += w * v[j, 2]
                            s3 += w
                        continue
                    if what == DENSITY:
                        s0 += pair_density(P.mass, r2, P)
                        if j != self_j:
                            count += 1
                        continue
                    if j == self_j or r2 == 0:
                        continue  # no self term; a coincident pair exerts no force
                    r = np.sqrt(r2)
                    rx, ry, rz, rho_j, p_j, vx, vy, vz = _neighbour(x, v, rho, p, P, i, j, q, s, ghost)
                    vr = (u[0] - vx) * rx + (u[1] - vy) * ry + (u[2] - vz) * rz
                    if what == CONTINUITY_RATE:
                        s3 += pair_continuity_rate(P.mass, r, r2, vr, P)
                        continue
                    gr = s[0] * P.gx * rx + s[1] * P.gy * ry + s[2] * P.gz * rz
                    # pair_rates in each branch: a walk computes only the terms it sums
                    if what == PRESSURE:
                        fp, _, _, dr = pair_rates(P, P.mass, rho[i], p[i], rho_j, p_j, r, r2, vr, gr)
                        s0 += fp * rx
                        s1 += fp * ry
                        s2 += fp * rz
                        if DIFFUSION:
                            s3 += dr
                    else:
                        _, fr, fv, _ = pair_rates(P, P.mass, rho[i], p[i], rho_j, p_j, r, r2, vr, gr)
                        if VISCOSITY_ALONG_R:
                            s0 += fr * rx
                            s1 += fr * ry
                            s2 += fr * rz
                        s0 += fv * (vx - u[0])
                        s1 += fv * (vy - u[1])
                        s2 += fv * (vz - u[2])
    return s0, s1, s2, s3, count


@inline
def _own_walk(x, v, rho, p, P, G, i, what):
    """``what`` for particle i from its own neighbours (:func:`_walk` around x[i])."""
    one = P.h2 / P.h2
    return _walk(
        x, v, rho, p, P, G, i, (x[i, 0], x[i, 1], x[i, 2]), (v[i, 0], v[i, 1], v[i, 2]), (one, one, one), i, what
    )


@inline
def _ghost_sums(x, v, rho, p, P, G, i, what):
    """The mirror ghosts' share of ``what`` for particle i (mirror boundaries).

    Walks the neighbours of each of i's images T(x_i) in the walls (physics.mirror_axis)
    with the mirrored velocity, and reflects the vectors back: x_i - T x_b = R (T x_i - x_b).
    Returns (t0, t1, t2, t3) as :func:`_walk` (d rho/dt is a scalar: not reflected).
    """
    t0 = P.h2 - P.h2
    t1 = t0
    t2 = t0
    t3 = t0
    for img in range(1, MIRROR_IMAGES + 1):
        qx, sx, okx = mirror_axis(x[i, 0], P.lo_x, P.hi_x, P.h, img & 1)
        qy, sy, oky = mirror_axis(x[i, 1], P.lo_y, P.hi_y, P.h, (img >> 1) & 1)
        qz, sz, okz = mirror_axis(x[i, 2], P.lo_z, P.hi_z, P.h, (img >> 2) & 1)
        if okx == 0 or oky == 0 or okz == 0:
            continue
        u = (sx * v[i, 0], sy * v[i, 1], sz * v[i, 2])
        s0, s1, s2, s3, _ = _walk(x, v, rho, p, P, G, i, (qx, qy, qz), u, (sx, sy, sz), -1, what)
        if what == DENSITY:
            t0 += s0
        else:
            t0 += sx * s0
            t1 += sy * s1
            t2 += sz * s2
            t3 += s3
    return t0, t1, t2, t3


@inline
def _add_ghosts(x, v, rho, p, acc, drho, P, G, what):
    """Mirror walls: adds the ghosts' share of ``what`` to every particle's density (then
    the EOS again), acceleration or d rho/dt: the one ghost pass of both drivers
    (:func:`add_ghosts`)."""
    for i in prange(x.shape[0]):
        t0, t1, t2, t3 = _ghost_sums(x, v, rho, p, P, G, i, what)
        if what == DENSITY:
            rho[i] += t0
            p[i] = pressure(rho[i], P)
        else:
            if what != CONTINUITY_RATE:
                acc[i, 0] += t0
                acc[i, 1] += t1
                acc[i, 2] += t2
            if CONTINUITY:
                drho[i] += t3


# numba-parallel's ghost pass, called by the host (numba-serial's passes inline it)
_SOURCES["parallel_add_ghosts"] = (_add_ghosts, _PARALLEL)


# ============================================================================
# numba-serial: the thesis's sequence, one thread
# ============================================================================


@_compiled(**_opts)
def serial_grid(x, P, hash_id, layout, mask, keys, cells, cell_start, cell_end):
    """Keys per particle, indices sorted by key (comparison sort), cell start/end table."""
    n = x.shape[0]
    for i in range(n):
        cells[i], keys[i] = _cells_and_keys(x, i, P, hash_id, layout, mask)
    order = np.argsort(keys)
    cell_start[:] = -1
    for s in range(n):
        k = keys[order[s]]
        if cell_start[k] < 0:
            cell_start[k] = s
        cell_end[k] = s + 1
    return order


@_compiled(**_opts)
def serial_density(x, v, rho, p, acc, drho, P, G, counts):
    """Summation density (self term included; mirror ghosts in a second pass) and the
    neighbour counts, then pressure (EOS), particle by particle.  Continuity density:
    the counts and the pressure of the carried density."""
    for i in range(x.shape[0]):
        rho_i, _, _, _, counts[i] = _own_walk(x, v, rho, p, P, G, i, DENSITY)
        if not CONTINUITY:
            rho[i] = rho_i
    if MIRROR and not CONTINUITY:
        _add_ghosts(x, v, rho, p, acc, drho, P, G, DENSITY)  # and the EOS
    else:
        for i in range(x.shape[0]):
            p[i] = pressure(rho[i], P)


@_compiled(**_opts)
def serial_wall_state(x, v, rho, p, P, G):
    """Extrapolated walls (``EXTRAPOLATED_WALLS``): every wall particle's density and
    pressure from the fluid within h (physics.wall_state; slots are particles here)."""
    for i in range(x.shape[0]):
        if _fixed(G.ids, i, G.nf):
            s0, s1, _, _, _ = _own_walk(x, v, rho, p, P, G, i, WALL_STATE)
            rho[i], p[i] = wall_state(s0, s1, P)


@_compiled(**_opts)
def serial_wall_velocity(x, v, rho, p, P, G):
    """No-slip extrapolated walls (``EXTRAPOLATED_WALLS`` and ``NO_SLIP``): every wall
    particle's ghost velocity from the fluid within h (physics.wall_velocity), into its
    velocity slot for the force pass (the kick puts it back at rest)."""
    for i in range(x.shape[0]):
        if _fixed(G.ids, i, G.nf):
            s0, s1, s2, s3, _ = _own_walk(x, v, rho, p, P, G, i, WALL_VELOCITY)
            v[i, 0], v[i, 1], v[i, 2] = wall_velocity(s0, s1, s2, s3)


@_compiled(**_opts)
def serial_forces(x, v, rho, p, acc, drho, P, G):
    """Accelerations: cleared to gravity, then the pressure walk (with the density
    diffusion, continuity density), then the viscosity walk (each followed, for mirror
    walls, by a pass over the ghosts)."""
    n = x.shape[0]
    for i in range(n):
        acc[i, 0] = P.gx
        acc[i, 1] = P.gy
        acc[i, 2] = P.gz
        drho[i] = 0.0
    for what in (PRESSURE, VISCOSITY):
        for i in range(n):
            s0, s1, s2, s3, _ = _own_walk(x, v, rho, p, P, G, i, what)
            acc[i, 0] += s0
            acc[i, 1] += s1
            acc[i, 2] += s2
            if CONTINUITY:
                drho[i] += s3
        if MIRROR:
            _add_ghosts(x, v, rho, p, acc, drho, P, G, what)


@_compiled(**_opts)
def serial_continuity(x, v, rho, p, acc, drho, P, G):
    """Continuity density: adds sum_b m_b v_ab . grad W (the velocities after the kick)
    to drho, with the ghosts' share for mirror walls."""
    for i in range(x.shape[0]):
        drho[i] += _own_walk(x, v, rho, p, P, G, i, CONTINUITY_RATE)[3]
    if MIRROR:
        _add_ghosts(x, v, rho, p, acc, drho, P, G, CONTINUITY_RATE)
