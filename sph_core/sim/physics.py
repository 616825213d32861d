"""The SPH physics of sphbench: the pair terms every driver calls, composed once.

The base step is the one of Müller, Charypar & Gross (2003), "Particle-based fluid
simulation for interactive applications" (SCA 2003), with the adjustments of the
Moraitou (2026) thesis (symmetric WCSPH pressure, linear EOS); the other options of
each term are in :mod:`sph_core.sim.model`.  ``h`` is Müller's *support radius*: every
kernel is zero for ``r >= h``.

The pair terms below call the model's formulas by name (``kernel_w``,
``kernel_grad``, ``pressure_pair``, ``viscosity_pair``, ``continuity_rate``,
``diffusion_rate``, ``eos_pressure``, ``eos_density``, ``ghost_state``, ``ghost_velocity``); a driver
compiles them with those names bound to the options of its scene
(:func:`sph_core.sim.model.namespace`), so the same source is compiled by Numba
(``numba.njit``), by Taichi (``ti.func``) and evaluated elementwise on NumPy arrays
by the brute-force oracle :mod:`sph_core.sim.reference`.  At import they are bound to the
thesis model, so they can also be called directly.

Constants reach the formulas in one argument, ``P``: the step's :class:`StepParams`
(a NamedTuple for Numba and the reference, a struct kernel argument for Taichi), read
by name (``P.h``, ``P.k``, ``P.w_c``, ...).  Its fields are :data:`BASE_FIELDS` and every
coefficient an option of the registry gives, so a new option's constant is written in
its own module and reaches every backend unchanged.

Callers do the neighbour test (``r2 < h2``) and skip ``r = 0`` for the gradient terms:
a coincident pair contributes no force (never NaN).  Vector terms are returned as the
scalar factor of ``r_ab = x_a - x_b`` and of ``v_b - v_a``: :func:`pair_rates` is the
one place a pair's accelerations and density diffusion are composed.
"""

from __future__ import annotations

import math
import types
from typing import NamedTuple

import numpy as np

from sph_core.sim import model as _model
from sph_core.sim.model.eos import NO_PRESSURE_FLOOR  # noqa: F401 - re-exported
from sph_core.sim.model.kernels import (  # noqa: F401 - re-exported for callers and tests
    poly6,
    poly6_coefficient,
    poly6_gradient,
    poly6_gradient_coefficient,
    spiky,
    spiky_coefficient,
    spiky_gradient,
    spiky_gradient_coefficient,
    viscosity_laplacian,
    viscosity_laplacian_coefficient,
    wendland_c2,
    wendland_c2_coefficient,
    wendland_c2_gradient,
    wendland_c2_gradient_coefficient,
)
from sph_core.sim.model.scales import smoothing_length, sound_speed  # noqa: F401 - re-exported

sqrt = math.sqrt  # rebound per backend (np.sqrt for the reference, ti.sqrt for Taichi)


def with_globals(f, **names):
    """A copy of function ``f`` whose global ``names`` are rebound.

    The backends compile each formula with their own decorator (``numba.njit``,
    ``ti.func``); a formula that calls another one must see the compiled
    version, and the grid's ``floor`` must be ``ti.floor`` under Taichi.
    """
    if not names:
        return f
    return types.FunctionType(f.__code__, {**f.__globals__, **names}, f.__name__, f.__defaults__, f.__closure__)


# --------------------------------------------------------------------------
# Pair terms: the composition of the model's formulas (scalar arithmetic only)
# --------------------------------------------------------------------------


def pair_density(m_b, r2, P):
    """m_b W(r_ab, h): b's share of the summation density rho_a (self term included)."""
    return m_b * kernel_w(r2, P)  # noqa: F821 - bound by the model


def pair_rates(P, m_b, rho_a, p_a, rho_b, p_b, r, r2, vr, gr):
    """b's share of a's rates, ``(fp, fr, fv, drho)``: the pressure acceleration of a
    from b is fp r_ab (thesis Eq. 8 by default), the viscous one fr r_ab + fv (v_b - v_a)
    (fr is zero unless the model's ``VISCOSITY_ALONG_R``), and drho is b's share of the
    density diffusion added to d rho_a / dt (zero without ``DIFFUSION``).

    ``vr = v_ab . r_ab``, ``gr = gravity . r_ab``; the kernel gradient is evaluated once
    for all three terms.  Every driver and the reference take a pair's rates from here;
    a caller that needs only some of them leaves the others unused (compiled away).
    Requires 0 < r < h."""
    g = kernel_grad(r, r2, P)  # noqa: F821 - bound by the model
    fp = pressure_pair(m_b, p_a, rho_a, p_b, rho_b, g, r2, P)  # noqa: F821
    fr, fv = viscosity_pair(m_b, rho_a, rho_b, r, r2, vr, g, P)  # noqa: F821
    return fp, fr, fv, diffusion_rate(m_b, rho_a, rho_b, g, r2, gr, P)  # noqa: F821


