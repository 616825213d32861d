"""Numba CPU drivers.

``numba-serial``
    The thesis's CPU version, made faithful: single-threaded loops in the
    thesis's kernel order (keys, sort, cell-start table, density, pressure,
    pressure force, viscosity, integrate, collisions), particle indices sorted
    by cell key with a comparison sort (``np.argsort``, the thesis's
    ``Array.Sort``), particle data left in its original order, every
    neighbour pass walking the 27 cells again.

``numba-parallel``
    The optimised CPU version the thesis did not have: ``prange`` over particles
    on all cores; the grid built by a counting sort (count per key, prefix sum,
    stable scatter) instead of a comparison sort; particle data reordered by
    key every step so neighbours are close in memory; the neighbour list found
    in the density pass is reused by the force pass.  With the locality-
    preserving ``linear`` key, the three x-adjacent cells of a row have
    consecutive keys and are read as one contiguous range: 9 ranges per
    particle instead of 27 cells.

Both compile the formulas of :mod:`sph_core.sim.physics` and :mod:`sph_core.sim.grid`
with ``numba.njit``; nothing here retypes a formula.  A candidate found
through a key is accepted only if its stored cell id is the visited cell's
(see :mod:`sph_core.sim.grid`), so hash collisions never produce wrong neighbours.
"""

from __future__ import annotations

import functools
import os
import types
from typing import NamedTuple

import numba
import numpy as np
from llvmlite import ir
from numba import njit, prange  # noqa: F401 - prange: in the compiled namespace
from numba.extending import intrinsic

from sph_core.sim import grid as _grid
from sph_core.sim import model as _model
from sph_core.sim import physics as _phys
from sph_core.sim import walls as _walls
from sph_core.sim.drivers.base import Driver, State, in_particle_order

# The names bound in each model's compiled namespace (sph_core.sim.model.namespace): the
# model's flags and formulas, the pair terms and the grid's functions.  Imported so that
# the linter checks every other name; the compiled copies read the namespace's own.
from sph_core.sim.grid import LINEAR, cell_coordinate, cell_id, linear_key, prime_key
from sph_core.sim.model import Model
from sph_core.sim.model.placeholders import (
    CONTINUITY,
    DIFFUSION,
    EXTRAPOLATED_WALLS,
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
    pair_diffusion,
    pair_rates,
    pair_wall_share,
    pressure,
    wall_state,
    wall_velocity,
)


def _cache_dir() -> str:
    """The root of this code's Numba cache: one folder per version of the sources the
    kernels are built from, with one subfolder per model (:func:`build`).

    Numba keys a cached function on its own source file only: a kernel here that
    inlined a formula of physics.py would be reused unchanged after that file changed.
    The folder name is a hash of every module the compiled code comes from, so any
    change there compiles afresh.  Under $NUMBA_CACHE_DIR if set, else
    ~/.cache/sphbench (the temp folder where that is not writable).
    """
    import hashlib
    import tempfile

    from sph_core.sim import model as _model_pkg

    h = hashlib.sha1()
    folder = os.path.dirname(_model_pkg.__file__)
    paths = [_phys.__file__, _grid.__file__, __file__] + sorted(
        os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".py")
    )
    for path in paths:
        with open(path, "rb") as f:
            h.update(f.read())
    h.update(numba.__version__.encode())
    name = "numba-" + h.hexdigest()[:16]
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "sphbench"
    )
    for folder in (os.path.join(base, name), os.path.join(tempfile.gettempdir(), "sphbench-" + name)):
        try:  # a read-only home must not stop the drivers: fall back to the temp folder
            os.makedirs(folder, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            pass
    return os.path.join(base, name)


# error_model="numpy": no zero-division checks in the hot loops (a zero density
# would give inf/NaN, which the divergence guard reports, instead of raising)
_opts = dict(cache=True, nogil=True, error_model="numpy")
# the optimised driver lets LLVM assume finite values, contract to FMA and use
# reciprocals and fast math functions; the serial one keeps strict IEEE order as the
# faithful baseline.  Not "reassoc" (fastmath=True): Numba optimises a parallel kernel
# loaded from its cache otherwise than one it has just compiled, and with reassociation
# the two summed nearly cancelling terms (Fourtakas's diffusion at rest) in different
# orders, so a run's last bits, and then a chaotic flow, depended on the cache's state.
_fast = dict(_opts, fastmath={"nnan", "ninf", "nsz", "arcp", "contract", "afn"})
# Formulas and helpers are inlined into each kernel at Numba's IR level, so the kernel's
# own flags apply to them and the machine code does not depend on whether a callee
# was compiled in this process or loaded from the cache: without this, cold and warm
# caches gave trajectories that differ in the last bit and then chaotically.
_inline = dict(_opts, inline="always")

# Every function of this module that build() compiles, with its Numba options
_SOURCES: dict = {}
_SERIAL = _opts  # numba-serial: one thread, strict IEEE order
_PARALLEL = dict(parallel=True, **_fast)  # numba-parallel: prange on all cores, fastmath without reassociation


def _compiled(**options):
    """Mark a function for :func:`build` (compiled per model with ``options``)."""

    def mark(f):
        _SOURCES[f.__name__] = (f, options)
        return f

    return mark


def _both(f):
    """Mark a function (a loop over ``prange``) for :func:`build` twice, as the two drivers'
    ``serial_<name>`` (without ``parallel``, where ``prange`` is ``range``) and
    ``parallel_<name>``: one source for both."""
    _SOURCES["serial_" + f.__name__] = (f, _SERIAL)
    _SOURCES["parallel_" + f.__name__] = (f, _PARALLEL)
    return f


inline = _compiled(**_inline)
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


# ============================================================================
# numba-parallel: counting sort, reordered data, neighbour list, prange
# ============================================================================


@_compiled(**_PARALLEL)
def parallel_keys(x, P, hash_id, layout, mask, keys, cells):
    for i in prange(x.shape[0]):
        cells[i], keys[i] = _cells_and_keys(x, i, P, hash_id, layout, mask)


@_compiled(**_opts)
def counting_sort(keys, start, perm, fill, used):
    """Stable counting sort by key: sorted slots start[k] .. start[k+1] hold key k.

    ``start`` has table_size + 1 entries (exclusive prefix sum of the counts),
    so an empty key has an empty range and consecutive keys are adjacent ranges.
    ``used``: the keys are expected below it (a linear grid that fits in the table:
    its cell count), so only start[:used + 1] is counted and summed and the rest is
    set to n; a key at or above it (a particle outside the grid) sorts the whole
    table instead.  ``fill``: scratch of table_size entries.
    """
    n = keys.shape[0]
    top = 0
    for i in range(n):
        top = max(top, keys[i])
    if top >= used:
        used = start.shape[0] - 1
    start[: used + 1] = 0
    for i in range(n):  # keys and slots are >= 0: unsigned, no wrap-around test
        start[np.uint64(keys[i] + 1)] += 1
    for k in range(1, used + 1):
        start[k] += start[k - 1]
    start[used + 1 :] = n
    fill[:used] = start[:used]
    for i in range(n):
        k = np.uint64(keys[i])
        perm[np.uint64(fill[k])] = i
        fill[k] += 1


@_compiled(**_PARALLEL)
def parallel_gather(perm, x, v, rho, ids, cells, x_out, v_out, rho_out, ids_out, cells_out, xs_out, axes):
    """Particle data into key order (the density too where it is carried: continuity);
    with ``axes``, the positions also by axis into ``xs_out`` (3, n + spare columns), what the search
    cell by cell loads (:func:`parallel_density_cells`)."""
    for s in prange(perm.shape[0]):
        i = perm[s]
        for d in range(3):
            x_out[s, d] = x[i, d]
            if axes:
                xs_out[d, s] = x[i, d]
            v_out[s, d] = v[i, d]
        ids_out[s] = ids[i]
        cells_out[s] = cells[i]
        if CONTINUITY:
            rho_out[s] = rho[i]


@inline
def _scan(x, P, cells, i, j0, j1, id_lo, id_hi, nbr, count, rho_i):
    """Sorted particles j0..j1-1 whose cell id is in [id_lo, id_hi]: add to rho_i and the list.

    Branch-free in the common case: the candidate is written to the list slot
    unconditionally and the count advances only for a neighbour; the kernel is
    evaluated at min(r^2, h^2), where every kernel is exactly zero.
    """
    xi0 = x[i, 0]
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    last = nbr.shape[1] - 1
    for j in range(j0, j1):
        c = cells[j]
        if c < id_lo or c > id_hi:
            continue
        rx = xi0 - x[j, 0]
        ry = xi1 - x[j, 1]
        rz = xi2 - x[j, 2]
        r2 = min(rx * rx + ry * ry + rz * rz, P.h2)
        rho_i += pair_density(P.mass, r2, P)
        nbr[i, min(count, last)] = j
        count += (r2 < P.h2) & (j != i)
    return count, rho_i


@inline
def _search_one(x, P, hash_id, layout, mask, start, cells, nbr, i):
    """Particle i's 27 cells, key by key with the cell-id test (any key, any grid): its
    list (pairs 0 < r < h) in ``nbr[i]`` and its summation density."""
    cx, cy, cz = _cell(x, i, P.h)
    count = 0
    rho_i = P.h2 - P.h2  # zero in the driver's precision
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            row = _id(cx - 1, cy + dy, cz + dz, layout)  # leftmost cell of the row
            k0 = row & mask
            if hash_id == LINEAR and k0 + 2 <= mask:
                # keys k0, k0+1, k0+2 are the row's three cells: one range
                count, rho_i = _scan(x, P, cells, i, start[k0], start[k0 + 3], row, row + 2, nbr, count, rho_i)
            else:
                for dx in range(-1, 2):
                    k = _key(cx + dx, cy + dy, cz + dz, hash_id, layout, mask)
                    target = row + dx + 1
                    count, rho_i = _scan(x, P, cells, i, start[k], start[k + 1], target, target, nbr, count, rho_i)
    return count, rho_i


@intrinsic
def _cttz(typingctx, bits):
    """The index of the lowest set bit of a non-zero unsigned integer (LLVM's cttz)."""

    def codegen(context, builder, sig, args):
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 1))

    return bits(bits), codegen


