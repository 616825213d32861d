"""Taichi drivers (GPU, or Taichi's CPU backend where there is no GPU).

``taichi-hostsort``
    The thesis's GPU version (thesis 4.2): the step as its fixed sequence of
    kernels (clear forces, compute keys, clear cell start, build cell start,
    density, pressure, pressure force, viscosity, integrate, boundary
    collisions) with the cell-key sort done on the host every step: keys
    copied device -> host, sorted with NumPy, indices copied host -> device.
    The copies are inside the timed step, as in the thesis.

``taichi``
    Everything on the device (the thesis's future work, 6.4): a counting sort
    (atomic count per key, exclusive prefix sum by a two-level block scan of
    our own, which also runs on the CPU backend where Taichi's
    ``PrefixSumExecutor`` does not, scatter, then each bucket put in index
    order so the result is deterministic), particle data reordered by key,
    and pressure + viscosity in one neighbour walk.

The formulas are those of :mod:`sph_core.sim.physics` and :mod:`sph_core.sim.grid`,
compiled with ``ti.func`` (the grid's ``floor`` bound to ``ti.floor``).

Taichi has one runtime per process: a driver asks for (arch, precision) and
the runtime is (re)initialised when they change; drivers built on an earlier
runtime then refuse to run (``RuntimeError``).  Drivers of different particle
counts share a runtime (all data are ndarrays, passed to kernels as arguments).
Compilation happens in ``warm_up`` (outside any clock); ``sync`` is ``ti.sync()``.

The sort kernels, which read no model (the host sort's cell start table, the device's
counting sort), are in :mod:`sph_core.sim.drivers.taichi_sort`.
"""
# no "from __future__ import annotations": Taichi reads kernel annotations as objects

import collections
import contextlib
import functools
import os
import sys
import types

import numpy as np

# keep stdout clean for --json: no import banner
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
import taichi as ti

from sph_core.machine import devices as _devices
from sph_core.machine import hardware as _hardware
from sph_core.sim import grid as _grid
from sph_core.sim import model as _model
from sph_core.sim import physics as _phys
from sph_core.sim import walls as _walls
from sph_core.sim.drivers.base import Driver, DriverUnavailable, State, in_particle_order
from sph_core.sim.drivers.taichi_sort import (
    SCAN_BLOCK,
    k_add_block_offsets,
    k_build_cell_start,
    k_clear_cell_start,
    k_count,
    k_fill,
    k_order_buckets,
    k_scan_block_sums,
    k_scan_blocks,
    k_scatter,
)

# The names bound in each model's compiled namespace (sph_core.sim.model.namespace): the
# model's flags and formulas and the pair terms.  Imported so that the linter checks
# every other name; the compiled copies read the namespace's own.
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

ARCHES = ("auto", "cuda", "vulkan", "metal", "cpu")
_GPU_ORDER = ("cuda", "vulkan", "metal")


# ----------------------------------------------------------------------------
# formulas, compiled by Taichi from the one source
# ----------------------------------------------------------------------------
def _tifunc(f, **globals_):
    """ti.func of a physics/grid function, with some of its globals rebound."""
    return ti.func(_phys.with_globals(f, **globals_))


collide_axis = _tifunc(_phys.collide_axis)
cell_coordinate = _tifunc(_grid.cell_coordinate, floor=ti.floor)
cell_id = _tifunc(_grid.cell_id)
prime_key = _tifunc(_grid.prime_key)
linear_key = _tifunc(_grid.linear_key, cell_id=cell_id)

PRIME, LINEAR = _grid.PRIME, _grid.LINEAR
MIRROR_IMAGES = _phys.MIRROR_IMAGES
# what a neighbour walk sums (bits: a force walk may sum pressure and viscosity at once;
# WALL_STATE: an extrapolated wall particle's sums over the fluid; WALL_DIFFUSION: a fixed
# wall particle's density diffusion alone; WALL_VELOCITY: a no-slip extrapolated wall
# particle's velocity sums over the fluid)
DENSITY, PRESSURE, VISCOSITY, CONTINUITY_RATE, WALL_STATE, WALL_DIFFUSION, WALL_VELOCITY = 0, 1, 2, 4, 8, 16, 32


class StepStruct:
    """The annotation of a model kernel's ``P``: :func:`build` puts in its place the
    struct type of :class:`~sph_core.sim.physics.StepParams` in the runtime's precision, so
    every constant reaches the kernels as one struct argument."""