def pair_diffusion(P, m_b, rho_a, rho_b, r, r2, gr):
    """b's share of the density diffusion added to d rho_a / dt alone: the ``drho`` of
    :func:`pair_rates`, for a particle that needs no acceleration (a fixed wall
    particle).  Requires 0 < r < h."""
    return diffusion_rate(m_b, rho_a, rho_b, kernel_grad(r, r2, P), r2, gr, P)  # noqa: F821


def pair_continuity_rate(m_b, r, r2, vr, P):
    """b's share of d rho_a / dt by the continuity equation, m_b v_ab . grad W
    (``vr = v_ab . r_ab``).  Drivers evaluate it with the velocities after this step's
    kick, so that (v, rho) advance by symplectic Euler like (v, x): with the old
    velocities the pair is forward Euler, whose sound waves grow.  Requires 0 < r < h."""
    return continuity_rate(m_b, kernel_grad(r, r2, P), vr)  # noqa: F821


def pressure(rho, P):
    """The model's equation of state (Pa)."""
    return eos_pressure(rho, P)  # noqa: F821


def pair_wall_share(rho_f, p_f, r2, gr, P):
    """Fluid particle f's share of the sums that extrapolate a wall particle w's pressure
    (``boundary="adami"``; Adami, Hu & Adams 2012, Eq. 27 for a wall at rest):
    ``(W_wf, (p_f + rho_f g . (x_w - x_f)) W_wf)``, ``gr = g . (x_w - x_f)``, r2 < h^2."""
    w = kernel_w(r2, P)  # noqa: F821 - bound by the model
    return w, (p_f + rho_f * gr) * w


def wall_state(s_w, s_p, P):
    """``(rho_w, p_w)`` of an extrapolated wall particle from its sums over the fluid
    (:func:`pair_wall_share`: s_w = sum W, s_p = sum (p + rho g . r) W): p_w = s_p / s_w,
    floored at 0, and 0 where no fluid is near (s_w = 0); rho_w is the EOS's inverse at
    p_w.  Branch-free (it also runs on arrays)."""
    p_w = s_p / (s_w + (s_w <= 0.0))  # s_p is 0 where s_w is
    p_w = p_w - p_w * (p_w < 0.0)
    return eos_density(p_w, P), p_w  # noqa: F821 - bound by the model


def wall_velocity(s_vx, s_vy, s_vz, s_w):
    """The no-slip ghost velocity of an extrapolated wall particle at rest
    (``boundary="adami"``, ``wall_slip="no-slip"``; Adami, Hu & Adams 2012: 2 v_w - v~_w
    with v_w = 0): ``-(sum_f v_f W_wf) / sum_f W_wf`` per axis, from the sums over the fluid
    within h (s_w = sum W as in :func:`pair_wall_share`, s_v = sum v W), 0 where no fluid
    is near (s_w = 0).  m/s.  Branch-free (it also runs on arrays)."""
    d = s_w + (s_w <= 0.0)  # the s_v are 0 where s_w is
    return -s_vx / d, -s_vy / d, -s_vz / d


def ghost_dp(rho_b, sx, sy, sz, cx, cy, cz, P):
    """rho_b g . (x_ghost - x_b) for a mirror ghost (g = ``P.gx, P.gy, P.gz``): ``s`` the
    image's reflection (-1 on a mirrored axis), ``c = x_a + T(x_a) - 2 x_b`` per axis
    (x_ghost - x_b on a mirrored axis; the unmirrored axes drop out)."""
    return rho_b * (P.gx * (0.5 - 0.5 * sx) * cx + P.gy * (0.5 - 0.5 * sy) * cy + P.gz * (0.5 - 0.5 * sz) * cz)


# The thesis model's bindings, so the pair terms above run as plain Python too
globals().update(_model.Model(tuple(_model.PRESETS["thesis"].items())).bindings())

PAIR_TERMS = {
    f.__name__: f
    for f in (
        pair_density,
        pair_rates,
        pair_diffusion,
        pair_continuity_rate,
        pressure,
        pair_wall_share,
        wall_state,
        wall_velocity,
        ghost_dp,
    )
}


