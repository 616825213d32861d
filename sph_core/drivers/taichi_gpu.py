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

The formulas are those of :mod:`sph_core.physics` and :mod:`sph_core.grid`,
compiled with ``ti.func`` (the grid's ``floor`` bound to ``ti.floor``).

Taichi has one runtime per process: a driver asks for (arch, precision) and
the runtime is (re)initialised when they change; drivers built on an earlier
runtime then refuse to run (``RuntimeError``).  Drivers of different particle
counts share a runtime (all data are ndarrays, passed to kernels as arguments).
Compilation happens in ``warm_up`` (outside any clock); ``sync`` is ``ti.sync()``.
"""
# no "from __future__ import annotations": Taichi reads kernel annotations as objects

import contextlib
import functools
import os
import subprocess
import sys

import numpy as np

# keep stdout clean for --json: no import banner
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
import taichi as ti  # noqa: E402

from .. import grid as _grid
from .. import physics as _phys
from .base import Driver, DriverUnavailable, State, in_particle_order

ARCHES = ("auto", "cuda", "vulkan", "metal", "cpu")
_GPU_ORDER = ("cuda", "vulkan", "metal")


# ----------------------------------------------------------------------------
# formulas, compiled by Taichi from the one source
# ----------------------------------------------------------------------------
def _tifunc(f, **globals_):
    """ti.func of a physics/grid function, with some of its globals rebound."""
    return ti.func(_phys.with_globals(f, **globals_))


poly6 = _tifunc(_phys.poly6)
spiky_gradient_factor = _tifunc(_phys.spiky_gradient_factor)
viscosity_laplacian = _tifunc(_phys.viscosity_laplacian)
pressure = _tifunc(_phys.pressure)
pressure_acceleration_factor = _tifunc(_phys.pressure_acceleration_factor)
viscosity_acceleration_factor = _tifunc(_phys.viscosity_acceleration_factor)
collide_axis = _tifunc(_phys.collide_axis)
mirror_axis = _tifunc(_phys.mirror_axis)
poly6_gradient_factor = _tifunc(_phys.poly6_gradient_factor)
pressure_pair_factor = _tifunc(
    _phys.pressure_pair_factor, spiky_gradient_factor=spiky_gradient_factor,
    pressure_acceleration_factor=pressure_acceleration_factor,
    poly6_gradient_factor=poly6_gradient_factor)
cell_coordinate = _tifunc(_grid.cell_coordinate, floor=ti.floor)
cell_id = _tifunc(_grid.cell_id)
prime_key = _tifunc(_grid.prime_key)
linear_key = _tifunc(_grid.linear_key, cell_id=cell_id)

PRIME, LINEAR = 0, 1


# ----------------------------------------------------------------------------
# backend probing and the runtime
# ----------------------------------------------------------------------------
@functools.cache
def probe_arch(arch: str) -> tuple[bool, str]:
    """Can Taichi start on ``arch`` here?  Probed in a subprocess, because a
    failed GPU init can crash the process (``ti.gpu`` segfaults without a GPU)."""
    if arch == "cpu":
        return True, "Taichi CPU backend"
    code = ("import taichi as ti, sys\n"
            f"ti.init(arch=[ti.{arch}], enable_fallback=False, log_level=ti.ERROR)\n"
            "print(ti.lang.impl.current_cfg().arch.name)\n")
    try:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=120, env={**os.environ, "TI_LOG_LEVEL": "error"})
    except (OSError, subprocess.SubprocessError) as exc:
        return False, f"unavailable: probe of {arch} failed ({exc})"
    if proc.returncode == 0 and proc.stdout.strip().endswith(arch):
        return True, f"Taichi {arch} backend"
    return False, f"unavailable: no {arch.upper() if arch == 'cuda' else arch.capitalize()} device"


def resolve_arch(arch: str) -> str:
    """Map ``auto`` to the best GPU backend present, else ``cpu``; check the others."""
    if arch not in ARCHES:
        raise ValueError(f"arch must be one of {', '.join(ARCHES)}, got {arch!r}")
    if arch == "auto":
        for candidate in _GPU_ORDER:
            if probe_arch(candidate)[0]:
                return candidate
        return "cpu"
    ok, why = probe_arch(arch)
    if not ok:
        raise DriverUnavailable(why)
    return arch


class _Runtime:
    generation = 0
    key: tuple | None = None  # (arch, precision)


def ensure_runtime(arch: str, precision: str) -> int:
    """Initialise Taichi for (arch, precision) if it is not already; return the generation."""
    key = (arch, precision)
    if _Runtime.key != key:
        if _Runtime.key is not None:
            ti.reset()
        with contextlib.redirect_stdout(sys.stderr):  # its "Starting on arch" line
            ti.init(arch=getattr(ti, arch), default_fp=ti.f32 if precision == "f32" else ti.f64,
                    default_ip=ti.i32, enable_fallback=False, log_level=ti.WARN,
                    random_seed=0)
        _Runtime.key = key
        _Runtime.generation += 1
    return _Runtime.generation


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
def k_keys(x: ti.types.ndarray(), h: float, g: ti.types.ndarray(), hash_id: ti.template(),
           keys: ti.types.ndarray(), cells: ti.types.ndarray()):
    gg = ti.Vector([g[0], g[1], g[2], g[3], g[4], g[5]])
    for i in x:
        c = _cell_of(x[i], h)
        keys[i] = _key(c, gg, hash_id)
        cells[i] = _id(c, gg)


@ti.kernel
def k_clear_cell_start(cell_start: ti.types.ndarray()):
    for k in cell_start:
        cell_start[k] = -1


@ti.kernel
def k_build_cell_start(order: ti.types.ndarray(), keys: ti.types.ndarray(),
                       cell_start: ti.types.ndarray(), cell_end: ti.types.ndarray()):
    n = order.shape[0]
    for s in order:
        k = keys[order[s]]
        if s == 0 or keys[order[s - 1]] != k:
            cell_start[k] = s
        if s == n - 1 or keys[order[s + 1]] != k:
            cell_end[k] = s + 1


@ti.kernel
def k_fill(a: ti.types.ndarray(), value: ti.i32):
    for k in a:
        a[k] = value


@ti.kernel
def k_fill_float(a: ti.types.ndarray(), value: float):
    for k in a:
        a[k] = value


@ti.kernel
def k_count(keys: ti.types.ndarray(), counts: ti.types.ndarray()):
    for i in keys:
        ti.atomic_add(counts[keys[i] + 1], 1)


SCAN_BLOCK = 512


@ti.kernel
def k_scan_blocks(a: ti.types.ndarray(), block_sums: ti.types.ndarray()):
    """Inclusive scan inside each block of SCAN_BLOCK entries (one thread per block)."""
    m = a.shape[0]
    for b in block_sums:
        acc = 0
        for q in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, m)):
            acc += a[q]
            a[q] = acc
        block_sums[b] = acc


@ti.kernel
def k_scan_block_sums(block_sums: ti.types.ndarray()):
    """Exclusive scan of the block totals (few entries: serial)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        acc = 0
        for b in range(block_sums.shape[0]):
            t = block_sums[b]
            block_sums[b] = acc
            acc += t


@ti.kernel
def k_add_block_offsets(a: ti.types.ndarray(), block_sums: ti.types.ndarray()):
    for q in a:
        a[q] += block_sums[q // SCAN_BLOCK]


@ti.kernel
def k_scatter(keys: ti.types.ndarray(), start: ti.types.ndarray(), fill: ti.types.ndarray(),
              perm: ti.types.ndarray()):
    for i in keys:
        k = keys[i]
        slot = start[k] + ti.atomic_add(fill[k], 1)
        perm[slot] = i


@ti.kernel
def k_order_buckets(start: ti.types.ndarray(), perm: ti.types.ndarray()):
    """Insertion-sort every bucket by particle index: atomics leave them in any order."""
    for k in range(start.shape[0] - 1):
        for a in range(start[k] + 1, start[k + 1]):
            v = perm[a]
            b = a - 1
            while b >= start[k] and perm[b] > v:
                perm[b + 1] = perm[b]
                b -= 1
            perm[b + 1] = v


@ti.kernel
def k_gather(perm: ti.types.ndarray(), x: ti.types.ndarray(), v: ti.types.ndarray(),
             ids: ti.types.ndarray(), cells: ti.types.ndarray(), x2: ti.types.ndarray(),
             v2: ti.types.ndarray(), ids2: ti.types.ndarray(), cells2: ti.types.ndarray()):
    for s in perm:
        i = perm[s]
        x2[s] = x[i]
        v2[s] = v[i]
        ids2[s] = ids[i]
        cells2[s] = cells[i]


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


@ti.func
def _image(xi, vi, img, lo: ti.template(), hi: ti.template(), h):
    """Image ``img`` of a particle in the walls (physics.mirror_axis per axis; img = 0:
    the particle itself): returns (point, velocity, reflection, exists)."""
    q = xi
    u = vi
    s = ti.Vector([1.0, 1.0, 1.0])
    ok = 1
    for d in ti.static(range(3)):
        c, sd, okd = mirror_axis(xi[d], lo[d], hi[d], h, (img >> d) & 1)
        q[d] = c
        s[d] = sd
        u[d] = sd * vi[d]
        ok = ok & okd
    return q, u, s, ok


@ti.func
def _walk(i, q, u, self_j, x: ti.template(), v: ti.template(), rho: ti.template(),
          p: ti.template(), order: ti.template(), cells: ti.template(), start: ti.template(),
          end: ti.template(), gg, h, h2, c6, cs, cv, c6g, form, mass, mu,
          hash_id: ti.template(), counting: ti.template(), density: ti.template(),
          with_pressure: ti.template(), with_viscosity: ti.template()):
    """The particles within h of the point q (27 cells) seen from particle i: returns
    (rho, neighbours, 0, 0) for ``density``, else the pressure and/or viscosity
    acceleration (x, y, z, 0).  q, u: x[i] and v[i] (self_j = i) or one of i's images
    in the walls (self_j = -1: the particle's own ghost counts)."""
    out = ti.Vector([0.0, 0.0, 0.0, 0.0])
    c = _cell_of(q, h)
    for dz, dy, dx in ti.static(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
        cc = c + ti.Vector([dx, dy, dz])
        target = _id(cc, gg)
        b0, b1 = _bucket(_key(cc, gg, hash_id), start, end, counting)
        for s in range(b0, b1):
            j = s
            if ti.static(not counting):
                j = order[s]
            if cells[j] == target:
                r = q - x[j]
                r2 = r.dot(r)
                if ti.static(density):
                    if r2 < h2:
                        out[0] += mass * poly6(r2, h2, c6)
                        if j != self_j:
                            out[1] += 1.0
                elif j != self_j and 0 < r2 < h2:
                    rl = ti.sqrt(r2)
                    a = ti.Vector([0.0, 0.0, 0.0])
                    if ti.static(with_pressure):
                        a += pressure_pair_factor(form, mass, p[i], rho[i], p[j], rho[j],
                                                  rl, r2, h, h2, cs, c6g) * r
                    if ti.static(with_viscosity):
                        a += viscosity_acceleration_factor(
                            mu, rho[i], mass, rho[j], viscosity_laplacian(rl, h, cv)) * (v[j] - u)
                    out += ti.Vector([a[0], a[1], a[2], 0.0])
    return out


@ti.kernel
def k_density(x: ti.types.ndarray(), rho: ti.types.ndarray(), p: ti.types.ndarray(),
              nb: ti.types.ndarray(), order: ti.types.ndarray(), cells: ti.types.ndarray(),
              start: ti.types.ndarray(), end: ti.types.ndarray(), g: ti.types.ndarray(),
              lo: ti.types.ndarray(), hi: ti.types.ndarray(), images: ti.i32,
              h: float, h2: float, c6: float, mass: float, rho0: float, k_eos: float,
              p_min: float, hash_id: ti.template(), counting: ti.template()):
    """Density (Poly6, self term included) and pressure (EOS) over the 27 cells around
    the particle and, for mirror walls (``images`` = 1 + 7), around its images."""
    gg = ti.Vector([g[0], g[1], g[2], g[3], g[4], g[5]])
    for i in x:
        acc = 0.0
        count = 0
        for img in range(images):
            q, _u, _s, ok = _image(x[i], x[i], img, lo, hi, h)
            if ok:
                w = _walk(i, q, x[i], i if img == 0 else -1, x, x, rho, p, order, cells,
                          start, end, gg, h, h2, c6, 0.0, 0.0, 0.0, 0, mass, 0.0, hash_id,
                          counting, True, False, False)
                acc += w[0]
                if img == 0:
                    count = ti.cast(w[1], ti.i32)
        rho[i] = acc
        p[i] = pressure(acc, rho0, k_eos, p_min)
        nb[i] = count


@ti.kernel
def k_clear_forces(acc: ti.types.ndarray(), gx: float, gy: float, gz: float):
    for i in acc:
        acc[i] = ti.Vector([gx, gy, gz])


@ti.kernel
def k_forces(x: ti.types.ndarray(), v: ti.types.ndarray(), rho: ti.types.ndarray(),
             p: ti.types.ndarray(), acc: ti.types.ndarray(), order: ti.types.ndarray(),
             cells: ti.types.ndarray(), start: ti.types.ndarray(), end: ti.types.ndarray(),
             g: ti.types.ndarray(), lo: ti.types.ndarray(), hi: ti.types.ndarray(),
             images: ti.i32, h: float, h2: float, cs: float, cv: float, c6g: float,
             form: ti.i32, mass: float, mu: float, hash_id: ti.template(), counting: ti.template(),
             with_pressure: ti.template(), with_viscosity: ti.template()):
    """Adds the pressure and/or viscosity accelerations (thesis Eqs. 8-9) to acc; for
    mirror walls also those of the ghosts, walked around the images and reflected back."""
    gg = ti.Vector([g[0], g[1], g[2], g[3], g[4], g[5]])
    for i in x:
        a = ti.Vector([0.0, 0.0, 0.0])
        for img in range(images):
            q, u, sgn, ok = _image(x[i], v[i], img, lo, hi, h)
            if ok:
                w = _walk(i, q, u, i if img == 0 else -1, x, v, rho, p, order, cells, start,
                          end, gg, h, h2, 0.0, cs, cv, c6g, form, mass, mu, hash_id, counting,
                          False, with_pressure, with_viscosity)
                a += sgn * ti.Vector([w[0], w[1], w[2]])  # x_i - T x_b = R (T x_i - x_b)
        acc[i] += a


@ti.kernel
def k_max_norms(v: ti.types.ndarray(), acc: ti.types.ndarray(), out: ti.types.ndarray()):
    """out[0] = max |v|^2, out[1] = max |a|^2 (out zeroed by the caller)."""
    for i in v:
        ti.atomic_max(out[0], v[i].norm_sqr())
        ti.atomic_max(out[1], acc[i].norm_sqr())


@ti.kernel
def k_integrate(x: ti.types.ndarray(), v: ti.types.ndarray(), acc: ti.types.ndarray(),
                dt: float):
    """Symplectic Euler: v += dt a; x += dt v."""
    for i in x:
        v[i] += dt * acc[i]
        x[i] += dt * v[i]


@ti.kernel
def k_collide(x: ti.types.ndarray(), v: ti.types.ndarray(), lo: ti.types.ndarray(),
              hi: ti.types.ndarray(), vb: ti.types.ndarray(), damping: float, offset: float):
    """Box collisions per axis (physics.collide_axis)."""
    for i in x:
        for d in ti.static(range(3)):
            xd, vd = collide_axis(x[i][d], v[i][d], lo[d], hi[d], vb[d], damping, offset)
            x[i][d] = xd
            v[i][d] = vd


# ----------------------------------------------------------------------------
# drivers
# ----------------------------------------------------------------------------
class _TaichiDriver(Driver):
    counting = False  # grid built by counting sort on the device (else: host sort)

    @classmethod
    def available(cls, arch: str = "auto") -> tuple[bool, str]:
        try:
            used = resolve_arch(arch)
        except DriverUnavailable as exc:
            return False, str(exc)
        if used == "cpu":
            return True, "available on Taichi's CPU backend (taichi/x64): no GPU backend here"
        return True, f"available on taichi/{used}"

    def __init__(self, scene, arch: str = "auto"):
        super().__init__(scene)
        self.arch_requested = arch
        self.arch = resolve_arch(arch)
        self.generation = ensure_runtime(self.arch, scene.precision)
        self.dtype = np.dtype(scene.dtype)
        fp = ti.f32 if scene.precision == "f32" else ti.f64
        n = scene.n
        P = _phys.step_params(scene)
        self.P = P
        self.images = 1 + _phys.MIRROR_IMAGES * P.mirror  # walks per particle: itself + images
        self.hash_id = LINEAR if scene.hash == "linear" else PRIME
        ox, oy, oz, nx, ny, _nz = _grid.grid_layout(scene.box_min, scene.box_max, scene.h)
        self.g = ti.ndarray(ti.i32, 6)
        self.g.from_numpy(np.array([ox, oy, oz, nx, ny, scene.table_size - 1], np.int32))
        vec = ti.types.vector(3, fp)
        self.x = ti.ndarray(vec, n)
        self.v = ti.ndarray(vec, n)
        self.acc = ti.ndarray(vec, n)
        self.rho = ti.ndarray(fp, n)
        self.p = ti.ndarray(fp, n)
        self.nb = ti.ndarray(ti.i32, n)
        self.keys = ti.ndarray(ti.i32, n)
        self.cells = ti.ndarray(ti.i32, n)
        self.order = ti.ndarray(ti.i32, n)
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
        if self.generation != _Runtime.generation:
            raise RuntimeError(
                f"{self.name}: Taichi was re-initialised for another arch/precision "
                f"({_Runtime.key}) after this driver was built; build it again")

    def set_state(self, x, v):
        self._check_runtime()
        self.x.from_numpy(np.asarray(x, dtype=self.dtype))
        self.v.from_numpy(np.asarray(v, dtype=self.dtype))
        self._set_ids(np.arange(self.scene.n))

    def _set_ids(self, ids):
        """Particle order of the device data (only the reordering driver has one)."""

    def _ids(self):
        return np.arange(self.scene.n)

    # the stages -------------------------------------------------------------
    def _density(self):
        P = self.P
        k_density(self.x, self.rho, self.p, self.nb, self.order, self.cells, self.start, self.end,
                  self.g, self.box[0], self.box[1], self.images, P.h, P.h2, P.poly6_c, P.mass, P.rho0, P.k, P.p_min,
                  self.hash_id,
                  self.counting)

    def _integrate(self):
        P = self.P
        dt = self.scene.dt
        if self.scene.dt_mode == "adaptive":
            k_fill_float(self.norms, 0.0)
            k_max_norms(self.v, self.acc, self.norms)
            v2, a2 = self.norms.to_numpy()  # a device -> host copy: adaptive mode only
            dt = self.dt_now(float(np.sqrt(v2)), float(np.sqrt(a2)))
        k_integrate(self.x, self.v, self.acc, dt)
        k_collide(self.x, self.v, *self.box, P.damping, P.offset)
        self._advance_clock(dt)

    def _clear_forces(self):
        k_clear_forces(self.acc, *self.gravity_now())

    def _forces_args(self):
        P = self.P
        return (self.x, self.v, self.rho, self.p, self.acc, self.order, self.cells, self.start,
                self.end, self.g, self.box[0], self.box[1], self.images, P.h, P.h2, P.spiky_c,
                P.visc_c, P.poly6_grad_c, P.form, P.mass,
                P.mu, self.hash_id, self.counting)

    def step(self, n: int = 1) -> None:
        self._check_runtime()
        super().step(n)

    def sync(self) -> None:
        ti.sync()

    def state(self) -> State:
        self._check_runtime()
        self._grid()
        self._density()
        ti.sync()
        return State(*in_particle_order(self._ids(), *(a.to_numpy() for a in
                                                       (self.x, self.v, self.rho, self.p))))

    def neighbours_mean(self) -> float:
        return float(self.nb.to_numpy().mean())

    def info(self) -> dict:
        d = super().info()
        cfg = ti.lang.impl.current_cfg()
        d.update(backend="taichi", arch=f"taichi/{arch_used()}", arch_requested=self.arch_requested,
                 is_gpu=self.arch != "cpu", taichi_version=".".join(map(str, ti.__version__)),
                 table_size=self.scene.table_size,
                 threads=cfg.cpu_max_num_threads if self.arch == "cpu" else None)
        if self.arch == "cuda":
            from .. import hardware
            gpus = hardware.gpus()
            d["device"] = gpus[0]["name"] if gpus else "CUDA device"
        elif self.arch == "cpu":
            from .. import hardware
            d["device"] = hardware.cpu_model()
        return d


class TaichiHostSort(_TaichiDriver):
    """The thesis's GPU version: fixed kernel sequence, cell-key sort on the host."""

    name = "taichi-hostsort"
    description = "Taichi kernels in the thesis's order; keys sorted on the host every step"
    counting = False

    def _grid(self):
        k_keys(self.x, self.P.h, self.g, self.hash_id, self.keys, self.cells)
        keys = self.keys.to_numpy()                            # device -> host
        self.order.from_numpy(np.argsort(keys, kind="stable").astype(np.int32))  # host -> device
        k_clear_cell_start(self.start)
        k_build_cell_start(self.order, self.keys, self.start, self.end)

    def _forces(self):
        self._clear_forces()
        k_forces(*self._forces_args(), True, False)   # pressure force kernel
        k_forces(*self._forces_args(), False, True)   # viscosity kernel


class TaichiDevice(_TaichiDriver):
    """Grid built on the device (counting sort), data reordered by key, fused force walk."""

    name = "taichi"
    description = "Taichi, device-resident: counting sort + own prefix scan, reordered data"
    counting = True

    def __init__(self, scene, arch: str = "auto"):
        super().__init__(scene, arch)
        t = scene.table_size
        fp = ti.f32 if scene.precision == "f32" else ti.f64
        vec = ti.types.vector(3, fp)
        self.fill = ti.ndarray(ti.i32, t)
        self.block_sums = ti.ndarray(ti.i32, -(-(t + 1) // SCAN_BLOCK))
        self.x2 = ti.ndarray(vec, scene.n)
        self.v2 = ti.ndarray(vec, scene.n)
        self.ids_dev = ti.ndarray(ti.i32, scene.n)
        self.ids2 = ti.ndarray(ti.i32, scene.n)
        self.cells2 = ti.ndarray(ti.i32, scene.n)
        self._set_ids(np.arange(scene.n))

    def _set_ids(self, ids):
        if hasattr(self, "ids_dev"):
            self.ids_dev.from_numpy(ids.astype(np.int32))

    def _grid(self):
        k_keys(self.x, self.P.h, self.g, self.hash_id, self.keys, self.cells)
        k_fill(self.start, 0)
        k_count(self.keys, self.start)                  # start[k+1] = count of key k
        k_scan_blocks(self.start, self.block_sums)      # inclusive scan = exclusive starts
        k_scan_block_sums(self.block_sums)
        k_add_block_offsets(self.start, self.block_sums)
        k_fill(self.fill, 0)
        k_scatter(self.keys, self.start, self.fill, self.order)
        k_order_buckets(self.start, self.order)
        k_gather(self.order, self.x, self.v, self.ids_dev, self.cells, self.x2, self.v2,
                 self.ids2, self.cells2)
        self.x, self.x2 = self.x2, self.x
        self.v, self.v2 = self.v2, self.v
        self.ids_dev, self.ids2 = self.ids2, self.ids_dev
        self.cells, self.cells2 = self.cells2, self.cells

    def _forces(self):
        self._clear_forces()
        k_forces(*self._forces_args(), True, True)

    def _ids(self):
        return self.ids_dev.to_numpy()