# The compile-time choices of a neighbour-walk kernel (a ti.template() argument): the key
# function (PRIME or LINEAR), the buckets (counting sort, or the host sort's cell
# start/end table), the terms it sums (DENSITY, PRESSURE | VISCOSITY, ...) and whether the
# force walk skips the fixed wall particles' own sums (``skip_walls``: the device driver)
Walk = collections.namedtuple("Walk", "hash_id counting terms skip_walls")
# What a walk reads, grouped at compile time (ti.static) so the ti.funcs take one
# argument for each: the particle arrays (with the particle in each slot, ``ids``, of
# which those below ``nf`` are fluid: read by the WALL_STATE walk only), and the grid (the arrays of its buckets, the
# layout vector (ox, oy, oz, nx, ny, mask), the key function and the bucket kind)
Particles = collections.namedtuple("Particles", "x v rho p ids nf")
Cells = collections.namedtuple("Cells", "order cells start end layout hash_id counting")
# The grid's arrays as one kernel argument (a Taichi argument pack of ndarrays, i32): the
# slots in key order, each slot's cell id, the buckets' starts and ends (the host sort's
# cell table; the counting sort's starts alone, ``end`` then unread) and the layout
# vector (ox, oy, oz, nx, ny, mask)
_I32 = ti.types.ndarray(dtype=ti.i32, ndim=1)
GridPack = ti.types.argpack(order=_I32, cells=_I32, start=_I32, end=_I32, g=_I32)


# ----------------------------------------------------------------------------
# backend probing and the runtime
# ----------------------------------------------------------------------------
def probe_arch(arch: str) -> tuple[bool, str]:
    """Can Taichi start on ``arch`` here?  Probed in a subprocess, because a
    failed GPU init can crash the process (``ti.gpu`` segfaults without a GPU);
    see :func:`sph_core.machine.devices.taichi_backend`, which also names the device."""
    b = _devices.taichi_backend(arch)
    return b["starts"], b["reason"]


def resolve_arch(arch: str) -> str:
    """Map ``auto`` to the best real GPU present (CUDA, then Vulkan on a device that
    is not the CPU, then Metal), else ``cpu``; check the others (``vulkan`` on a
    software device runs, labelled as such)."""
    if arch not in ARCHES:
        raise ValueError(f"arch must be one of {', '.join(ARCHES)}, got {arch!r}")
    if arch == "auto":
        for candidate in _GPU_ORDER:
            b = _devices.taichi_backend(candidate)
            if b["starts"] and b["is_gpu"]:
                return candidate
        return "cpu"
    ok, why = probe_arch(arch)
    if not ok:
        raise DriverUnavailable(why)
    return arch


# The process's Taichi runtime: an instance, not class attributes, so that the code
# fingerprint (sph_core.study.fingerprint), which hashes a module's classes and constants by
# value, does not change when a driver initialises Taichi
_runtime = types.SimpleNamespace(generation=0, key=None)  # key: (arch, precision)


def ensure_runtime(arch: str, precision: str) -> int:
    """Initialise Taichi for (arch, precision) if it is not already; return the generation."""
    key = (arch, precision)
    if _runtime.key != key:
        if _runtime.key is not None:
            ti.reset()
        with contextlib.redirect_stdout(sys.stderr):  # its "Starting on arch" line
            ti.init(
                arch=getattr(ti, arch),
                default_fp=ti.f32 if precision == "f32" else ti.f64,
                default_ip=ti.i32,
                enable_fallback=False,
                log_level=ti.WARN,
                random_seed=0,
            )
        _runtime.key = key
        _runtime.generation += 1
    return _runtime.generation


def arch_used() -> str:
    return ti.lang.impl.current_cfg().arch.name


# ----------------------------------------------------------------------------
# kernels
# ----------------------------------------------------------------------------
@ti.func
def _cell_of(p, h):
    return ti.Vector([cell_coordinate(p[0], h), cell_coordinate(p[1], h), cell_coordinate(p[2], h)])


@ti.func
def _id(c, g: ti.template()):
    return cell_id(c[0], c[1], c[2], g[0], g[1], g[2], g[3], g[4])


@ti.func
def _key(c, g: ti.template(), hash_id: ti.template()):
    k = 0
    if ti.static(hash_id == LINEAR):
        k = linear_key(c[0], c[1], c[2], g[0], g[1], g[2], g[3], g[4], g[5])
    else:
        k = prime_key(c[0], c[1], c[2], g[5])
    return k


@ti.kernel
def k_keys(
    x: ti.types.ndarray(),
    h: float,
    g: ti.types.ndarray(),
    hash_id: ti.template(),
    keys: ti.types.ndarray(),
    cells: ti.types.ndarray(),
):
    gg = ti.Vector([g[0], g[1], g[2], g[3], g[4], g[5]])
    for i in x:
        c = _cell_of(x[i], h)
        keys[i] = _key(c, gg, hash_id)
        cells[i] = _id(c, gg)


@ti.kernel
def k_fill_float(a: ti.types.ndarray(), value: float):
    for k in a:
        a[k] = value


@ti.func
def _bucket(k, start: ti.template(), end: ti.template(), counting: ti.template()):
    lo = 0
    hi = 0
    if ti.static(counting):
        lo = start[k]
        hi = start[k + 1]
    else:
        lo = start[k]
        hi = end[k]
        if lo < 0:
            hi = lo
    return lo, hi