# --------------------------------------------------------------------------
# Mirror walls (Scene.boundary = "mirror"): ghost particles as images in the walls
# --------------------------------------------------------------------------
# Every particle b within h of a wall has a ghost, its mirror image in that wall,
# with b's density and pressure and the velocity mirrored (normal component
# reversed: a free-slip wall); near an edge or a corner also the images in two and
# three walls.  A fluid lattice whose outer layers lie half a spacing from the walls
# continues into its ghosts exactly, so it starts in balance at the walls.
# Drivers need no ghost arrays: the ghost of b seen from a is at the distance of b
# from a's own image T(x_a) (x_a - T x_b = R (T x_a - x_b), R the reflection), so a
# driver walks the neighbours of each image point of a (up to 7) and reflects the
# pair vectors back with R.  Box collisions stay on as the last line of defence.
MIRROR_IMAGES = 7  # images of a particle: bits 1..7 = which of x, y, z are mirrored


def mirror_axis(x, lo, hi, h, flip):
    """One axis of an image point: returns ``(coordinate, sign, exists)``.

    ``flip = 0``: the coordinate itself (sign 1).  ``flip = 1``: the image in the
    wall of this axis that lies within h of x (lo first; a box at least 2 h wide has
    at most one), sign -1; ``exists = 0`` where neither wall is within h.
    """
    c = x
    s = 1.0
    ok = 1
    if flip != 0:
        s = -1.0
        if x - lo < h:
            c = 2.0 * lo - x
        elif hi - x < h:
            c = 2.0 * hi - x
        else:
            ok = 0
    return c, s, ok


def collide_axis(x, v, lo, hi, v_box, damping, offset):
    """Box collision along one axis, after integration (thesis 4.1).

    Below ``lo``: x = lo + offset and the velocity is reflected and damped
    relative to the container, v = (v - v_box) (-damping) + v_box; above ``hi``
    the mirror image.  Returns ``(x, v)``.
    """
    xn = x
    vn = v
    if x < lo:
        xn = lo + offset
        vn = (v - v_box) * (-damping) + v_box
    elif x > hi:
        xn = hi - offset
        vn = (v - v_box) * (-damping) + v_box
    return xn, vn


# --------------------------------------------------------------------------
# Bundled step parameters, in the driver's precision
# --------------------------------------------------------------------------


# The fields every model has and the options' coefficients (the registry's,
# :func:`sph_core.sim.model.step_fields`)
BASE_FIELDS = _model.BASE_FIELDS

StepParams = NamedTuple("StepParams", [(f, float) for f in _model.step_fields()])
StepParams.__doc__ = """Every number the step needs, already cast to the driver's float type:
the :data:`BASE_FIELDS` and every coefficient the registry's options give.

The one argument that carries constants to every formula and pair term (``P.h``,
``P.k``, ...): Numba receives the NamedTuple as one typed tuple, the reference one of
float64, and the Taichi kernels a struct argument with these fields
(``ti.types.struct``).  The model's choices are not here: they are compile-time
constants of the compiled step."""


def pressure_floor(scene) -> float:
    """The model's pressure floor (Pa): its EOS option's ``p_min``."""
    return _model.resolve(scene).coefficients(scene)["p_min"]


def _kernel_option(kernel: str):
    options = _model.CONCEPTS["kernel"].options
    if kernel not in options:
        raise ValueError(f"kernel must be one of {list(options)}, got {kernel!r}")
    return options[kernel]


def kernel_coefficients(kernel: str, h: float) -> tuple[float, float]:
    """(density coefficient, gradient coefficient) of ``kernel`` at support radius h
    (a kernel's coefficients read the scene's ``h`` only)."""
    c = _kernel_option(kernel).coefficients
    at = types.SimpleNamespace(h=h)
    return c["w_c"](at), c["grad_c"](at)


def step_params(scene, dtype=None) -> StepParams:
    """The :class:`StepParams` of a :class:`~sph_core.sim.scene.Scene` in ``dtype``: the base
    fields from the scene, the rest from its model's options' coefficients.

    ``dtype`` defaults to the scene's precision (float32 for ``"f32"``).
    """
    dt = np.dtype(dtype if dtype is not None else scene.dtype).type
    h = scene.h
    hp = smoothing_length(h)
    values = dict(
        h=h,
        h2=h * h,
        mass=scene.mass,
        rho0=scene.rho0,
        k=scene.k,
        dt=scene.dt,
        gx=scene.gravity[0],
        gy=scene.gravity[1],
        gz=scene.gravity[2],
        lo_x=scene.box_min[0],
        lo_y=scene.box_min[1],
        lo_z=scene.box_min[2],
        hi_x=scene.box_max[0],
        hi_y=scene.box_max[1],
        hi_z=scene.box_max[2],
        vb_x=scene.box_velocity[0],
        vb_y=scene.box_velocity[1],
        vb_z=scene.box_velocity[2],
        damping=scene.damping,
        offset=scene.offset,
        eta2=0.01 * hp * hp,
    )
    values.update(_model.resolve(scene).coefficients(scene))
    return StepParams(**{k_: dt(values[k_]) for k_ in StepParams._fields})