def _vector_pointer(context, builder, aryty, ary, index, lanes):
    """A pointer to ``lanes`` consecutive elements of a Numba array from ``index`` on, the
    vector type it points to, and the alignment a load or store through it may assume
    (one element's: the array's, not the vector's)."""
    data = context.make_array(aryty)(context, builder, ary).data
    vecty = ir.VectorType(context.get_data_type(aryty.dtype), lanes)
    ptr = builder.bitcast(builder.gep(data, [index]), vecty.as_pointer())
    return ptr, vecty, aryty.dtype.bitwidth // 8


def _splat(builder, value, vecty):
    """``value`` in every lane of a vector of type ``vecty``."""
    undef = ir.Constant(vecty, ir.Undefined)
    one = builder.insert_element(undef, value, ir.Constant(ir.IntType(32), 0))
    zeros = ir.Constant(ir.VectorType(ir.IntType(32), vecty.count), [0] * vecty.count)
    return builder.shuffle_vector(one, undef, zeros)


# The search's vector operations, in LLVM's target-independent vector IR: the compiler
# lowers them to the machine's own instructions (AVX compares and mask moves on x86).
# Written by hand because Numba's signed array indices carry a negative-index test
# that keeps LLVM from vectorising a copy from a computed offset, and LLVM does not
# recognise a loop of compares and shifts as a mask move.  No bounds checks: every
# caller keeps its ranges inside the arrays.


@intrinsic
def _below64(typingctx, arr, start, limit):
    """Bit l (l = 0..63) set where ``arr[start + l] < limit``: one compare of 64 lanes."""
    sig = numba.types.uint64(arr, start, limit)

    def codegen(context, builder, sig, args):
        aryty, _, limty = sig.args
        ptr, vecty, align = _vector_pointer(context, builder, aryty, args[0], args[1], 64)
        lim = _splat(builder, context.cast(builder, args[2], limty, aryty.dtype), vecty)
        below = builder.fcmp_ordered("<", builder.load(ptr, align=align), lim)
        return builder.bitcast(below, ir.IntType(64))

    return sig, codegen


@intrinsic
def _copy8(typingctx, src, s, dst, d):
    """``dst[d:d + 8] = src[s:s + 8]``: one vector load and one store (same dtypes only)."""
    if src.dtype != dst.dtype:
        raise numba.core.errors.TypingError(
            f"_copy8 copies between arrays of one dtype, got {src.dtype} and {dst.dtype}"
        )
    sig = numba.types.void(src, s, dst, d)

    def codegen(context, builder, sig, args):
        sty, _, dty, _ = sig.args
        src_ptr, _, align = _vector_pointer(context, builder, sty, args[0], args[1], 8)
        dst_ptr, _, _ = _vector_pointer(context, builder, dty, args[2], args[3], 8)
        builder.store(builder.load(src_ptr, align=align), dst_ptr, align=align)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _iota8(typingctx, j, dst, d):
    """``dst[d + l] = j + l`` for l = 0..7: one vector store."""
    sig = numba.types.void(j, dst, d)

    def codegen(context, builder, sig, args):
        jty, dty, _ = sig.args
        ptr, vecty, align = _vector_pointer(context, builder, dty, args[1], args[2], 8)
        first = _splat(builder, context.cast(builder, args[0], jty, dty.dtype), vecty)
        builder.store(builder.add(first, ir.Constant(vecty, list(range(8)))), ptr, align=align)
        return context.get_dummy_value()

    return sig, codegen


SEARCH_SHARED = 3  # the fewest particles in a cell for which copying its candidates pays
# the same for the Verlet list's build, in cells of the reach: a lone particle's fallback
# walks 27 of those key by key, dearer than the copy (measured on the thesis lattice at
# 75,000 and skin 0.4 h, 2 threads: 4.1 ms per build at 1, 4.7 at 2, 8.0 at 3), so the
# list is built cell by cell at any density
LIST_SHARED = 1
# the most cells per particle for which numba-parallel with a skin widens its key table to
# the Verlet list's grid (NumbaParallel._widen_table): the counting sort sums those cells
# at every rebuild
LIST_TABLE_PER_PARTICLE = 32
# the fewest particles per cell of h at the initial spacing, (h / spacing)^3, for which the
# driver searches cell by cell (the thesis lattice: 1.17; h = 2 spacings: 8)
CELL_SEARCH_PER_CELL = 3.0
SEARCH_CAP = 1024  # the most candidates (particles in the 27 cells) a cell's search buffers hold
# the spare columns of the positions by axis (the reorder's ``xs``): the search copies
# its candidates 8 at a time and may read up to 7 past a row's last particle
SEARCH_SPARE = 8