# ----------------------------------------------------------------------------
# the model's kernels: plain functions here, compiled per model by build()
# ----------------------------------------------------------------------------
_FUNCS: dict = {}
_KERNELS: dict = {}


def _func(f):
    _FUNCS[f.__name__] = f
    return f


def _kernel(f):
    _KERNELS[f.__name__] = f
    return f


@_func
def _image(xi, vi, img, P):
    """Image ``img`` of a particle in the walls (physics.mirror_axis per axis; img = 0:
    the particle itself): returns (point, velocity, reflection, exists)."""
    lo = ti.Vector([P.lo_x, P.lo_y, P.lo_z])
    hi = ti.Vector([P.hi_x, P.hi_y, P.hi_z])
    q = xi
    u = vi
    s = ti.Vector([1.0, 1.0, 1.0])
    ok = 1
    for d in ti.static(range(3)):
        c, sd, okd = mirror_axis(xi[d], lo[d], hi[d], P.h, (img >> d) & 1)
        q[d] = c
        s[d] = sd
        u[d] = sd * vi[d]
        ok = ok & okd
    return q, u, s, ok


@_func
def _walk(i, q, u, s, self_j, D: ti.template(), T: ti.template(), P, what: ti.template()):
    """The particles within h of the point q (27 cells of the grid T) seen from particle
    i (arrays D): returns (rho, neighbours, 0, 0) for ``what`` = DENSITY, the sums of
    physics.pair_wall_share over the fluid in the first two for WALL_STATE, (sum v W,
    sum W) over the fluid for WALL_VELOCITY, else the
    PRESSURE and/or VISCOSITY acceleration in the image frame and, in the 4th component,
    the density diffusion (with the pressure) or the CONTINUITY_RATE.  q, u, s: x[i],
    v[i] and (1, 1, 1) (self_j = i), or one of i's images in the walls with its
    reflection (self_j = -1: b stands for its ghost, and the particle's own ghost
    counts)."""
    out = ti.Vector([0.0, 0.0, 0.0, 0.0])
    c = _cell_of(q, P.h)
    for dz, dy, dx in ti.static(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
        cc = c + ti.Vector([dx, dy, dz])
        target = _id(cc, T.layout)
        b0, b1 = _bucket(_key(cc, T.layout, T.hash_id), T.start, T.end, T.counting)
        for sl in range(b0, b1):
            j = sl
            if ti.static(not T.counting):
                j = T.order[sl]
            if T.cells[j] == target:
                r = q - D.x[j]
                r2 = r.dot(r)
                if ti.static(what == WALL_STATE):
                    if r2 < P.h2 and D.ids[j] < D.nf:
                        gr = P.gx * r[0] + P.gy * r[1] + P.gz * r[2]
                        w, wp = pair_wall_share(D.rho[j], D.p[j], r2, gr, P)
                        out[0] += w
                        out[1] += wp
                elif ti.static(what == WALL_VELOCITY):
                    if r2 < P.h2 and D.ids[j] < D.nf:
                        w = kernel_w(r2, P)  # noqa: F821 - bound by the model
                        out += ti.Vector([w * D.v[j][0], w * D.v[j][1], w * D.v[j][2], w])
                elif ti.static(what == DENSITY):
                    if r2 < P.h2:
                        out[0] += pair_density(P.mass, r2, P)
                        if j != self_j:
                            out[1] += 1.0
                elif j != self_j and 0 < r2 < P.h2:
                    rl = ti.sqrt(r2)
                    rho_j = D.rho[j]
                    p_j = D.p[j]
                    vj = D.v[j]
                    if ti.static(MIRROR):
                        if self_j < 0:
                            if ti.static(HYDRO_GHOST):
                                cv = D.x[i] + q - 2.0 * D.x[j]
                                dp = ghost_dp(D.rho[j], s[0], s[1], s[2], cv[0], cv[1], cv[2], P)
                                rho_j, p_j = ghost_state(D.rho[j], D.p[j], dp, P)
                            for d in ti.static(range(3)):
                                vj[d] = ghost_velocity(D.v[j][d], s[d])
                    vr = (u - vj).dot(r)
                    a = ti.Vector([0.0, 0.0, 0.0])
                    dr = 0.0
                    if ti.static(what & (PRESSURE | VISCOSITY)):
                        gr = s[0] * P.gx * r[0] + s[1] * P.gy * r[1] + s[2] * P.gz * r[2]
                        fp, fr, fv, diffusion = pair_rates(P, P.mass, D.rho[i], D.p[i], rho_j, p_j, rl, r2, vr, gr)
                        if ti.static(what & PRESSURE):
                            a += fp * r
                            if ti.static(DIFFUSION):
                                dr += diffusion
                        if ti.static(what & VISCOSITY):
                            if ti.static(VISCOSITY_ALONG_R):
                                a += fr * r
                            a += fv * (vj - u)
                    if ti.static(what & CONTINUITY_RATE):
                        dr += pair_continuity_rate(P.mass, rl, r2, vr, P)
                    if ti.static(what & WALL_DIFFUSION):
                        gr = s[0] * P.gx * r[0] + s[1] * P.gy * r[1] + s[2] * P.gz * r[2]
                        dr += pair_diffusion(P, P.mass, D.rho[i], rho_j, rl, r2, gr)
                    out += ti.Vector([a[0], a[1], a[2], dr])
    return out


@_func
def _sum_images(i, D: ti.template(), T: ti.template(), P, what: ti.template()):
    """``what`` for particle i from its own neighbours and, for mirror walls, from the
    ghosts: walked around each of i's images in the walls and reflected back
    (x_i - T x_b = R (T x_i - x_b)).  The one image walk of the Taichi kernels: returns
    (rho, neighbours, 0, 0) for DENSITY (the ghosts only for summation density), else
    (acceleration, d rho/dt)."""
    out = ti.Vector([0.0, 0.0, 0.0, 0.0])
    for img in range(ti.static(1 + MIRROR_IMAGES * MIRROR * (1 - CONTINUITY * (what == DENSITY)))):
        q, u, sgn, ok = _image(D.x[i], D.v[i], img, P)
        if ok:
            w = _walk(i, q, u, sgn, i if img == 0 else -1, D, T, P, what)
            if ti.static(what == DENSITY):
                out[0] += w[0]
                if img == 0:
                    out[1] = w[1]
            else:
                out += ti.Vector([sgn[0] * w[0], sgn[1] * w[1], sgn[2] * w[2], w[3]])
    return out


@_kernel
def k_density(
    x: ti.types.ndarray(),
    rho: ti.types.ndarray(),
    p: ti.types.ndarray(),
    nb: ti.types.ndarray(),
    grid: GridPack,
    P: StepStruct,
    how: ti.template(),
):
    """Summation density (self term included) over the 27 cells around the particle
    and, for mirror walls, around its images; then the pressure (EOS).  Continuity
    density: the neighbour counts and the carried density's pressure."""
    gg = ti.Vector([grid.g[0], grid.g[1], grid.g[2], grid.g[3], grid.g[4], grid.g[5]])
    D = ti.static(Particles(x, x, rho, p, nb, 0))
    T = ti.static(Cells(grid.order, grid.cells, grid.start, grid.end, gg, how.hash_id, how.counting))
    for i in x:
        w = _sum_images(i, D, T, P, DENSITY)
        if ti.static(not CONTINUITY):
            rho[i] = w[0]
        p[i] = pressure(rho[i], P)
        nb[i] = ti.cast(w[1], ti.i32)


@_kernel
def k_forces(
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    rho: ti.types.ndarray(),
    p: ti.types.ndarray(),
    acc: ti.types.ndarray(),
    drho: ti.types.ndarray(),
    ids: ti.types.ndarray(),
    nf: ti.i32,
    grid: GridPack,
    P: StepStruct,
    how: ti.template(),
):
    """Adds the pressure and/or viscosity accelerations (``how.terms``; thesis Eqs. 8-9 by
    default) to acc, and with the pressure sets drho to the density diffusion; for
    mirror walls also those of the ghosts.  With ``how.skip_walls`` a fixed wall particle
    (``PARTICLE_WALLS``, ids >= nf) gets its density diffusion alone (none for
    extrapolated walls, whose density follows from the fluid's): its pressure and viscous
    sums would move nothing."""
    gg = ti.Vector([grid.g[0], grid.g[1], grid.g[2], grid.g[3], grid.g[4], grid.g[5]])
    D = ti.static(Particles(x, v, rho, p, ids, nf))
    T = ti.static(Cells(grid.order, grid.cells, grid.start, grid.end, gg, how.hash_id, how.counting))
    for i in x:
        wall = 0
        if ti.static(how.skip_walls and PARTICLE_WALLS):
            wall = ids[i] >= nf
        if wall:
            if ti.static(CONTINUITY and how.terms & PRESSURE):
                drho[i] = 0.0
                if ti.static(DIFFUSION and not EXTRAPOLATED_WALLS):
                    drho[i] = _sum_images(i, D, T, P, WALL_DIFFUSION)[3]
        else:
            w = _sum_images(i, D, T, P, how.terms)
            acc[i] += ti.Vector([w[0], w[1], w[2]])
            if ti.static(CONTINUITY and how.terms & PRESSURE):
                drho[i] = w[3]


@_kernel
def k_continuity(
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    rho: ti.types.ndarray(),
    p: ti.types.ndarray(),
    drho: ti.types.ndarray(),
    grid: GridPack,
    P: StepStruct,
    how: ti.template(),
):
    """Continuity density: adds sum_b m_b v_ab . grad W (the velocities after the kick)
    to drho, the mirror ghosts' share included."""
    gg = ti.Vector([grid.g[0], grid.g[1], grid.g[2], grid.g[3], grid.g[4], grid.g[5]])
    D = ti.static(Particles(x, v, rho, p, x, 0))
    T = ti.static(Cells(grid.order, grid.cells, grid.start, grid.end, gg, how.hash_id, how.counting))
    for i in x:
        drho[i] += _sum_images(i, D, T, P, CONTINUITY_RATE)[3]


@_kernel
def k_walls(
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    rho: ti.types.ndarray(),
    p: ti.types.ndarray(),
    ids: ti.types.ndarray(),
    nf: ti.i32,
    grid: GridPack,
    P: StepStruct,
    how: ti.template(),
):
    """Extrapolated walls (``EXTRAPOLATED_WALLS``), every wall particle (ids >= nf) from
    the fluid within h: for ``how.terms`` = WALL_STATE its density and pressure
    (physics.wall_state); for WALL_VELOCITY (no slip, ``NO_SLIP``) its ghost velocity
    (physics.wall_velocity) into its velocity slot for the force pass, which the kick puts
    back at rest.  A wall slot reads only fluid slots, which nothing writes here."""
    gg = ti.Vector([grid.g[0], grid.g[1], grid.g[2], grid.g[3], grid.g[4], grid.g[5]])
    D = ti.static(Particles(x, v, rho, p, ids, nf))
    T = ti.static(Cells(grid.order, grid.cells, grid.start, grid.end, gg, how.hash_id, how.counting))
    for i in x:
        if ids[i] >= nf:
            w = _sum_images(i, D, T, P, how.terms)
            if ti.static(how.terms == WALL_STATE):
                rho_w, p_w = wall_state(w[0], w[1], P)
                rho[i] = rho_w
                p[i] = p_w
            else:
                vx, vy, vz = wall_velocity(w[0], w[1], w[2], w[3])
                v[i] = ti.Vector([vx, vy, vz])


@_kernel
def k_gather(
    perm: ti.types.ndarray(),
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    rho: ti.types.ndarray(),
    ids: ti.types.ndarray(),
    cells: ti.types.ndarray(),
    x2: ti.types.ndarray(),
    v2: ti.types.ndarray(),
    rho2: ti.types.ndarray(),
    ids2: ti.types.ndarray(),
    cells2: ti.types.ndarray(),
):
    """Particle data into key order (the density too where it is carried: continuity)."""
    for s in perm:
        i = perm[s]
        x2[s] = x[i]
        v2[s] = v[i]
        ids2[s] = ids[i]
        cells2[s] = cells[i]
        if ti.static(CONTINUITY):
            rho2[s] = rho[i]


@functools.cache
def build(model, precision):
    """The kernels above compiled for ``model``: its formulas bound in (as ti.func), its
    flags as compile-time constants (``ti.static``), and ``params``, the struct type of
    :class:`~sph_core.sim.physics.StepParams` in ``precision`` that their ``P`` is."""
    fp = ti.f32 if precision == "f32" else ti.f64
    params = ti.types.struct(**{f: fp for f in _phys.StepParams._fields})

    def wrap(name, f):
        if name in _KERNELS:
            f.__annotations__ = {k: params if a is StepStruct else a for k, a in f.__annotations__.items()}
            return ti.kernel(f)
        if "P" in f.__code__.co_varnames[: f.__code__.co_argcount]:
            f.__annotations__["P"] = ti.template()  # the kernel's struct, by reference
        return ti.func(f)

    functions = {**_phys.COMPILED, **_FUNCS, **_KERNELS}
    ns = _model.namespace(model, functions, wrap, {**globals(), "sqrt": ti.sqrt})
    return types.SimpleNamespace(**{n: ns[n] for n in _KERNELS}, params=params)


@ti.kernel
def k_clear_forces(acc: ti.types.ndarray(), gx: float, gy: float, gz: float):
    for i in acc:
        acc[i] = ti.Vector([gx, gy, gz])


# The integration kernels take ``walls`` (compile time: the boundary is made of particles),
# and then skip the fixed wall particles, ids[i] >= nf (DBC: only their density moves).
@ti.func
def _moves(ids: ti.template(), i, nf, walls: ti.template()):
    out = True
    if ti.static(walls):
        out = ids[i] < nf
    return out


@ti.kernel
def k_max_norms(
    v: ti.types.ndarray(),
    acc: ti.types.ndarray(),
    out: ti.types.ndarray(),
    ids: ti.types.ndarray(),
    nf: ti.i32,
    walls: ti.template(),
):
    """out[0] = max |v|^2, out[1] = max |a|^2 over the moving particles (out zeroed by the caller)."""
    for i in v:
        if _moves(ids, i, nf, walls):
            ti.atomic_max(out[0], v[i].norm_sqr())
            ti.atomic_max(out[1], acc[i].norm_sqr())


@ti.kernel
def k_integrate(
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    acc: ti.types.ndarray(),
    dt: float,
    ids: ti.types.ndarray(),
    nf: ti.i32,
    walls: ti.template(),
):
    """Symplectic Euler: v += dt a; x += dt v."""
    for i in x:
        if _moves(ids, i, nf, walls):
            v[i] += dt * acc[i]
            x[i] += dt * v[i]


@ti.kernel
def k_kick(
    v: ti.types.ndarray(), acc: ti.types.ndarray(), dt: float, ids: ti.types.ndarray(), nf: ti.i32, walls: ti.template()
):
    """Continuity density, first half of the step: v += dt a; a fixed wall particle is
    put (back) at rest, v = 0, after the force pass that read its no-slip ghost velocity."""
    for i in v:
        if _moves(ids, i, nf, walls):
            v[i] += dt * acc[i]
        else:
            v[i] = 0.0 * v[i]


@ti.kernel
def k_drift(
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    rho: ti.types.ndarray(),
    drho: ti.types.ndarray(),
    dt: float,
    ids: ti.types.ndarray(),
    nf: ti.i32,
    walls: ti.template(),
    rho0: float,
):
    """Continuity density, after the continuity pass: x += dt v; rho += dt drho/dt (a
    fixed wall particle: its density only, floored at rho0)."""
    for i in x:
        if _moves(ids, i, nf, walls):
            x[i] += dt * v[i]
            rho[i] += dt * drho[i]
        else:
            rho[i] = ti.max(rho[i] + dt * drho[i], rho0)


@ti.kernel
def k_collide(
    x: ti.types.ndarray(),
    v: ti.types.ndarray(),
    lo: ti.types.ndarray(),
    hi: ti.types.ndarray(),
    vb: ti.types.ndarray(),
    damping: float,
    offset: float,
    ids: ti.types.ndarray(),
    nf: ti.i32,
    walls: ti.template(),
):
    """Box collisions per axis (physics.collide_axis) of the moving particles."""
    for i in x:
        if _moves(ids, i, nf, walls):
            for d in ti.static(range(3)):
                xd, vd = collide_axis(x[i][d], v[i][d], lo[d], hi[d], vb[d], damping, offset)
                x[i][d] = xd
                v[i][d] = vd


# ----------------------------------------------------------------------------
# drivers
# ----------------------------------------------------------------------------
class _TaichiDriver(Driver):
    counting = False  # grid built by counting sort on the device (else: host sort)
    skip_walls = False  # the force walk skips the fixed wall particles' own sums

    @classmethod
    def available(cls, arch: str = "auto") -> tuple[bool, str]:
        try:
            used = resolve_arch(arch)
        except DriverUnavailable as exc:
            return False, str(exc)
        if used == "cpu":
            why = "available on Taichi's CPU backend (taichi/x64): no GPU backend here"
            vk = _devices.taichi_backend("vulkan")
            if arch == "auto" and vk["starts"] and not vk["is_gpu"]:
                name = (vk["device"] or {}).get("name") or "an unidentified device"
                why = (
                    f"available on Taichi's CPU backend (taichi/x64): no GPU here (Vulkan only on "
                    f"{'the software device ' if _devices.is_software(vk['device']) else ''}{name}, "
                    "which auto does not pick; --arch vulkan runs there, not as a GPU)"
                )
            return True, why
        b = _devices.taichi_backend(used)
        if not b["is_gpu"]:
            return True, f"available on {b['label']}: not a GPU"
        device = (b["device"] or {}).get("name")
        return True, f"available on {b['label']}" + (f" ({device})" if device else "")

    def __init__(self, scene, arch: str = "auto"):
        super().__init__(scene)
        self.arch_requested = arch
        self.arch = resolve_arch(arch)
        self.generation = ensure_runtime(self.arch, scene.precision)
        self.dtype = np.dtype(scene.dtype)
        fp = ti.f32 if scene.precision == "f32" else ti.f64
        n = self.n_total
        self.P = _phys.step_params(scene)
        self.model = _model.resolve(scene)
        self.kern = build(self.model, scene.precision)
        self.params = self.kern.params(**self.P._asdict())  # P as the kernels' struct argument
        self.walls = bool(self.n_wall)
        self.extrapolated = self.model.flag("EXTRAPOLATED_WALLS")
        # no-slip extrapolated walls: their ghost velocities before each force pass
        self.no_slip_walls = self.extrapolated and self.model.flag("NO_SLIP")
        self.hash_id = _grid.key_id(scene.hash)
        self.g = ti.ndarray(ti.i32, 6)
        self.g.from_numpy(np.array(_grid.grid_params(*_walls.grid_box(scene), scene.h, scene.table_size), np.int32))
        vec = ti.types.vector(3, fp)
        self.x = ti.ndarray(vec, n)
        self.v = ti.ndarray(vec, n)
        self.acc = ti.ndarray(vec, n)
        self.rho = ti.ndarray(fp, n)
        self.drho = ti.ndarray(fp, n)
        self.p = ti.ndarray(fp, n)
        self.nb = ti.ndarray(ti.i32, n)
        self.keys = ti.ndarray(ti.i32, n)
        self.cells = ti.ndarray(ti.i32, n)
        self.order = ti.ndarray(ti.i32, n)
        self.ids_dev = ti.ndarray(ti.i32, n)  # the particle in each slot (walls: >= n_fluid)
        t = scene.table_size
        self.start = ti.ndarray(ti.i32, t + 1 if self.counting else t)
        self.end = ti.ndarray(ti.i32, t if not self.counting else 1)
        self.norms = ti.ndarray(fp, 2)
        self.box = []
        for values in (scene.box_min, scene.box_max, scene.box_velocity):
            a = ti.ndarray(fp, 3)
            a.from_numpy(np.asarray(values, dtype=self.dtype))
            self.box.append(a)
        x, v = scene.initial_state()
        self.set_state(x, v)

    def _check_runtime(self):
        if self.generation != _runtime.generation:
            raise RuntimeError(
                f"{self.name}: Taichi was re-initialised for another arch/precision "
                f"({_runtime.key}) after this driver was built; build it again"
            )

    def _set_all(self, x, v, rho):
        self._check_runtime()
        self.x.from_numpy(np.asarray(x, dtype=self.dtype))
        self.v.from_numpy(np.asarray(v, dtype=self.dtype))
        if rho is not None:
            self.rho.from_numpy(np.asarray(rho, dtype=self.dtype))
        self.ids_dev.from_numpy(np.arange(self.n_total, dtype=np.int32))

    def _ids(self):
        """The particle in each slot of the device data (the identity unless reordered)."""
        return self.ids_dev.to_numpy()

    def _moving(self):
        """The integration kernels' last arguments: ids, n_fluid, walls."""
        return self.ids_dev, self.n_fluid, self.walls

    # the stages -------------------------------------------------------------
    def _how(self, terms):
        """The compile-time choices of a walk kernel summing ``terms``."""
        return Walk(self.hash_id, self.counting, terms, self.skip_walls)

    def _params(self):
        """The kernels' P with the gravity of the current time (ramp)."""
        if self.scene.gravity_ramp_s <= 0:
            return self.params
        t = self.dtype.type
        gx, gy, gz = self.gravity_now()
        return self.kern.params(**self.P._replace(gx=t(gx), gy=t(gy), gz=t(gz))._asdict())

    def _table(self):
        """The grid arrays a walk kernel reads (after the particle arrays), as one
        :data:`GridPack` (made per call: the reorder swaps the cell arrays)."""
        return GridPack(order=self.order, cells=self.cells, start=self.start, end=self.end, g=self.g)

    def _density(self):
        self.kern.k_density(self.x, self.rho, self.p, self.nb, self._table(), self.params, self._how(DENSITY))
        if self.extrapolated:  # the walls' pressures from the fluid's, before the forces
            self._walls(WALL_STATE)

    def _walls(self, what):
        """The extrapolated walls' pass ``what`` (k_walls: WALL_STATE or WALL_VELOCITY)."""
        arrays = (self.x, self.v, self.rho, self.p, self.ids_dev, self.n_fluid)
        self.kern.k_walls(*arrays, self._table(), self._params(), self._how(what))

    def _integrate(self):
        P = self.P
        dt = self.scene.dt
        if self.scene.dt_mode == "adaptive":
            k_fill_float(self.norms, 0.0)
            k_max_norms(self.v, self.acc, self.norms, *self._moving())
            v2, a2 = self.norms.to_numpy()  # a device -> host copy: adaptive mode only
            dt = self.dt_now(float(np.sqrt(v2)), float(np.sqrt(a2)))
        if self.continuity:
            k_kick(self.v, self.acc, dt, *self._moving())
            self.kern.k_continuity(
                self.x,
                self.v,
                self.rho,
                self.p,
                self.drho,
                self._table(),
                self.params,
                self._how(CONTINUITY_RATE),
            )
            k_drift(self.x, self.v, self.rho, self.drho, dt, *self._moving(), P.rho0)
        else:
            k_integrate(self.x, self.v, self.acc, dt, *self._moving())
        k_collide(self.x, self.v, *self.box, P.damping, P.offset, *self._moving())
        self._advance_clock(dt)

    def _wall_velocity(self):
        """No-slip extrapolated walls: the wall particles' ghost velocities, before the
        force pass reads them."""
        if self.no_slip_walls:
            self._walls(WALL_VELOCITY)

    def _clear_forces(self):
        k_clear_forces(self.acc, *self.gravity_now())

    def _add_forces(self, terms):
        """acc += the ``terms`` (PRESSURE, VISCOSITY or both) of every particle."""
        arrays = (self.x, self.v, self.rho, self.p, self.acc, self.drho, self.ids_dev, self.n_fluid)
        self.kern.k_forces(*arrays, self._table(), self._params(), self._how(terms))

    def step(self, n: int = 1) -> None:
        self._check_runtime()
        super().step(n)

    def sync(self) -> None:
        ti.sync()

    def _state_all(self) -> State:
        self._check_runtime()
        self._grid()
        self._density()
        ti.sync()
        return State(*in_particle_order(self._ids(), *(a.to_numpy() for a in (self.x, self.v, self.rho, self.p))))

    def neighbours_mean(self) -> float:
        return float(self.nb.to_numpy()[self._ids() < self.n_fluid].mean())

    def info(self) -> dict:
        d = super().info()
        cfg = ti.lang.impl.current_cfg()
        used = arch_used()
        if self.arch == "cpu":
            device = {"name": _hardware.cpu_model(), "type": "cpu"}
        else:
            device = _devices.taichi_backend(self.arch)["device"]
            if self.arch == "cuda" and "index" not in (device or {}) and _hardware.gpus():
                # libcuda did not name it: nvidia-smi's first GPU
                device = {**(device or {}), "name": _hardware.gpus()[0]["name"], "type": "cuda"}
        label, is_gpu = _devices.arch_label(used, device)
        d.update(
            backend="taichi",
            arch=label,
            arch_backend=f"taichi/{used}",
            arch_requested=self.arch_requested,
            is_gpu=is_gpu,
            taichi_version=".".join(map(str, ti.__version__)),
            table_size=self.scene.table_size,
            threads=cfg.cpu_max_num_threads if self.arch == "cpu" else None,
            device=(device or {}).get("name"),
            device_type=(device or {}).get("type"),
            device_driver=(device or {}).get("driver_info") or (device or {}).get("driver"),
        )
        return d


class TaichiHostSort(_TaichiDriver):
    """The thesis's GPU version: fixed kernel sequence, cell-key sort on the host."""

    name = "taichi-hostsort"
    description = "Taichi kernels in the thesis's order; keys sorted on the host every step"
    counting = False

    def _grid(self):
        k_keys(self.x, self.P.h, self.g, self.hash_id, self.keys, self.cells)
        keys = self.keys.to_numpy()  # device -> host
        self.order.from_numpy(np.argsort(keys, kind="stable").astype(np.int32))  # host -> device
        k_clear_cell_start(self.start)
        k_build_cell_start(self.order, self.keys, self.start, self.end)

    def _forces(self):
        self._wall_velocity()
        self._clear_forces()
        self._add_forces(PRESSURE)  # pressure force kernel
        self._add_forces(VISCOSITY)  # viscosity kernel


class TaichiDevice(_TaichiDriver):
    """Grid built on the device (counting sort), data reordered by key, fused force walk."""

    name = "taichi"
    description = "Taichi, device-resident: counting sort + own prefix scan, reordered data"
    counting = True
    skip_walls = True

    def __init__(self, scene, arch: str = "auto"):
        super().__init__(scene, arch)
        t = scene.table_size
        fp = ti.f32 if scene.precision == "f32" else ti.f64
        vec = ti.types.vector(3, fp)
        self.fill = ti.ndarray(ti.i32, t)
        self.block_sums = ti.ndarray(ti.i32, -(-(t + 1) // SCAN_BLOCK))
        n = self.n_total
        self.x2 = ti.ndarray(vec, n)
        self.rho2 = ti.ndarray(fp, n)
        self.v2 = ti.ndarray(vec, n)
        self.ids2 = ti.ndarray(ti.i32, n)
        self.cells2 = ti.ndarray(ti.i32, n)

    def _grid(self):
        k_keys(self.x, self.P.h, self.g, self.hash_id, self.keys, self.cells)
        k_fill(self.start, 0)
        k_count(self.keys, self.start)  # start[k+1] = count of key k
        k_scan_blocks(self.start, self.block_sums)  # inclusive scan = exclusive starts
        k_scan_block_sums(self.block_sums)
        k_add_block_offsets(self.start, self.block_sums)
        k_fill(self.fill, 0)
        k_scatter(self.keys, self.start, self.fill, self.order)
        k_order_buckets(self.start, self.order)
        self.kern.k_gather(
            self.order,
            self.x,
            self.v,
            self.rho,
            self.ids_dev,
            self.cells,
            self.x2,
            self.v2,
            self.rho2,
            self.ids2,
            self.cells2,
        )
        if self.continuity:
            self.rho, self.rho2 = self.rho2, self.rho
        self.x, self.x2 = self.x2, self.x
        self.v, self.v2 = self.v2, self.v
        self.ids_dev, self.ids2 = self.ids2, self.ids_dev
        self.cells, self.cells2 = self.cells2, self.cells

    def _forces(self):
        self._wall_velocity()
        self._clear_forces()
        self._add_forces(PRESSURE | VISCOSITY)  # one fused walk