# --------------------------------------------------------------------------
# Scene-level helpers (NumPy, not compiled)
# --------------------------------------------------------------------------


def _lattice_offsets(h: float, spacing: float) -> np.ndarray:
    """(M, 3) offsets of the cubic lattice sites within one support radius per axis
    around a site (the site itself included)."""
    reach = int(math.ceil(h / spacing))
    axis = np.arange(-reach, reach + 1) * spacing
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def kernel_params(kernel: str, h: float) -> types.SimpleNamespace:
    """The step parameters a kernel reads at support radius h, to evaluate it outside a
    step: ``h``, ``h2`` and its coefficients (``w_c``, ``grad_c``)."""
    at = types.SimpleNamespace(h=h)
    return types.SimpleNamespace(h=h, h2=h * h, **{f: c(at) for f, c in _kernel_option(kernel).coefficients.items()})


def _numpy_kernel(kernel: str):
    """The kernel's w(r2, P) and gradient factor(r, r2, P) evaluated on arrays
    (sqrt = np.sqrt)."""
    opt = _kernel_option(kernel)
    ns = {"sqrt": np.sqrt}
    return (_model.copy_function(opt.bind["kernel_w"], ns), _model.copy_function(opt.bind["kernel_grad"], ns))


def self_density(scene) -> float:
    """m W(0, h): a particle's own share of its summation density (kg/m^3), in the
    scene's kernel (float64)."""
    w, _ = _numpy_kernel(scene.kernel)
    return float(scene.mass * w(0.0, kernel_params(scene.kernel, scene.h)))


def lattice_density_sum(h: float, spacing: float, kernel: str = "muller") -> float:
    """sum_b W(|x_a - x_b|, h) over a full cubic lattice around one site.

    Used to calibrate the particle mass so that the initial lattice has density
    rho0: ``mass = rho0 / lattice_density_sum(h, spacing, kernel)`` (self term included).
    """
    offsets = _lattice_offsets(h, spacing)
    r2 = np.sum(offsets**2, axis=1)
    r2 = r2[r2 < h * h]
    w, _ = _numpy_kernel(kernel)
    return float(np.sum(w(r2, kernel_params(kernel, h))))


def lattice_gradient_sum(h: float, spacing: float, kernel: str = "muller") -> float:
    """S = -(m/rho0) sum_b F(r_ab) y_ab^2 over the cubic lattice (F: the kernel gradient
    factor, m the calibrated mass): how much of a linear pressure field's gradient the
    symmetric SPH pressure term sees (1 for the continuum).

    In still water the pressure term must balance gravity, so the pressure gradient
    settles at rho0 g / S: a relative error 1/S - 1 of the hydrostatic pressure.
    """
    offsets = _lattice_offsets(h, spacing)
    r2 = np.sum(offsets**2, axis=1)
    r = np.sqrt(r2)
    y = offsets[:, 1]
    inside = (r > 0) & (r < h)
    _, grad = _numpy_kernel(kernel)
    f = grad(r[inside], r2[inside], kernel_params(kernel, h))
    return float(-np.sum(f * y[inside] ** 2) / lattice_density_sum(h, spacing, kernel))


def density_at_pressure(scene, p):
    """The density (kg/m^3, float64) at which the scene's EOS gives ``p`` (Pa) more than
    its pressure at rho0: the EOS option's own inverse ``eos_density`` (the one the
    drivers compile for extrapolated walls) at eos_pressure(rho0) + p, on NumPy arrays.
    A uniform background pressure adds no force, so a hydrostatic start measures p above
    it: rho0 + p / k for the linear forms, rho0 (1 + p / B)^(1/7) for Tait."""
    model = _model.resolve(scene)
    f = {n: _model.copy_function(model.bindings()[n], {"sqrt": np.sqrt}) for n in ("eos_pressure", "eos_density")}
    P = step_params(scene, np.float64)
    return f["eos_density"](f["eos_pressure"](P.rho0, P) + np.asarray(p, np.float64), P)