@inline
def _exact_rows(x, i, P, hash_id, layout, nz):
    """The first row id of the nine rows of three cells around particle i's cell, and
    whether they are exact: linear keys that are the cell ids themselves (the grid fits
    in the table: ``nz`` > 0, the grid's third cell count) and a cell inside the grid,
    so that each row is one key range holding only its own three cells."""
    cx, cy, cz = _cell(x, i, P.h)
    ux = cx - layout[0]
    uy = cy - layout[1]
    uz = cz - layout[2]
    exact = hash_id == LINEAR and nz > 0 and 1 <= ux <= layout[3] - 2 and 1 <= uy <= layout[4] - 2 and 1 <= uz <= nz - 2
    return exact, _id(cx - 1, cy - 1, cz - 1, layout)


@_compiled(**_PARALLEL)
def parallel_density(x, rho, p, P, hash_id, layout, mask, start, cells, nbr, nbr_count):
    """Density (summation) + pressure, recording the neighbour list (pairs 0 < r < h),
    particle by particle (:func:`_search_one`); x is sorted by key."""
    for i in prange(x.shape[0]):
        count, rho_i = _search_one(x, P, hash_id, layout, mask, start, cells, nbr, i)
        nbr_count[i] = count
        if not CONTINUITY:
            rho[i] = rho_i
        p[i] = pressure(rho[i], P)


@_compiled(**_PARALLEL)
def parallel_density_cells(x, xs, rho, p, P, hash_id, layout, nz, mask, start, cells, nbr, nbr_count, chunks, shared):
    """Density (summation) + pressure, recording the neighbour list (pairs 0 < r < h);
    x is sorted by key, ``xs`` holds the same positions by axis (3, n + ``SEARCH_SPARE``).
    With P = the Verlet list's reach (h + skin, cells of that size) it builds that list
    (its density and pressure at the reach are then scratch).

    Cell by cell, in ``chunks`` runs of the sorted data, one task each.  Where a cell's
    nine rows are exact key ranges (:func:`_exact_rows`) their particles, the candidates
    of every particle in the cell, are copied once into contiguous buffers, 8 at a time
    (:func:`_copy8`; a row's last block runs past its end and the next row overwrites
    the excess).  Each particle's distances to them are one loop that LLVM vectorises,
    the neighbours come out of a bit mask per 64 candidates (:func:`_below64`: one bit
    per r < h, walked set bit by set bit), and the density is summed on the way from
    those distances (the self term in its slot's place: the order of :func:`_search_one`).
    Other cells (other keys, the grid's edge, fewer than ``shared`` particles: the
    caller's ``SEARCH_SHARED`` or ``LIST_SHARED``, more than ``SEARCH_CAP`` candidates)
    walk their cells key by key with the cell-id test (:func:`_search_one`).  The walk
    indexes with unsigned integers, which Numba does not test for negative (wrap-around)
    values.
    """
    n = x.shape[0]
    last = np.uint64(nbr.shape[1] - 1)
    nx = layout[3]
    ny = layout[4]
    x0 = xs[0]
    x1 = xs[1]
    x2 = xs[2]
    for t in prange(chunks):
        bx = np.empty(SEARCH_CAP + 8, x.dtype)  # a row's last copy of 8 may run 7 past the cap
        by = np.empty_like(bx)
        bz = np.empty_like(bx)
        bj = np.empty(SEARCH_CAP + 8, np.int64)
        r2 = np.empty(SEARCH_CAP + 64, x.dtype)  # whole masks of 64
        i = t * n // chunks
        while 0 < i < n and cells[i - 1] == cells[i]:
            i += 1  # the cell began in the chunk before: its task's
        end = (t + 1) * n // chunks
        while i < end:
            c = cells[i]
            i1 = i + 1
            while i1 < n and cells[i1] == c:
                i1 += 1
            exact, row0 = _exact_rows(x, i, P, hash_id, layout, nz)
            exact = exact and i1 - i >= shared
            m = 0
            if exact:
                for dz in range(3):
                    for dy in range(3):
                        row = row0 + nx * (dy + ny * dz)
                        j0 = start[row]
                        k = start[row + 3] - j0
                        exact = exact and m + k <= SEARCH_CAP
                        if exact:
                            for u in range(0, k, 8):
                                _copy8(x0, j0 + u, bx, m + u)
                                _copy8(x1, j0 + u, by, m + u)
                                _copy8(x2, j0 + u, bz, m + u)
                                _iota8(j0 + u, bj, m + u)
                            m += k
            m64 = (m + 63) // 64 * 64
            r2[m:m64] = P.h2  # padding of the masks: never within reach
            for a in range(i, i1):
                if not exact:
                    count, rho_i = _search_one(x, P, hash_id, layout, mask, start, cells, nbr, a)
                else:
                    xa = x0[a]
                    ya = x1[a]
                    za = x2[a]
                    for u in range(m):
                        ex = xa - bx[u]
                        ey = ya - by[u]
                        ez = za - bz[u]
                        r2[u] = ex * ex + ey * ey + ez * ez
                    ua = np.uint64(a)
                    found = np.uint64(0)
                    rho_i = P.h2 - P.h2
                    for b in range(0, m64, 64):
                        bits = _below64(r2, b, P.h2)
                        while bits:
                            u = np.uint64(b) + _cttz(bits)
                            j = bj[u]
                            nbr[ua, min(found, last)] = j
                            found += np.uint64(j != a)
                            if not CONTINUITY:  # the self term too, in its slot's place
                                rho_i += pair_density(P.mass, r2[u], P)
                            bits &= bits - np.uint64(1)
                    count = np.int64(found)
                nbr_count[a] = count
                if not CONTINUITY:
                    rho[a] = rho_i
                p[a] = pressure(rho[a], P)
            i = i1


@inline
def _scan_list(x, P, cells, i, j0, j1, id_lo, id_hi, nbr, count):
    """:func:`_scan` without the density: sorted particles j0..j1-1 whose cell id is in
    [id_lo, id_hi] and within P.h of particle i (P: the Verlet list's reach, h + skin)
    go into i's list."""
    xi0 = x[i, 0]
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    last = nbr.shape[1] - 1
    for j in range(j0, j1):
        c = cells[j]
        if c < id_lo or c > id_hi:
            continue
        rx = xi0 - x[j, 0]
        ry = xi1 - x[j, 1]
        rz = xi2 - x[j, 2]
        r2 = rx * rx + ry * ry + rz * rz
        nbr[i, min(count, last)] = j
        count += (r2 < P.h2) & (j != i)
    return count


