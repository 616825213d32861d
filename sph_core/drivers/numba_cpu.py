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

Both compile the formulas of :mod:`sph_core.physics` and :mod:`sph_core.grid`
with ``numba.njit``; nothing here retypes a formula.  A candidate found
through a key is accepted only if its stored cell id is the visited cell's
(see :mod:`sph_core.grid`), so hash collisions never produce wrong neighbours.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from .. import grid as _grid
from .. import physics as _phys
from .base import Driver, State, in_particle_order


def _cache_dir() -> str:
    """A Numba cache folder per version of the code the kernels are built from.

    Numba keys a cached function on its own source file only: a kernel here that
    inlined ``physics.poly6`` would be reused unchanged after physics.py changed
    (and it was, while this project was being written).  The folder name is a
    hash of every module the compiled code comes from, so any change there
    compiles afresh.  Under $NUMBA_CACHE_DIR if set, else ~/.cache/sphbench (the temp
    folder where that is not writable).
    """
    import hashlib
    import os
    import tempfile

    h = hashlib.sha1()
    for mod in (_phys, _grid):
        with open(mod.__file__, "rb") as f:
            h.update(f.read())
    with open(__file__, "rb") as f:
        h.update(f.read())
    h.update(numba.__version__.encode())
    name = "numba-" + h.hexdigest()[:16]
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "sphbench")
    for folder in (os.path.join(base, name), os.path.join(tempfile.gettempdir(), "sphbench-" + name)):
        try:  # a read-only home must not stop the drivers: fall back to the temp folder
            os.makedirs(folder, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            pass
    return os.path.join(base, name)


# Numba picks a function's cache folder when it is decorated: point it at ours for
# the decorations of this module only, then restore the user's setting.
_saved_cache_dir = numba.config.CACHE_DIR
numba.config.CACHE_DIR = _cache_dir()

# error_model="numpy": no zero-division checks in the hot loops (a zero density
# would give inf/NaN, which the divergence guard reports, instead of raising)
_opts = dict(cache=True, nogil=True, error_model="numpy")
# the optimised driver also lets LLVM reassociate float sums (fastmath); the
# serial one keeps strict IEEE order as the faithful baseline
_fast = dict(_opts, fastmath=True)
# Formulas and helpers are inlined into each kernel at Numba's IR level, so the kernel's
# own flags apply to them and the machine code does not depend on whether a callee
# was compiled in this process or loaded from the cache: without this, cold and warm
# caches gave trajectories that differ in the last bit and then chaotically.
_inline = dict(_opts, inline="always")
poly6 = njit(**_inline)(_phys.poly6)
spiky_gradient_factor = njit(**_inline)(_phys.spiky_gradient_factor)
viscosity_laplacian = njit(**_inline)(_phys.viscosity_laplacian)
pressure = njit(**_inline)(_phys.pressure)
pressure_acceleration_factor = njit(**_inline)(_phys.pressure_acceleration_factor)
poly6_gradient_factor = njit(**_inline)(_phys.poly6_gradient_factor)
pressure_pair_factor = njit(**_inline)(_phys.with_globals(
    _phys.pressure_pair_factor, spiky_gradient_factor=spiky_gradient_factor,
    pressure_acceleration_factor=pressure_acceleration_factor,
    poly6_gradient_factor=poly6_gradient_factor))
viscosity_acceleration_factor = njit(**_inline)(_phys.viscosity_acceleration_factor)
collide_axis = njit(**_inline)(_phys.collide_axis)
mirror_axis = njit(**_inline)(_phys.mirror_axis)
cell_coordinate = njit(**_inline)(_grid.cell_coordinate)
cell_id = njit(**_inline)(_grid.cell_id)
prime_key = njit(**_inline)(_grid.prime_key)
linear_key = njit(**_inline)(_phys.with_globals(_grid.linear_key, cell_id=cell_id))

PRIME, LINEAR = 0, 1
MIRROR_IMAGES = _phys.MIRROR_IMAGES


@njit(**_inline)
def _cell(x, i, h):
    return cell_coordinate(x[i, 0], h), cell_coordinate(x[i, 1], h), cell_coordinate(x[i, 2], h)


@njit(**_inline)
def _id(cx, cy, cz, layout):
    return cell_id(cx, cy, cz, layout[0], layout[1], layout[2], layout[3], layout[4])


@njit(**_inline)
def _key(cx, cy, cz, hash_id, layout, mask):
    """The cell's key: grid.linear_key or grid.prime_key, masked to the table."""
    if hash_id == LINEAR:
        return linear_key(cx, cy, cz, layout[0], layout[1], layout[2], layout[3], layout[4], mask)
    return prime_key(cx, cy, cz, mask)


@njit(**_inline)
def _cells_and_keys(x, i, P, hash_id, layout, mask):
    cx, cy, cz = _cell(x, i, P.h)
    return _id(cx, cy, cz, layout), _key(cx, cy, cz, hash_id, layout, mask)


@njit(**_inline)
def _integrate_one(x, v, acc, i, P):
    """Symplectic Euler (v += dt a; x += dt v), then box collisions, for particle i."""
    lo = (P.lo_x, P.lo_y, P.lo_z)
    hi = (P.hi_x, P.hi_y, P.hi_z)
    vb = (P.vb_x, P.vb_y, P.vb_z)
    for d in range(3):
        vd = v[i, d] + P.dt * acc[i, d]
        xd = x[i, d] + P.dt * vd
        xd, vd = collide_axis(xd, vd, lo[d], hi[d], vb[d], P.damping, P.offset)
        x[i, d] = xd
        v[i, d] = vd


# ============================================================================
# numba-serial: the thesis's sequence, one thread
# ============================================================================


@njit(**_opts)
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


@njit(**_inline)
def _walk(x, v, rho, p, P, hash_id, layout, mask, cells, order, indirect, lo_of, hi_of, hi_off,
          i, q, u, self_j, what):
    """Visit every particle b within h of the point q (27 cells); sum ``what`` for a = i.

    q, u: the query point and velocity, x[i] and v[i] for the particle itself (then
    ``self_j = i``), or an image of them in the walls (``self_j = -1``: the particle's
    own ghost counts).  Cell buckets: ``lo_of[key] .. hi_of[key + hi_off]``, slots
    mapped through ``order`` where ``indirect`` (numba-serial's argsort), the slot
    itself otherwise (numba-parallel's sorted data).
    what: 0 density, 1 pressure acceleration, 2 viscosity acceleration.
    Returns (s0, s1, s2, neighbours): the density in s0 or the acceleration vector.
    """
    cx = cell_coordinate(q[0], P.h)
    cy = cell_coordinate(q[1], P.h)
    cz = cell_coordinate(q[2], P.h)
    s0 = P.h2 - P.h2  # zeros in the driver's precision
    s1 = s0
    s2 = s0
    count = 0
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                key = _key(cx + dx, cy + dy, cz + dz, hash_id, layout, mask)
                s = lo_of[key]
                if s < 0:
                    continue
                target = _id(cx + dx, cy + dy, cz + dz, layout)
                for jj in range(s, hi_of[key + hi_off]):
                    j = jj
                    if indirect:
                        j = order[jj]
                    if cells[j] != target:
                        continue  # another cell sharing this key
                    rx = q[0] - x[j, 0]
                    ry = q[1] - x[j, 1]
                    rz = q[2] - x[j, 2]
                    r2 = rx * rx + ry * ry + rz * rz
                    if r2 >= P.h2:
                        continue
                    if what == 0:
                        s0 += P.mass * poly6(r2, P.h2, P.poly6_c)
                        if j != self_j:
                            count += 1
                        continue
                    if j == self_j or r2 == 0:
                        continue  # no self term; a coincident pair exerts no force
                    r = np.sqrt(r2)
                    if what == 1:
                        f = pressure_pair_factor(P.form, P.mass, p[i], rho[i], p[j], rho[j],
                                                 r, r2, P.h, P.h2, P.spiky_c, P.poly6_grad_c)
                        s0 += f * rx
                        s1 += f * ry
                        s2 += f * rz
                    else:
                        f = viscosity_acceleration_factor(
                            P.mu, rho[i], P.mass, rho[j], viscosity_laplacian(r, P.h, P.visc_c))
                        s0 += f * (v[j, 0] - u[0])
                        s1 += f * (v[j, 1] - u[1])
                        s2 += f * (v[j, 2] - u[2])
    return s0, s1, s2, count


@njit(**_inline)
def _ghost_sums(x, v, rho, p, P, hash_id, layout, mask, cells, order, indirect, lo_of, hi_of,
                hi_off, i, what):
    """The mirror ghosts' share of ``what`` for particle i (boundary="mirror").

    Walks the neighbours of each of i's images T(x_i) in the walls (physics.mirror_axis)
    with the mirrored velocity, and reflects the vectors back: x_i - T x_b = R (T x_i - x_b).
    """
    t0 = P.h2 - P.h2
    t1 = t0
    t2 = t0
    for img in range(1, MIRROR_IMAGES + 1):
        qx, sx, okx = mirror_axis(x[i, 0], P.lo_x, P.hi_x, P.h, img & 1)
        qy, sy, oky = mirror_axis(x[i, 1], P.lo_y, P.hi_y, P.h, (img >> 1) & 1)
        qz, sz, okz = mirror_axis(x[i, 2], P.lo_z, P.hi_z, P.h, (img >> 2) & 1)
        if okx == 0 or oky == 0 or okz == 0:
            continue
        s0, s1, s2, _ = _walk(x, v, rho, p, P, hash_id, layout, mask, cells, order, indirect,
                              lo_of, hi_of, hi_off, i, (qx, qy, qz),
                              (sx * v[i, 0], sy * v[i, 1], sz * v[i, 2]), -1, what)
        if what == 0:
            t0 += s0
        else:
            t0 += sx * s0
            t1 += sy * s1
            t2 += sz * s2
    return t0, t1, t2


@njit(**_inline)
def _serial_walk(x, v, rho, p, P, hash_id, layout, mask, cells, order, cell_start, cell_end,
                 i, what):
    """numba-serial: ``what`` for particle i from its own neighbours."""
    return _walk(x, v, rho, p, P, hash_id, layout, mask, cells, order, True, cell_start,
                 cell_end, 0, i, (x[i, 0], x[i, 1], x[i, 2]), (v[i, 0], v[i, 1], v[i, 2]), i,
                 what)


@njit(**_opts)
def serial_density(x, v, rho, p, P, hash_id, layout, mask, cells, order, cell_start, cell_end,
                   counts):
    """Density (Poly6, self term included; mirror ghosts in a second pass), then
    pressure (EOS), particle by particle."""
    for i in range(x.shape[0]):
        rho[i], _, _, counts[i] = _serial_walk(x, v, rho, p, P, hash_id, layout, mask, cells,
                                               order, cell_start, cell_end, i, 0)
    if P.mirror:
        for i in range(x.shape[0]):
            rho[i] += _ghost_sums(x, v, rho, p, P, hash_id, layout, mask, cells, order, True,
                                  cell_start, cell_end, 0, i, 0)[0]
    for i in range(x.shape[0]):
        p[i] = pressure(rho[i], P.rho0, P.k, P.p_min)


@njit(**_opts)
def serial_forces(x, v, rho, p, acc, P, hash_id, layout, mask, cells, order, cell_start,
                  cell_end):
    """Accelerations: cleared to gravity, then the pressure walk, then the viscosity walk
    (each followed, for mirror walls, by a pass over the ghosts)."""
    n = x.shape[0]
    for i in range(n):
        acc[i, 0] = P.gx
        acc[i, 1] = P.gy
        acc[i, 2] = P.gz
    for what in (1, 2):
        for i in range(n):
            s0, s1, s2, _ = _serial_walk(x, v, rho, p, P, hash_id, layout, mask, cells, order,
                                         cell_start, cell_end, i, what)
            acc[i, 0] += s0
            acc[i, 1] += s1
            acc[i, 2] += s2
        if P.mirror:
            for i in range(n):
                t0, t1, t2 = _ghost_sums(x, v, rho, p, P, hash_id, layout, mask, cells, order,
                                         True, cell_start, cell_end, 0, i, what)
                acc[i, 0] += t0
                acc[i, 1] += t1
                acc[i, 2] += t2


@njit(**_opts)
def serial_integrate(x, v, acc, P):
    for i in range(x.shape[0]):
        _integrate_one(x, v, acc, i, P)


# ============================================================================
# numba-parallel: counting sort, reordered data, neighbour list, prange
# ============================================================================


@njit(parallel=True, **_fast)
def parallel_keys(x, P, hash_id, layout, mask, keys, cells):
    for i in prange(x.shape[0]):
        cells[i], keys[i] = _cells_and_keys(x, i, P, hash_id, layout, mask)


@njit(**_opts)
def counting_sort(keys, start, perm):
    """Stable counting sort by key: sorted slots start[k] .. start[k+1] hold key k.

    ``start`` has table_size + 1 entries (exclusive prefix sum of the counts),
    so an empty key has an empty range and consecutive keys are adjacent ranges.
    """
    start[:] = 0
    for i in range(keys.shape[0]):
        start[keys[i] + 1] += 1
    for k in range(1, start.shape[0]):
        start[k] += start[k - 1]
    fill = start[:-1].copy()
    for i in range(keys.shape[0]):
        k = keys[i]
        perm[fill[k]] = i
        fill[k] += 1


@njit(parallel=True, **_fast)
def parallel_gather(perm, x, v, ids, cells, x_out, v_out, ids_out, cells_out):
    for s in prange(perm.shape[0]):
        i = perm[s]
        for d in range(3):
            x_out[s, d] = x[i, d]
            v_out[s, d] = v[i, d]
        ids_out[s] = ids[i]
        cells_out[s] = cells[i]


@njit(**_inline)
def _scan(x, P, cells, i, j0, j1, id_lo, id_hi, nbr, count, rho_i):
    """Sorted particles j0..j1-1 whose cell id is in [id_lo, id_hi]: add to rho_i and the list.

    Branch-free in the common case: the candidate is written to the list slot
    unconditionally and the count advances only for a neighbour; Poly6 is
    evaluated at min(r^2, h^2), which is exactly zero outside the support.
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
        rho_i += P.mass * poly6(r2, P.h2, P.poly6_c)
        nbr[i, min(count, last)] = j
        count += (r2 < P.h2) & (j != i)
    return count, rho_i


@njit(parallel=True, **_fast)
def parallel_density(x, rho, p, P, hash_id, layout, mask, start, cells, nbr, nbr_count):
    """Density + pressure, recording the neighbour list; x is sorted by key."""
    for i in prange(x.shape[0]):
        cx, cy, cz = _cell(x, i, P.h)
        count = 0
        rho_i = P.h2 - P.h2  # zero in the driver's precision
        for dz in range(-1, 2):
            for dy in range(-1, 2):
                row = _id(cx - 1, cy + dy, cz + dz, layout)  # leftmost cell of the row
                k0 = row & mask
                if hash_id == LINEAR and k0 + 2 <= mask:
                    # keys k0, k0+1, k0+2 are the row's three cells: one range
                    count, rho_i = _scan(x, P, cells, i, start[k0], start[k0 + 3],
                                         row, row + 2, nbr, count, rho_i)
                else:
                    for dx in range(-1, 2):
                        k = _key(cx + dx, cy + dy, cz + dz, hash_id, layout, mask)
                        target = row + dx + 1
                        count, rho_i = _scan(x, P, cells, i, start[k], start[k + 1],
                                             target, target, nbr, count, rho_i)
        nbr_count[i] = count
        rho[i] = rho_i
        p[i] = pressure(rho_i, P.rho0, P.k, P.p_min)


@njit(parallel=True, **_fast)
def parallel_ghost_density(x, rho, p, P, hash_id, layout, mask, start, cells):
    """Mirror walls: the ghosts' density, then the EOS again; x is sorted by key."""
    for i in prange(x.shape[0]):
        rho[i] += _ghost_sums(x, x, rho, p, P, hash_id, layout, mask, cells, cells, False,
                              start, start, 1, i, 0)[0]
        p[i] = pressure(rho[i], P.rho0, P.k, P.p_min)


@njit(parallel=True, **_fast)
def parallel_forces(x, v, rho, p, acc, P, nbr, nbr_count):
    """Gravity + symmetric pressure + viscosity accelerations over the neighbour list."""
    for i in prange(x.shape[0]):
        ax = P.gx
        ay = P.gy
        az = P.gz
        for q in range(nbr_count[i]):
            j = nbr[i, q]
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            r2 = rx * rx + ry * ry + rz * rz
            if r2 == 0:
                continue  # a coincident pair exerts no force
            r = np.sqrt(r2)
            fp = pressure_pair_factor(P.form, P.mass, p[i], rho[i], p[j], rho[j],
                                      r, r2, P.h, P.h2, P.spiky_c, P.poly6_grad_c)
            fv = viscosity_acceleration_factor(P.mu, rho[i], P.mass, rho[j],
                                               viscosity_laplacian(r, P.h, P.visc_c))
            ax += fp * rx + fv * (v[j, 0] - v[i, 0])
            ay += fp * ry + fv * (v[j, 1] - v[i, 1])
            az += fp * rz + fv * (v[j, 2] - v[i, 2])
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az


@njit(parallel=True, **_fast)
def parallel_ghost_forces(x, v, rho, p, acc, P, hash_id, layout, mask, start, cells):
    """Mirror walls: add the ghosts' pressure and viscosity accelerations."""
    for i in prange(x.shape[0]):
        for what in (1, 2):
            t0, t1, t2 = _ghost_sums(x, v, rho, p, P, hash_id, layout, mask, cells, cells,
                                     False, start, start, 1, i, what)
            acc[i, 0] += t0
            acc[i, 1] += t1
            acc[i, 2] += t2


@njit(parallel=True, **_fast)
def parallel_integrate(x, v, acc, P):
    for i in prange(x.shape[0]):
        _integrate_one(x, v, acc, i, P)


@njit(parallel=True, **_fast)
def max_norms(v, acc):
    """(max |v|, max |a|) over all particles, for the adaptive time step."""
    n = v.shape[0]
    vm = np.zeros(n, np.float64)
    am = np.zeros(n, np.float64)
    for i in prange(n):
        vm[i] = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        am[i] = acc[i, 0] * acc[i, 0] + acc[i, 1] * acc[i, 1] + acc[i, 2] * acc[i, 2]
    return np.sqrt(vm.max()), np.sqrt(am.max())


# ============================================================================
# Driver classes
# ============================================================================


class _NumbaDriver(Driver):
    def __init__(self, scene):
        super().__init__(scene)
        self.dtype = np.dtype(scene.dtype)
        self.P = _phys.step_params(scene)
        self.hash_id = LINEAR if scene.hash == "linear" else PRIME
        ox, oy, oz, nx, ny, _nz = _grid.grid_layout(scene.box_min, scene.box_max, scene.h)
        self.layout = np.array([ox, oy, oz, nx, ny], dtype=np.int64)
        self.table_size = scene.table_size
        self.mask = np.int64(scene.table_size - 1)
        n = scene.n
        self.acc = np.zeros((n, 3), self.dtype)
        self.rho = np.zeros(n, self.dtype)
        self.p = np.zeros(n, self.dtype)
        self.keys = np.zeros(n, np.int64)
        self.cells = np.zeros(n, np.int64)
        x, v = scene.initial_state()
        self.set_state(x, v)

    def info(self) -> dict:
        d = super().info()
        d.update(backend="numba", arch="cpu", numba_version=numba.__version__,
                 threads=self.threads(), table_size=self.table_size)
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
        P = self.P
        if self.scene.dt_mode == "adaptive":
            v_max, a_max = max_norms(self.v, self.acc)
            P = P._replace(dt=self.dtype.type(self.dt_now(float(v_max), float(a_max))))
        self._advance_clock(float(P.dt))
        return P


class NumbaSerial(_NumbaDriver):
    """Thesis-faithful CPU baseline: one thread, comparison sort, three neighbour walks."""

    name = "numba-serial"
    description = "single-threaded Numba, thesis kernel order, argsort of cell keys"

    def __init__(self, scene):
        super().__init__(scene)
        self.cell_start = np.full(self.table_size, -1, np.int64)
        self.cell_end = np.zeros(self.table_size, np.int64)
        self.counts = np.zeros(scene.n, np.int64)
        self.order = np.arange(scene.n)

    def set_state(self, x, v):
        self.x = np.array(x, dtype=self.dtype, order="C")
        self.v = np.array(v, dtype=self.dtype, order="C")

    def _grid(self):
        self.order = serial_grid(self.x, self.P, self.hash_id, self.layout, self.mask,
                                 self.keys, self.cells, self.cell_start, self.cell_end)

    def _walk_args(self, P=None):
        return (P or self.P, self.hash_id, self.layout, self.mask, self.cells, self.order,
                self.cell_start, self.cell_end)

    def _density(self):
        serial_density(self.x, self.v, self.rho, self.p, *self._walk_args(), self.counts)

    def _forces(self):
        serial_forces(self.x, self.v, self.rho, self.p, self.acc,
                      *self._walk_args(self._forces_params()))

    def _integrate(self):
        serial_integrate(self.x, self.v, self.acc, self._integrate_params())

    def state(self) -> State:
        self._grid()
        self._density()
        return State(self.x.copy(), self.v.copy(), self.rho.copy(), self.p.copy())

    def neighbours_mean(self) -> float:
        return float(self.counts.mean())

    def neighbour_counts(self) -> np.ndarray:
        """Neighbours (0 < r < h) per particle from the last density pass, particle order."""
        return self.counts.copy()


class NumbaParallel(_NumbaDriver):
    """Optimised CPU: prange, counting sort, key-ordered data, neighbour list."""

    name = "numba-parallel"
    description = "multi-threaded Numba (prange), counting sort, reordered data, neighbour list"

    def __init__(self, scene):
        super().__init__(scene)
        n = scene.n
        self.start = np.zeros(self.table_size + 1, np.int64)
        self.perm = np.zeros(n, np.int64)
        self.nbr = np.zeros((n, 32), np.int32)  # grows if a particle has more neighbours
        self.nbr_count = np.zeros(n, np.int64)
        self._spare = (np.empty_like(self.x), np.empty_like(self.v),
                       np.empty_like(self.ids), np.empty_like(self.cells))

    def threads(self) -> int:
        return numba.get_num_threads()

    def set_state(self, x, v):
        # data is kept in key order internally; ids[s] is the particle in sorted slot s
        self.x = np.array(x, dtype=self.dtype, order="C")
        self.v = np.array(v, dtype=self.dtype, order="C")
        self.ids = np.arange(self.scene.n, dtype=np.int64)

    def _grid(self):
        parallel_keys(self.x, self.P, self.hash_id, self.layout, self.mask, self.keys, self.cells)
        counting_sort(self.keys, self.start, self.perm)
        x2, v2, ids2, cells2 = self._spare
        parallel_gather(self.perm, self.x, self.v, self.ids, self.cells, x2, v2, ids2, cells2)
        self._spare = (self.x, self.v, self.ids, self.cells)
        self.x, self.v, self.ids, self.cells = x2, v2, ids2, cells2

    def _density(self):
        while True:
            parallel_density(self.x, self.rho, self.p, self.P, self.hash_id, self.layout,
                             self.mask, self.start, self.cells, self.nbr, self.nbr_count)
            most = int(self.nbr_count.max())
            if most < self.nbr.shape[1]:  # the last slot is scratch for non-neighbours
                break
            # the list overflowed: grow it and redo the pass (rare: it only grows)
            self.nbr = np.zeros((self.scene.n, max(most + 8, 2 * self.nbr.shape[1])), np.int32)
        if self.P.mirror:
            parallel_ghost_density(self.x, self.rho, self.p, self.P, self.hash_id, self.layout,
                                   self.mask, self.start, self.cells)

    def _forces(self):
        P = self._forces_params()
        parallel_forces(self.x, self.v, self.rho, self.p, self.acc, P, self.nbr, self.nbr_count)
        if P.mirror:
            parallel_ghost_forces(self.x, self.v, self.rho, self.p, self.acc, P, self.hash_id,
                                  self.layout, self.mask, self.start, self.cells)

    def _integrate(self):
        parallel_integrate(self.x, self.v, self.acc, self._integrate_params())

    def state(self) -> State:
        self._grid()
        self._density()
        return State(*in_particle_order(self.ids, self.x, self.v, self.rho, self.p))

    def neighbours_mean(self) -> float:
        return float(self.nbr_count.mean())

    def neighbour_lists(self) -> list[np.ndarray]:
        """Neighbours (0 < r < h) of every particle from the last density pass, particle order."""
        lists = [None] * self.scene.n
        for s in range(self.scene.n):
            lists[self.ids[s]] = np.sort(self.ids[self.nbr[s, :self.nbr_count[s]]])
        return lists


def _rebuild_unreadable_cache(namespace: dict) -> None:
    """A cache entry that cannot be read (truncated, garbage) is rebuilt, not fatal.

    Wraps the cache of every compiled function in ``namespace``: a failed load prints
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
                    print(f"sphbench: warning: unreadable Numba cache in {folder} "
                          f"({type(exc).__name__}: {' '.join(str(exc).split())}); rebuilding it",
                          file=sys.stderr)
                cache.flush()  # Numba's own reset of this function's entry
                return load(sig, target_context)

        cache.load_overload = load_overload

    for obj in list(namespace.values()):
        cache = getattr(obj, "_cache", None)
        if isinstance(obj, Dispatcher) and hasattr(cache, "_cache_path"):
            guard(cache)


_rebuild_unreadable_cache(globals())
numba.config.CACHE_DIR = _saved_cache_dir