def _hydrostatic_density(scene, x: np.ndarray, surface_of: np.ndarray) -> np.ndarray | None:
    """The EOS's inverse (:func:`density_at_pressure`) at p = rho0 g d for the points
    ``x``, d their depth below the highest point of ``surface_of`` plus half the lattice's
    spacing along the vertical, under the gravity at t = 0 (float64); None where there is no gravity or no stiffness."""
    g = np.asarray(gravity_at(scene, 0.0))
    gn = float(np.linalg.norm(g))
    if gn == 0 or scene.k == 0:
        return None
    up = -g / gn
    half = 0.5 * float(scene.lattice_spacings() @ np.abs(up))
    depth = np.maximum((surface_of @ up).max() + half - x @ up, 0.0)
    return density_at_pressure(scene, scene.rho0 * gn * depth)


def initial_density(scene, x: np.ndarray) -> np.ndarray:
    """The starting density of continuity density: hydrostatic under the gravity at
    t = 0, the EOS's inverse (:func:`density_at_pressure`) at p = rho0 g d, e.g.
    rho0 + rho0 g d / k for the linear EOS, d the depth below the highest particle plus
    half a spacing (float64)."""
    x = np.asarray(x, dtype=np.float64)
    rho = _hydrostatic_density(scene, x, x) if len(x) else None
    return np.full(len(x), scene.rho0) if rho is None else rho


def wall_density(scene, x_fluid: np.ndarray, x_wall: np.ndarray) -> np.ndarray:
    """The starting density of fixed wall particles (``boundary="dbc"``): the hydrostatic
    density of :func:`initial_density` at the wall particle's depth below the fluid's
    surface (the highest fluid particle plus half a spacing) where some fluid particle
    lies within h of it, rho0 elsewhere (a wall no fluid touches yet).  float64."""
    from scipy.spatial import cKDTree

    x_fluid = np.asarray(x_fluid, dtype=np.float64)
    x_wall = np.asarray(x_wall, dtype=np.float64)
    rho = np.full(len(x_wall), float(scene.rho0))
    if len(x_wall) == 0 or len(x_fluid) == 0:
        return rho
    near = np.isfinite(cKDTree(x_fluid).query(x_wall, distance_upper_bound=scene.h)[0])
    hydro = _hydrostatic_density(scene, x_wall[near], x_fluid)
    if hydro is not None:
        rho[near] = hydro
    return rho


def time_step_bounds(h: float, k: float, mu: float, rho0: float, v_max: float, a_max: float) -> dict:
    """The three explicit time-step bounds, with h' = h/2 (see :func:`smoothing_length`).

    CFL (Monaghan 1992): dt <= 0.25 h' / (c + v_max);
    viscous (Morris et al. 1997): dt <= 0.125 h'^2 / nu, nu = mu / rho0;
    force (Monaghan 1992): dt <= 0.25 sqrt(h' / a_max).
    An infinite bound means the term does not limit (mu = 0, a_max = 0).
    """
    hp = smoothing_length(h)
    c = sound_speed(k)
    nu = mu / rho0
    return {
        "cfl": 0.25 * hp / (c + v_max) if c + v_max > 0 else math.inf,
        "viscous": 0.125 * hp * hp / nu if nu > 0 else math.inf,
        "force": 0.25 * math.sqrt(hp / a_max) if a_max > 0 else math.inf,
    }


def gravity_at(scene, t: float) -> tuple:
    """Gravity at time t: ramped linearly from 0 over ``scene.gravity_ramp_s`` (if > 0)."""
    ramp = scene.gravity_ramp_s
    scale = 1.0 if ramp <= 0 else min(1.0, t / ramp)
    return tuple(g * scale for g in scene.gravity)


def physical_viscosity(scene) -> float:
    """The dynamic viscosity (Pa s) of the model's viscosity option: the scene's mu for
    the Laplacian, 0 where the model has none (artificial)."""
    return _model.resolve(scene).host("physical_viscosity")(scene)


def step_dt(scene, v_max: float, a_max: float) -> float:
    """The step's dt: ``scene.dt`` when fixed; adaptive: the smallest of ``scene.dt`` and
    ``scene.cfl`` times each of :func:`time_step_bounds` (v_max, a_max at this step)."""
    if scene.dt_mode == "fixed":
        return scene.dt
    bounds = time_step_bounds(scene.h, scene.k, physical_viscosity(scene), scene.rho0, v_max, a_max)
    return min(scene.dt, scene.cfl * min(bounds.values()))


# Everything a driver compiles from this module, by name (with the model's formulas)
COMPILED = {**PAIR_TERMS, "mirror_axis": mirror_axis, "collide_axis": collide_axis}