@_compiled(**_PARALLEL)
def parallel_list(x, R, cell, split, hash_id, layout, mask, start, cells, nbr, nbr_count):
    """The Verlet list: every pair within R.h (h + skin), x sorted by the keys of cells of
    size ``cell`` = R.h / ``split``.  Of the (2 split + 1)^3 cells around a particle only
    the rows (y, z) whose nearest point lies within R.h are walked, each over its
    2 split + 1 x cells (one key range with the linear key): smaller cells, fewer
    candidates."""
    reach2 = R.h2
    for i in prange(x.shape[0]):
        yi = x[i, 1]
        zi = x[i, 2]
        cx, cy, cz = _cell(x, i, cell)
        # the x cells within reach are cx - split .. cx + split: floor((x -+ R) / cell)
        # is cx -+ split exactly (cell = R / split), and no narrower range is safe in float
        x_lo = cx - split
        x_hi = cx + split
        count = 0
        for dz in range(-split, split + 1):
            z0 = (cz + dz) * cell  # the row's nearest z to the particle
            ez = max(z0 - zi, zi - (z0 + cell), 0.0)
            for dy in range(-split, split + 1):
                y0 = (cy + dy) * cell
                ey = max(y0 - yi, yi - (y0 + cell), 0.0)
                if ey * ey + ez * ez >= reach2:
                    continue  # the whole row is out of reach
                first = _id(x_lo, cy + dy, cz + dz, layout)
                last = first + (x_hi - x_lo)
                k0 = first & mask
                if hash_id == LINEAR and k0 + (x_hi - x_lo) <= mask:
                    count = _scan_list(x, R, cells, i, start[k0], start[k0 + x_hi - x_lo + 1], first, last, nbr, count)
                else:
                    for cxx in range(x_lo, x_hi + 1):
                        k = _key(cxx, cy + dy, cz + dz, hash_id, layout, mask)
                        target = first + cxx - x_lo
                        count = _scan_list(x, R, cells, i, start[k], start[k + 1], target, target, nbr, count)
        nbr_count[i] = count


@_compiled(**_PARALLEL)
def parallel_list_density(x, rho, p, P, nbr, nbr_count, near, near_count, compact):
    """Density (summation: the self term, then the list) + pressure over a given neighbour
    list; with ``compact``, its pairs within h (0 < r < h) into ``near`` / ``near_count``,
    the list the force passes read (a Verlet list also holds the skin's pairs, where the
    kernel, evaluated at min(r^2, h^2), is exactly zero).  Branch-free like :func:`_scan`."""
    last = near.shape[1] - 1
    for i in prange(x.shape[0]):
        rho_i = pair_density(P.mass, P.h2 - P.h2, P)
        count = 0
        for q in range(nbr_count[i]):
            j = np.uint64(nbr[i, q])
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            r2 = min(rx * rx + ry * ry + rz * rz, P.h2)
            rho_i += pair_density(P.mass, r2, P)
            if compact:
                near[i, min(count, last)] = j
                count += r2 < P.h2
        if compact:
            near_count[i] = count
        if not CONTINUITY:
            rho[i] = rho_i
        p[i] = pressure(rho[i], P)


@_compiled(**_PARALLEL)
def max_moved2(x, x_built):
    """The largest squared displacement of any particle since the list was built (f64)."""
    n = x.shape[0]
    d2 = np.zeros(n, np.float64)
    for i in prange(n):
        s = 0.0
        for d in range(3):
            e = np.float64(x[i, d]) - np.float64(x_built[i, d])
            s += e * e
        d2[i] = s
    return d2.max() if n else 0.0


@inline
def _pair(x, i, j):
    """The pair vector r_ij = x_i - x_j and its square length (of the list loops)."""
    rx = x[i, 0] - x[j, 0]
    ry = x[i, 1] - x[j, 1]
    rz = x[i, 2] - x[j, 2]
    return rx, ry, rz, rx * rx + ry * ry + rz * rz


@_compiled(**_PARALLEL)
def parallel_wall_state(x, rho, p, P, nbr, nbr_count, ids, nf):
    """Extrapolated walls (``EXTRAPOLATED_WALLS``): every wall particle's density and
    pressure from the fluid in its neighbour list (pairs within h; physics.wall_state)."""
    for i in prange(x.shape[0]):
        if _fixed(ids, i, nf):
            s_w = P.h2 - P.h2
            s_p = s_w
            for q in range(nbr_count[i]):
                j = np.uint64(nbr[i, q])
                if ids[j] < nf:
                    rx, ry, rz, r2 = _pair(x, i, j)
                    w, wp = pair_wall_share(rho[j], p[j], r2, P.gx * rx + P.gy * ry + P.gz * rz, P)
                    s_w += w
                    s_p += wp
            rho[i], p[i] = wall_state(s_w, s_p, P)


@_compiled(**_PARALLEL)
def parallel_wall_velocity(x, v, P, nbr, nbr_count, ids, nf):
    """No-slip extrapolated walls (``EXTRAPOLATED_WALLS`` and ``NO_SLIP``): every wall
    particle's ghost velocity from the fluid in its neighbour list (pairs within h;
    physics.wall_velocity), into its velocity slot for the force pass (the kick puts it
    back at rest).  A wall slot reads only fluid slots, which nothing writes here."""
    for i in prange(x.shape[0]):
        if _fixed(ids, i, nf):
            s_w = P.h2 - P.h2
            s_x = s_w
            s_y = s_w
            s_z = s_w
            for q in range(nbr_count[i]):
                j = np.uint64(nbr[i, q])
                if ids[j] < nf:
                    _, _, _, r2 = _pair(x, i, j)
                    w = kernel_w(r2, P)  # noqa: F821 - bound by the model
                    s_w += w
                    s_x += w * v[j, 0]
                    s_y += w * v[j, 1]
                    s_z += w * v[j, 2]
            v[i, 0], v[i, 1], v[i, 2] = wall_velocity(s_x, s_y, s_z, s_w)


@inline
def _wall_rates(x, rho, P, nbr, nbr_count, i):
    """A fixed wall particle's share of the force pass: only its density diffusion (its
    acceleration moves nothing); zero without ``DIFFUSION`` and for extrapolated walls,
    whose density follows from the fluid's (``EXTRAPOLATED_WALLS``)."""
    dr = P.h2 - P.h2
    if DIFFUSION and not EXTRAPOLATED_WALLS:
        for q in range(nbr_count[i]):
            j = np.uint64(nbr[i, q])
            rx, ry, rz, r2 = _pair(x, i, j)
            if r2 == 0:
                continue
            gr = P.gx * rx + P.gy * ry + P.gz * rz
            dr += pair_diffusion(P, P.mass, rho[i], rho[j], np.sqrt(r2), r2, gr)
    return dr


@inline
def _pair_accel(P, rho_i, p_i, rho_j, p_j, rx, ry, rz, r2, wx, wy, wz):
    """b's share of a's acceleration and d rho_a / dt, ``(ax, ay, az, drho)``, from the
    pair vector r_ab, its square length r2 (0 < r2 < h^2) and w = v_b - v_a
    (physics.pair_rates)."""
    vr = -(wx * rx + wy * ry + wz * rz)
    gr = P.gx * rx + P.gy * ry + P.gz * rz
    fp, fr, fv, drj = pair_rates(P, P.mass, rho_i, p_i, rho_j, p_j, np.sqrt(r2), r2, vr, gr)
    if VISCOSITY_ALONG_R:
        fp = fp + fr
    return fp * rx + fv * wx, fp * ry + fv * wy, fp * rz + fv * wz, drj


FORCES_BLOCK = 8  # the lanes of the buffered force loop (f32 in 256-bit registers)
FORCES_BUFFERED = 12  # the fewest neighbours for which a particle's force loop is buffered


@_compiled(**_PARALLEL)
def parallel_forces(x, v, rho, p, acc, drho, P, nbr, nbr_count, ids, nf, chunks):
    """Gravity + pressure + viscosity accelerations (and the density diffusion for
    continuity density) over the neighbour list (every pair within h), in ``chunks``
    runs of particles, one task each.  A fixed wall particle (``PARTICLE_WALLS``, id >=
    nf) gets its density diffusion alone and a zero acceleration: its pressure and
    viscous sums would move nothing.

    A particle with at least ``FORCES_BUFFERED`` neighbours copies their positions,
    velocities, densities and pressures into contiguous buffers, padded to a multiple
    of ``FORCES_BLOCK`` with points out of reach: its pair terms are then one loop that
    LLVM vectorises (a coincident or padding pair is evaluated at r = h and its terms
    selected away), and the sums run over the buffered terms in list order.  Fewer
    neighbours: the pair loop straight over the list, which the copy does not pay for.
    """
    n = x.shape[0]
    cap = nbr.shape[1] + FORCES_BLOCK
    for t in prange(chunks):
        # per neighbour: x, y, z, vx, vy, vz, rho, p; then the terms ax, ay, az, drho
        b = np.empty((12, cap), x.dtype)
        for i in range(t * n // chunks, (t + 1) * n // chunks):
            if _fixed(ids, i, nf):
                acc[i, 0] = acc[i, 1] = acc[i, 2] = 0.0
                drho[i] = _wall_rates(x, rho, P, nbr, nbr_count, i)
                continue
            m = nbr_count[i]
            ax = P.gx
            ay = P.gy
            az = P.gz
            dr = P.h2 - P.h2
            if m < FORCES_BUFFERED:
                for q in range(m):
                    j = np.uint64(nbr[i, q])
                    rx, ry, rz, r2 = _pair(x, i, j)
                    if r2 == 0:
                        continue  # a coincident pair exerts no force
                    wx = v[j, 0] - v[i, 0]
                    wy = v[j, 1] - v[i, 1]
                    wz = v[j, 2] - v[i, 2]
                    fx, fy, fz, drj = _pair_accel(P, rho[i], p[i], rho[j], p[j], rx, ry, rz, r2, wx, wy, wz)
                    ax += fx
                    ay += fy
                    az += fz
                    if DIFFUSION:
                        dr += drj
            else:
                for q in range(m):
                    j = np.uint64(nbr[i, q])  # >= 0: unsigned, no wrap-around test
                    b[0, q] = x[j, 0]
                    b[1, q] = x[j, 1]
                    b[2, q] = x[j, 2]
                    b[3, q] = v[j, 0]
                    b[4, q] = v[j, 1]
                    b[5, q] = v[j, 2]
                    b[6, q] = rho[j]
                    b[7, q] = p[j]
                m_pad = (m + FORCES_BLOCK - 1) // FORCES_BLOCK * FORCES_BLOCK
                for q in range(m, m_pad):  # padding: 2 h away, at rest, like i
                    b[0, q] = x[i, 0] + 2.0 * P.h
                    b[1, q] = x[i, 1]
                    b[2, q] = x[i, 2]
                    b[3, q] = b[4, q] = b[5, q] = 0.0
                    b[6, q] = rho[i]
                    b[7, q] = p[i]
                xi0 = x[i, 0]
                xi1 = x[i, 1]
                xi2 = x[i, 2]
                vi0 = v[i, 0]
                vi1 = v[i, 1]
                vi2 = v[i, 2]
                rho_i = rho[i]
                p_i = p[i]
                zero = P.h2 - P.h2
                for q in range(m_pad):
                    rx = xi0 - b[0, q]
                    ry = xi1 - b[1, q]
                    rz = xi2 - b[2, q]
                    r2 = rx * rx + ry * ry + rz * rz
                    near = (r2 > zero) & (r2 < P.h2)
                    fx, fy, fz, drj = _pair_accel(
                        P,
                        rho_i,
                        p_i,
                        b[6, q],
                        b[7, q],
                        rx,
                        ry,
                        rz,
                        r2 if near else P.h2,
                        b[3, q] - vi0,
                        b[4, q] - vi1,
                        b[5, q] - vi2,
                    )
                    b[8, q] = fx if near else zero
                    b[9, q] = fy if near else zero
                    b[10, q] = fz if near else zero
                    if DIFFUSION:
                        b[11, q] = drj if near else zero
                for q in range(m):
                    ax += b[8, q]
                    ay += b[9, q]
                    az += b[10, q]
                    if DIFFUSION:
                        dr += b[11, q]
            acc[i, 0] = ax
            acc[i, 1] = ay
            acc[i, 2] = az
            if CONTINUITY:
                drho[i] = dr


@_compiled(**_PARALLEL)
def parallel_continuity(x, v, drho, P, nbr, nbr_count):
    """Continuity density: adds sum_b m_b v_ab . grad W (after the kick) to drho."""
    for i in prange(x.shape[0]):
        dr = P.h2 - P.h2
        for q in range(nbr_count[i]):
            j = np.uint64(nbr[i, q])
            rx, ry, rz, r2 = _pair(x, i, j)
            if r2 == 0:
                continue
            vr = (v[i, 0] - v[j, 0]) * rx + (v[i, 1] - v[j, 1]) * ry + (v[i, 2] - v[j, 2]) * rz
            dr += pair_continuity_rate(P.mass, np.sqrt(r2), r2, vr, P)
        drho[i] += dr


@_compiled(**_PARALLEL)
def max_norms(v, acc, ids, nf):
    """(max |v|, max |a|) over the moving particles, for the adaptive time step."""
    n = v.shape[0]
    vm = np.zeros(n, np.float64)
    am = np.zeros(n, np.float64)
    for i in prange(n):
        if not _fixed(ids, i, nf):  # a fixed wall's entries stay 0
            vm[i] = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
            am[i] = acc[i, 0] * acc[i, 0] + acc[i, 1] * acc[i, 1] + acc[i, 2] * acc[i, 2]
    return np.sqrt(vm.max()), np.sqrt(am.max())


# ============================================================================
# One compiled set of kernels per model
# ============================================================================
_GRID = {f.__name__: f for f in (_grid.cell_coordinate, _grid.cell_id, _grid.prime_key, _grid.linear_key)}


@functools.cache
def build(model: Model) -> types.SimpleNamespace:
    """The kernels of this module compiled for ``model``: its formulas bound in, its
    flags as compile-time constants, cached on disk in a folder of the model's own
    (``<cache>/<model key hash>``), since Numba keys its cache on the source only."""
    import hashlib

    digest = hashlib.sha1(model.key.encode()).hexdigest()[:12]
    folder = os.path.join(_cache_dir(), digest)
    options = {name: opts for name, (_f, opts) in _SOURCES.items()}

    def wrap(name, f):
        # A qualified name of its own for every compiled function of every model.  Numba
        # names a function's cache files after it (the variants of one source,
        # serial_integrate and parallel_integrate, get one entry each: files
        # numba_cpu.<name>-<model>-<line>.*), and its runtime environment (the constants a
        # compiled function reads, e.g. the dtype of the array it returns) after it and a
        # counter of the compiling process: two models' copies under one name, compiled by
        # two processes and loaded by a third, shared one environment
        # ("NRT_adapt_ndarray_to_python: 'descr' is NULL").
        f.__qualname__ = f"{name}-{digest}"
        return njit(**options.get(name, _inline))(f)

    base = {**vars(_grid), **vars(_phys), **globals()}
    functions = {**_GRID, **_phys.COMPILED, **{n: f for n, (f, _o) in _SOURCES.items()}}
    saved = numba.config.CACHE_DIR
    # Numba picks a function's cache folder when it is decorated
    numba.config.CACHE_DIR = folder
    try:
        ns = _model.namespace(model, functions, wrap, base)
    finally:
        numba.config.CACHE_DIR = saved
    _rebuild_unreadable_cache(ns)
    return types.SimpleNamespace(**{n: ns[n] for n in _SOURCES}, cache_dir=folder)


# ============================================================================
# Driver classes
# ============================================================================


class _NumbaDriver(Driver):
    def __init__(self, scene):
        super().__init__(scene)
        self.dtype = np.dtype(scene.dtype)
        self.model = _model.resolve(scene)
        self.kern = build(self.model)
        self.mirror = self.model.flag("MIRROR")
        self.extrapolated = self.model.flag("EXTRAPOLATED_WALLS")
        # no-slip extrapolated walls: their ghost velocities before each force pass
        self.no_slip_walls = self.extrapolated and self.model.flag("NO_SLIP")
        self.P = _phys.step_params(scene)
        self.hash_id = _grid.key_id(scene.hash)
        *layout, mask = _grid.grid_params(*_walls.grid_box(scene), scene.h, scene.table_size)
        self.layout = np.array(layout, dtype=np.int64)
        self.table_size = scene.table_size
        self.mask = np.int64(mask)
        n = self.n_total
        self.acc = np.zeros((n, 3), self.dtype)
        self.drho = np.zeros(n, self.dtype)
        self.p = np.zeros(n, self.dtype)
        self.keys = np.zeros(n, np.int64)
        self.cells = np.zeros(n, np.int64)
        x, v = scene.initial_state()
        self.set_state(x, v)

    def _set_all(self, x, v, rho):
        self.x = np.array(x, dtype=self.dtype, order="C")
        self.v = np.array(v, dtype=self.dtype, order="C")
        # the carried density (continuity); zeros for the density pass to fill (summation)
        self.rho = np.zeros(self.n_total, self.dtype) if rho is None else np.array(rho, dtype=self.dtype)
        # ids[s]: the particle in slot s (walls: ids >= n_fluid)
        self.ids = np.arange(self.n_total, dtype=np.int64)

    def info(self) -> dict:
        d = super().info()
        d.update(
            backend="numba",
            arch="cpu",
            numba_version=numba.__version__,
            threads=self.threads(),
            table_size=self.table_size,
        )
        try:
            d["threading_layer"] = numba.threading_layer()
        except ValueError:  # no parallel function has run in this process
            d["threading_layer"] = None
        return d

    def threads(self) -> int:
        return 1

    def _forces_params(self):
        """Step parameters with the gravity of the current time (ramp)."""
        if self.scene.gravity_ramp_s <= 0:
            return self.P
        t = self.dtype.type
        gx, gy, gz = self.gravity_now()
        return self.P._replace(gx=t(gx), gy=t(gy), gz=t(gz))

    def _integrate_params(self):
        """Step parameters with this step's dt (adaptive mode); advances the clock."""
        P, dt = self.P, self.scene.dt
        if self.scene.dt_mode == "adaptive":
            v_max, a_max = self.kern.max_norms(self.v, self.acc, self.ids, self.n_fluid)
            dt = self.dt_now(float(v_max), float(a_max))
            P = P._replace(dt=self.dtype.type(dt))
        # the clock in float64, as the Taichi drivers keep it: a float32 dt would take
        # 401 steps of 0.005 s to reach t = 2 s where they take 400
        self._advance_clock(float(dt))
        return P


class NumbaSerial(_NumbaDriver):
    """Thesis-faithful CPU baseline: one thread, comparison sort, three neighbour walks."""

    name = "numba-serial"
    description = "single-threaded Numba, thesis kernel order, argsort of cell keys"

    def __init__(self, scene):
        super().__init__(scene)
        self.cell_start = np.full(self.table_size, -1, np.int64)
        self.cell_end = np.zeros(self.table_size, np.int64)
        self.counts = np.zeros(self.n_total, np.int64)
        self.order = np.arange(self.n_total)

    def _grid(self):
        self.order = self.kern.serial_grid(
            self.x, self.P, self.hash_id, self.layout, self.mask, self.keys, self.cells, self.cell_start, self.cell_end
        )

    def _table(self):
        """The grid as the walks read it: argsorted slots, buckets cell_start .. cell_end."""
        return Table(
            self.hash_id,
            self.layout,
            self.mask,
            self.cells,
            self.order,
            self.cell_start,
            self.cell_end,
            0,
            True,
            self.P.h,
            self.ids,
            self.n_fluid,
        )

    def _arrays(self):
        return self.x, self.v, self.rho, self.p, self.acc, self.drho

    def _density(self):
        self.kern.serial_density(*self._arrays(), self.P, self._table(), self.counts)
        if self.extrapolated:
            self.kern.serial_wall_state(*self._arrays()[:4], self._forces_params(), self._table())

    def _forces(self):
        P = self._forces_params()
        if self.no_slip_walls:
            self.kern.serial_wall_velocity(*self._arrays()[:4], P, self._table())
        self.kern.serial_forces(*self._arrays(), P, self._table())

    def _integrate(self):
        P = self._integrate_params()
        k = self.kern
        if not self.continuity:
            k.serial_integrate(self.x, self.v, self.acc, self.ids, self.n_fluid, P)
            return
        k.serial_kick(self.v, self.acc, self.ids, self.n_fluid, P)
        k.serial_continuity(*self._arrays(), P, self._table())
        k.serial_drift(self.x, self.v, self.rho, self.drho, self.ids, self.n_fluid, P)

    def _state_all(self) -> State:
        self._grid()
        self._density()
        return State(self.x.copy(), self.v.copy(), self.rho.copy(), self.p.copy())

    def neighbours_mean(self) -> float:
        return float(self.counts[: self.n_fluid].mean())

    def neighbour_counts(self) -> np.ndarray:
        """Neighbours (0 < r < h) per particle (walls included) from the last density
        pass, particle order."""
        return self.counts.copy()


def _reach(scene) -> float:
    """The Verlet list's reach: h + skin, widened by a relative 1e-5 so that a pair's
    round-off at the edge of the reach cannot drop a neighbour."""
    return (scene.h + scene.skin) * (1.0 + 1e-5)


class NumbaParallel(_NumbaDriver):
    """Optimised CPU: prange, counting sort, key-ordered data, neighbour list.

    With ``scene.skin`` > 0 the neighbour list is a Verlet list: every pair within
    h + skin; the sort, the reorder and the list are redone (in the ``grid`` stage) only
    when some particle has moved more than skin / 2 since the last build, and between
    builds the density and force passes read the same list (the kernels are zero beyond
    h: the same pairs as a new list every step).  ``info()["list_rebuilds"]``: the lists
    built since the last :meth:`set_state`.  Without a skin the density pass searches
    cell by cell where cells are crowded (:func:`parallel_density_cells`), particle by
    particle otherwise; with one, the list is built the same way at the reach, in cells
    of the reach, wherever linear keys are those cells' ids (the key table widened to
    their grid, :meth:`_widen_table`) and the walls are not mirrors, else particle by
    particle (:func:`parallel_list`).  ``info()["search"]`` says which ("cells",
    "particles", "verlet, built cell by cell", "verlet, built particle by particle")."""

    name = "numba-parallel"
    description = "multi-threaded Numba (prange), counting sort, reordered data, neighbour list"

    def __init__(self, scene):
        super().__init__(scene)
        n = self.n_total
        if scene.skin > 0:
            self._widen_table(scene)
        self.start = np.zeros(self.table_size + 1, np.int64)
        self.fill = np.zeros(self.table_size, np.int64)  # the counting sort's scratch
        self.perm = np.zeros(n, np.int64)
        self.nbr = np.zeros((n, 32), np.int32)  # grows if a particle has more neighbours
        self.nbr_count = np.zeros(n, np.int64)
        # Without a skin, the search cell by cell (parallel_density_cells) where linear keys
        # are the cell ids themselves (the grid fits in the table; exact_nz: the grid's
        # third cell count) and a cell holds enough particles, at the initial spacing, to
        # share the copy of its candidates; particle by particle otherwise
        nz, fits, self.keys_used = self._grid_fit(scene.h)
        self.exact_nz = nz if fits else 0
        crowded = (scene.h / scene.spacing) ** 3 >= CELL_SEARCH_PER_CELL
        self.by_cell = fits and crowded and scene.skin <= 0
        self.chunks = max(1, min(n, 256))  # its tasks: contiguous runs of sorted particles
        self._spare = (
            np.empty_like(self.x),
            np.empty_like(self.v),
            np.empty_like(self.rho),
            np.empty_like(self.ids),
            np.empty_like(self.cells),
        )
        self.skin = float(scene.skin)
        if self.skin > 0:
            t = self.dtype.type
            reach = _reach(scene)
            self.R = self.P._replace(h=t(reach), h2=t(reach * reach))
            # the list built cell by cell (the search of parallel_density_cells at the reach,
            # in cells of the reach) where linear keys are the ids of those cells (the grid
            # fits in the table, _widen_table) and the walls are not mirrors; at any density
            # (LIST_SHARED); else particle by particle (parallel_list) in cells of half the
            # reach (fewer candidates per particle), or of the reach itself under mirror
            # walls, whose ghost walks visit the 27 cells around an image
            nz, fits, _used = self._grid_fit(reach)
            self.list_by_cell = fits and not self.mirror
            self.list_nz = nz if self.list_by_cell else 0
            self.split = 1 if self.mirror or self.list_by_cell else 2
            if self.list_by_cell:  # what the search cell by cell writes beside the list
                self._list_rho = np.zeros(n, self.dtype)
                self._list_p = np.zeros(n, self.dtype)
            self.list_cell = t(reach / self.split)
            self.C = self.P._replace(h=self.list_cell, h2=self.list_cell * self.list_cell)
            *layout, _mask = _grid.grid_params(*_walls.grid_box(scene), reach / self.split, scene.table_size)
            self.list_layout = np.array(layout, dtype=np.int64)
            *_fit, self.list_keys_used = self._grid_fit(reach / self.split)
            self.x_built = np.zeros_like(self.x)
            # the Verlet list's pairs within h at the current positions (the density pass's)
            self.near = np.zeros_like(self.nbr)
            self.near_count = np.zeros(n, np.int64)
        # the sorted positions by axis, which the reorder writes for the searches cell by cell
        self.xs = np.zeros((3, n + SEARCH_SPARE if self._by_axis() else 0), self.dtype)

    def _by_axis(self) -> bool:
        """Whether a search cell by cell reads the positions by axis (``xs``)."""
        return self.by_cell or (self.skin > 0 and self.list_by_cell)

    def _widen_table(self, scene) -> None:
        """With a skin and linear keys, a key table of the Verlet list's grid (cells of the
        reach) where the scene's is smaller and the grid has at most ``LIST_TABLE_PER_PARTICLE``
        cells per particle: then its keys are the cell ids and the list is built cell by
        cell.  With a skin the driver sorts by the list's cells only, so the table is the
        list's alone (``info()["table_size"]`` says which ran)."""
        if self.hash_id != _grid.LINEAR or self.mirror:
            return
        *_o, nx, ny, nz = _grid.grid_layout(*_walls.grid_box(scene), _reach(scene))
        cells = nx * ny * nz
        if self.table_size < cells <= LIST_TABLE_PER_PARTICLE * self.n_total:
            self.table_size = 1 << (cells - 1).bit_length()  # a power of 2: keys are id & mask
            self.mask = np.int64(self.table_size - 1)

    def _grid_fit(self, cell: float) -> tuple[int, bool, int]:
        """The grid of cells of size ``cell``: its third cell count, whether its linear keys
        are the cell ids themselves (linear key, the grid fits in the table), and how many
        keys the counting sort sums (the grid's cells if so, else the whole table)."""
        *_o, nx, ny, nz = _grid.grid_layout(*_walls.grid_box(self.scene), cell)
        fits = self.hash_id == _grid.LINEAR and nx * ny * nz <= self.table_size
        return nz, fits, nx * ny * nz if fits else self.table_size

    def threads(self) -> int:
        return numba.get_num_threads()

    def info(self) -> dict:
        d = super().info()
        search = "cells" if self.by_cell else "particles"
        if self.skin > 0:
            search = "verlet, built " + ("cell by cell" if self.list_by_cell else "particle by particle")
        d.update(skin=self.skin, list_rebuilds=self.list_rebuilds, search=search)
        return d

    def _set_all(self, x, v, rho):
        # data is kept in key order internally; ids[s] is the particle in sorted slot s
        super()._set_all(x, v, rho)
        self._built = False  # a new state needs a new list
        self.list_rebuilds = 0

    def _grid(self):
        if self.skin <= 0:
            self._sort(self.P, self.layout, self.keys_used)
            self.list_rebuilds += 1  # the density pass builds the list afresh
            return
        if self._built and self.kern.max_moved2(self.x, self.x_built) <= (0.5 * self.skin) ** 2:
            return  # no particle has moved more than skin / 2: the list still holds
        self._sort(self.C, self.list_layout, self.list_keys_used)
        self._build_list()

    def _sort(self, P, layout, used):
        """Keys (cells of size P.h), counting sort (keys expected below ``used``),
        particle data into key order."""
        k = self.kern
        k.parallel_keys(self.x, P, self.hash_id, layout, self.mask, self.keys, self.cells)
        k.counting_sort(self.keys, self.start, self.perm, self.fill, used)
        x2, v2, rho2, ids2, cells2 = self._spare
        k.parallel_gather(
            self.perm,
            self.x,
            self.v,
            self.rho,
            self.ids,
            self.cells,
            x2,
            v2,
            rho2,
            ids2,
            cells2,
            self.xs,
            self._by_axis(),
        )
        if self.continuity:  # else the summation density is recomputed: nothing to carry
            self.rho, rho2 = rho2, self.rho
        self._spare = (self.x, self.v, rho2, self.ids, self.cells)
        self.x, self.v, self.ids, self.cells = x2, v2, ids2, cells2

    def _build_list(self):
        """The Verlet list (pairs within h + skin) of the sorted data, and where they were."""
        k = self.kern
        grid = (self.hash_id, self.list_layout)
        while True:
            table = (self.mask, self.start, self.cells, self.nbr, self.nbr_count)
            if self.list_by_cell:  # its density at the reach is scratch: the density pass sums h's
                k.parallel_density_cells(
                    self.x,
                    self.xs,
                    self._list_rho,
                    self._list_p,
                    self.R,
                    *grid,
                    self.list_nz,
                    *table,
                    self.chunks,
                    LIST_SHARED,
                )
            else:
                k.parallel_list(self.x, self.R, self.list_cell, self.split, *grid, *table)
            most = int(self.nbr_count.max())
            if most < self.nbr.shape[1]:  # the last slot is scratch for non-neighbours
                break
            self.nbr = np.zeros((self.n_total, max(most + 8, 2 * self.nbr.shape[1])), np.int32)
        np.copyto(self.x_built, self.x)
        self._built = True
        self.list_rebuilds += 1

    def _density(self):
        k = self.kern
        if self.skin > 0:  # over the Verlet list of the grid stage
            if self.near.shape[1] < self.nbr.shape[1]:  # the Verlet list grew
                self.near = np.zeros_like(self.nbr)
            k.parallel_list_density(
                self.x, self.rho, self.p, self.P, self.nbr, self.nbr_count, self.near, self.near_count, True
            )
        else:
            self._search_density()
        if self.mirror and not self.continuity:
            self._add_ghosts(self.P, DENSITY)  # and the EOS again
        if self.extrapolated:  # the walls' pressures from the fluid's, before the forces
            k.parallel_wall_state(
                self.x, self.rho, self.p, self._forces_params(), *self._pairs(), self.ids, self.n_fluid
            )

    def _search_density(self):
        """Density and pressure, and the neighbour list (within h) found on the way."""
        k = self.kern
        grid = (self.hash_id, self.layout)
        while True:
            table = (self.mask, self.start, self.cells, self.nbr, self.nbr_count)
            if self.by_cell:
                k.parallel_density_cells(
                    self.x, self.xs, self.rho, self.p, self.P, *grid, self.exact_nz, *table, self.chunks, SEARCH_SHARED
                )
            else:
                k.parallel_density(self.x, self.rho, self.p, self.P, *grid, *table)
            most = int(self.nbr_count.max())
            if most < self.nbr.shape[1]:  # the last slot is scratch for non-neighbours
                break
            # the list overflowed: grow it and redo the pass (rare: it only grows)
            self.nbr = np.zeros((self.n_total, max(most + 8, 2 * self.nbr.shape[1])), np.int32)

    def _pairs(self):
        """The neighbour list the force passes read: every pair 0 < r < h (of a Verlet
        list, its pairs within h that the density pass found)."""
        return (self.near, self.near_count) if self.skin > 0 else (self.nbr, self.nbr_count)

    def _add_ghosts(self, P, what):
        """Mirror walls: the ghosts' share of ``what``, walked around each particle's
        images in the key-sorted data (buckets start[key] .. start[key + 1])."""
        verlet = self.skin > 0
        layout, cell = (self.list_layout, self.list_cell) if verlet else (self.layout, self.P.h)
        table = Table(
            self.hash_id,
            layout,
            self.mask,
            self.cells,
            self.cells,
            self.start,
            self.start,
            1,
            False,
            cell,
            self.ids,
            self.n_fluid,
        )
        self.kern.parallel_add_ghosts(self.x, self.v, self.rho, self.p, self.acc, self.drho, P, table, what)

    def _forces(self):
        P = self._forces_params()
        k = self.kern
        if self.no_slip_walls:
            k.parallel_wall_velocity(self.x, self.v, P, *self._pairs(), self.ids, self.n_fluid)
        k.parallel_forces(
            self.x,
            self.v,
            self.rho,
            self.p,
            self.acc,
            self.drho,
            P,
            *self._pairs(),
            self.ids,
            self.n_fluid,
            self.chunks,
        )
        if self.mirror:
            self._add_ghosts(P, PRESSURE)
            self._add_ghosts(P, VISCOSITY)

    def _integrate(self):
        P = self._integrate_params()
        k = self.kern
        if not self.continuity:
            k.parallel_integrate(self.x, self.v, self.acc, self.ids, self.n_fluid, P)
            return
        k.parallel_kick(self.v, self.acc, self.ids, self.n_fluid, P)
        k.parallel_continuity(self.x, self.v, self.drho, P, *self._pairs())
        if self.mirror:
            self._add_ghosts(P, CONTINUITY_RATE)
        k.parallel_drift(self.x, self.v, self.rho, self.drho, self.ids, self.n_fluid, P)

    def _state_all(self) -> State:
        self._grid()
        self._density()
        return State(*in_particle_order(self.ids, self.x, self.v, self.rho, self.p))

    def neighbours_mean(self) -> float:
        return float(self._pairs()[1][self.ids < self.n_fluid].mean())

    def neighbour_lists(self) -> list[np.ndarray]:
        """Neighbours (0 < r < h) of every particle from the last density pass, particle order
        (of a Verlet list, the pairs within h at the current positions)."""
        lists = [None] * self.n_total
        near, count = self._pairs()
        for s in range(self.n_total):
            lists[self.ids[s]] = np.sort(self.ids[near[s, : count[s]]])
        return lists


def _rebuild_unreadable_cache(namespace: dict) -> None:
    """A cache entry that cannot be read (truncated, garbage) is rebuilt, not fatal.

    Wraps the cache of every compiled function in ``namespace`` (one model's, :func:`build`): a failed load prints
    one warning line (once per cache folder), resets that function's entry
    (``Cache.flush``) and loads once more, which now misses, so Numba compiles the
    function afresh and saves a good entry.
    """
    import sys

    from numba.core.dispatcher import Dispatcher

    warned = set()

    def guard(cache):
        load = cache.load_overload

        def load_overload(sig, target_context):
            try:
                return load(sig, target_context)
            except Exception as exc:  # noqa: BLE001 - any unreadable entry
                folder = cache._cache_path
                if folder not in warned:
                    warned.add(folder)
                    print(
                        f"sphbench: warning: unreadable Numba cache in {folder} "
                        f"({type(exc).__name__}: {' '.join(str(exc).split())}); rebuilding it",
                        file=sys.stderr,
                    )
                cache.flush()  # Numba's own reset of this function's entry
                return load(sig, target_context)

        cache.load_overload = load_overload

    for obj in list(namespace.values()):
        cache = getattr(obj, "_cache", None)
        if isinstance(obj, Dispatcher) and hasattr(cache, "_cache_path"):
            guard(cache)
