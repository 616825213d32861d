"""The SPH physics of sphbench: every formula written once.

The step is the one of Müller, Charypar & Gross (2003), "Particle-based fluid
simulation for interactive applications" (SCA 2003), with the adjustments of the
Moraitou (2026) thesis: a symmetric (momentum-conserving) WCSPH pressure force
and a linear equation of state.  ``h`` is Müller's *support radius*: every kernel
is zero for ``r >= h``.

The pair functions below are written in plain arithmetic on scalars, without
NumPy calls, so that the same source is compiled three ways:

* by Numba (``numba.njit``) in :mod:`sph_core.drivers.numba_cpu`,
* by Taichi (``ti.func``) in :mod:`sph_core.drivers.taichi_gpu`,
* and called elementwise on NumPy arrays by the brute-force oracle
  :mod:`sph_core.reference`.

Callers do the neighbour test (``r2 < h2``) and guard ``r = 0`` for the
gradient terms: a coincident pair contributes no pressure force (never NaN).
Each function returns the *scalar factor* of a pair term; vector terms are that
factor times ``r_ab = x_a - x_b`` (pressure) or ``v_b - v_a`` (viscosity).
"""
from __future__ import annotations

import math
import types
from typing import NamedTuple

import numpy as np


def with_globals(f, **names):
    """A copy of function ``f`` whose global ``names`` are rebound.

    The backends compile each formula with their own decorator (``numba.njit``,
    ``ti.func``); a formula that calls another one must see the compiled
    version, and the grid's ``floor`` must be ``ti.floor`` under Taichi.
    """
    if not names:
        return f
    return types.FunctionType(f.__code__, {**f.__globals__, **names}, f.__name__,
                              f.__defaults__, f.__closure__)


# --------------------------------------------------------------------------
# Kernel normalisation constants (Müller et al. 2003, Eqs. 20-22)
# --------------------------------------------------------------------------


def poly6_coefficient(h: float) -> float:
    """315 / (64 pi h^9): normalisation of W_poly6 (Müller 2003, Eq. 20)."""
    return 315.0 / (64.0 * math.pi * h**9)


def spiky_coefficient(h: float) -> float:
    """15 / (pi h^6): normalisation of W_spiky (Müller 2003, Eq. 21)."""
    return 15.0 / (math.pi * h**6)


def spiky_gradient_coefficient(h: float) -> float:
    """-45 / (pi h^6): factor of grad W_spiky (Müller 2003, Eq. 21, differentiated)."""
    return -45.0 / (math.pi * h**6)


def viscosity_laplacian_coefficient(h: float) -> float:
    """45 / (pi h^6): factor of lap W_viscosity (Müller 2003, Eq. 22)."""
    return 45.0 / (math.pi * h**6)


# --------------------------------------------------------------------------
# Pair terms (scalar arithmetic only: compiled by Numba and Taichi)
# --------------------------------------------------------------------------


def poly6(r2, h2, coef):
    """W_poly6(r, h) = 315/(64 pi h^9) (h^2 - r^2)^3 for 0 <= r <= h (Müller Eq. 20).

    ``r2`` is the squared distance, ``h2 = h*h``, ``coef = poly6_coefficient(h)``.
    Valid for ``r2 <= h2``; the caller masks pairs outside the support.
    """
    d = h2 - r2
    return coef * d * d * d


def spiky(r, h, coef):
    """W_spiky(r, h) = 15/(pi h^6) (h - r)^3 for 0 <= r <= h (Müller Eq. 21).

    Only its gradient enters the step; the kernel itself is here so that the
    gradient can be checked against it.
    """
    d = h - r
    return coef * d * d * d


def spiky_gradient_factor(r, h, coef):
    """grad W_spiky(r_ab, h) = -45/(pi h^6) (h - r)^2 r_ab / |r_ab| (Müller Eq. 21).

    Returns the factor ``g`` with ``grad W = g * r_ab``, i.e.
    ``coef * (h - r)^2 / r`` with ``coef = spiky_gradient_coefficient(h)``.
    Requires ``0 < r <= h``: the caller skips coincident pairs.
    """
    d = h - r
    return coef * d * d / r


def viscosity_laplacian(r, h, coef):
    """lap W_viscosity(r, h) = 45/(pi h^6) (h - r) for 0 <= r <= h (Müller Eq. 22).

    Non-negative on [0, h], which makes the viscosity term dissipative.
    """
    return coef * (h - r)


NO_PRESSURE_FLOOR = -1.0e30  # Pa: "no floor" (finite, so 0 * (floor - p) stays 0)


def pressure(rho, rho0, k, p_min):
    """Linear equation of state p = k (rho - rho0) (thesis Eq. 7; Müller Eq. 12),
    not below ``p_min``.

    ``k`` is in m^2/s^2 (Pa per kg/m^3); the speed of sound is c = sqrt(k).
    The thesis has no floor (``p_min = NO_PRESSURE_FLOOR``); ``eos="clamped"``
    sets p_min = 0, the usual cure for the tension a density deficit at free
    surfaces and walls causes.  Written without branches so that it also
    runs elementwise on arrays.
    """
    q = k * (rho - rho0)
    return q + (p_min - q) * (q < p_min)


def pressure_acceleration_factor(m_b, p_a, rho_a, p_b, rho_b, grad_factor):
    """Symmetric WCSPH pressure term (thesis Eq. 8), per pair.

    a_pressure,a = -sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2) grad W_spiky(r_ab, h).
    Returns the scalar that multiplies ``r_ab = x_a - x_b``;
    ``grad_factor = spiky_gradient_factor(r, h, coef)``.  The bracket is
    symmetric in a and b and grad W is antisymmetric, so pair forces cancel
    exactly and linear momentum is conserved.
    """
    return -m_b * (p_a / (rho_a * rho_a) + p_b / (rho_b * rho_b)) * grad_factor


def viscosity_acceleration_factor(mu, rho_a, m_b, rho_b, laplacian):
    """Viscosity term (Müller Eq. 14, divided by rho_a; thesis Eq. 9), per pair.

    a_viscosity,a = (mu / rho_a) sum_b m_b (v_b - v_a) / rho_b lap W_visc(r_ab, h).
    Returns the scalar that multiplies ``v_b - v_a``.  The thesis prints
    ``p_b - p_a`` in its Eq. 9; the intended (Müller) form, used here, takes
    the velocity difference.
    """
    return mu / rho_a * m_b / rho_b * laplacian


def poly6_gradient_coefficient(h: float) -> float:
    """-945 / (32 pi h^9): factor of grad W_poly6 (Müller 2003, Eq. 20, differentiated)."""
    return -945.0 / (32.0 * math.pi * h**9)


def poly6_gradient_factor(r2, h2, coef):
    """grad W_poly6 = -945/(32 pi h^9) (h^2 - r^2)^2 r_ab: returns the factor of r_ab.

    It vanishes as r -> 0, which is why Müller et al. use the Spiky kernel for
    pressure; used here only to reproduce that failure (``pressure_form``).
    """
    d = h2 - r2
    return coef * d * d


# pressure_form: how the pressure acceleration is formed (Scene.pressure_form)
PRESSURE_SYMMETRIC, PRESSURE_MULLER_EQ10, PRESSURE_POLY6_GRADIENT = 0, 1, 2
PRESSURE_FORMS = {"symmetric": PRESSURE_SYMMETRIC, "muller-eq10": PRESSURE_MULLER_EQ10,
                  "poly6-gradient": PRESSURE_POLY6_GRADIENT}


def pressure_pair_factor(form, m_b, p_a, rho_a, p_b, rho_b, r, r2, h, h2, spiky_c, poly6_grad_c):
    """The factor of r_ab in the pressure acceleration of a from b, for each ``form``.

    * symmetric (default, thesis Eq. 8): :func:`pressure_acceleration_factor` with grad W_spiky;
    * muller-eq10: Müller's first, non-symmetric form (his Eq. 10),
      a = -(1/rho_a) sum_b m_b p_b / rho_b grad W_spiky: pair forces do not cancel;
    * poly6-gradient: the symmetric form with grad W_poly6, whose gradient vanishes
      at r -> 0 so nothing keeps particles apart (clustering).
    Requires 0 < r < h.
    """
    out = r - r  # a zero of r's type (float32 stays float32 under Numba)
    if form == PRESSURE_MULLER_EQ10:
        out = -m_b * p_b / (rho_b * rho_a) * spiky_gradient_factor(r, h, spiky_c)
    elif form == PRESSURE_POLY6_GRADIENT:
        out = pressure_acceleration_factor(m_b, p_a, rho_a, p_b, rho_b,
                                           poly6_gradient_factor(r2, h2, poly6_grad_c))
    else:
        out = pressure_acceleration_factor(m_b, p_a, rho_a, p_b, rho_b,
                                           spiky_gradient_factor(r, h, spiky_c))
    return out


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
BOUNDARIES = ("collide", "mirror")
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


class StepParams(NamedTuple):
    """Every number the step needs, already cast to the driver's float type.

    A NamedTuple so that Numba receives it as one typed tuple argument.
    """

    h: float
    h2: float
    poly6_c: float
    spiky_c: float
    visc_c: float
    mass: float
    rho0: float
    k: float
    mu: float
    dt: float
    gx: float
    gy: float
    gz: float
    lo_x: float
    lo_y: float
    lo_z: float
    hi_x: float
    hi_y: float
    hi_z: float
    vb_x: float
    vb_y: float
    vb_z: float
    damping: float
    offset: float
    poly6_grad_c: float
    p_min: float  # pressure floor (NO_PRESSURE_FLOOR, or 0 for eos="clamped")
    form: int  # PRESSURE_FORMS[scene.pressure_form]
    mirror: int  # 1 where scene.boundary == "mirror"


EOS_FORMS = ("linear", "clamped")


def pressure_floor(scene) -> float:
    return 0.0 if scene.eos == "clamped" else NO_PRESSURE_FLOOR


def step_params(scene, dtype=None) -> StepParams:
    """The :class:`StepParams` of a :class:`~sph_core.scene.Scene` in ``dtype``.

    ``dtype`` defaults to the scene's precision (float32 for ``"f32"``).
    """
    dt = np.dtype(dtype if dtype is not None else scene.dtype).type
    h = scene.h
    values = dict(
        h=h, h2=h * h,
        poly6_c=poly6_coefficient(h),
        spiky_c=spiky_gradient_coefficient(h),
        visc_c=viscosity_laplacian_coefficient(h),
        mass=scene.mass, rho0=scene.rho0, k=scene.k, mu=scene.mu, dt=scene.dt,
        gx=scene.gravity[0], gy=scene.gravity[1], gz=scene.gravity[2],
        lo_x=scene.box_min[0], lo_y=scene.box_min[1], lo_z=scene.box_min[2],
        hi_x=scene.box_max[0], hi_y=scene.box_max[1], hi_z=scene.box_max[2],
        vb_x=scene.box_velocity[0], vb_y=scene.box_velocity[1], vb_z=scene.box_velocity[2],
        damping=scene.damping, offset=scene.offset,
        poly6_grad_c=poly6_gradient_coefficient(h),
        p_min=pressure_floor(scene),
    )
    return StepParams(**{k_: dt(v_) for k_, v_ in values.items()},
                      form=PRESSURE_FORMS[scene.pressure_form],
                      mirror=int(scene.boundary == "mirror"))


# --------------------------------------------------------------------------
# Scene-level helpers (NumPy, not compiled)
# --------------------------------------------------------------------------


def _lattice_offsets(h: float, spacing: float) -> np.ndarray:
    """(M, 3) offsets of the cubic lattice sites within one support radius per axis
    around a site (the site itself included)."""
    reach = int(math.ceil(h / spacing))
    axis = np.arange(-reach, reach + 1) * spacing
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def lattice_density_sum(h: float, spacing: float) -> float:
    """sum_b W_poly6(|x_a - x_b|, h) over a full cubic lattice around one site.

    Used to calibrate the particle mass so that the initial lattice has density
    rho0: ``mass = rho0 / lattice_density_sum(h, spacing)`` (self term included).
    """
    offsets = _lattice_offsets(h, spacing)
    r2 = np.sum(offsets**2, axis=1)
    r2 = r2[r2 < h * h]
    return float(np.sum(poly6(r2, h * h, poly6_coefficient(h))))


def lattice_gradient_sum(h: float, spacing: float) -> float:
    """S = -(m/rho0) sum_b F(r_ab) y_ab^2 over the cubic lattice (F: the Spiky gradient
    factor, m the calibrated mass): how much of a linear pressure field's gradient the
    symmetric SPH pressure term sees (1 for the continuum).

    In still water the pressure term must balance gravity, so the pressure gradient
    settles at rho0 g / S: a relative error 1/S - 1 of the hydrostatic pressure,
    +5.6 % at h = 2 spacings, x23 at the thesis's h = spacing / 0.95.
    """
    offsets = _lattice_offsets(h, spacing)
    r = np.sqrt(np.sum(offsets**2, axis=1))
    y = offsets[:, 1]
    inside = (r > 0) & (r < h)
    f = spiky_gradient_factor(r[inside], h, spiky_gradient_coefficient(h))
    return float(-np.sum(f * y[inside] ** 2) / lattice_density_sum(h, spacing))


def sound_speed(k: float) -> float:
    """c = sqrt(k) for the linear EOS p = k (rho - rho0)."""
    return math.sqrt(k)


def smoothing_length(h: float) -> float:
    """h' of Monaghan (1992) / Morris et al. (1997), whose kernels have support 2 h':
    Müller's support radius h maps to h' = h / 2."""
    return 0.5 * h


def time_step_bounds(h: float, k: float, mu: float, rho0: float, v_max: float,
                     a_max: float) -> dict:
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


def step_dt(scene, v_max: float, a_max: float) -> float:
    """The step's dt: ``scene.dt`` when fixed; adaptive: the smallest of ``scene.dt`` and
    ``scene.cfl`` times each of :func:`time_step_bounds` (v_max, a_max at this step)."""
    if scene.dt_mode == "fixed":
        return scene.dt
    bounds = time_step_bounds(scene.h, scene.k, scene.mu, scene.rho0, v_max, a_max)
    return min(scene.dt, scene.cfl * min(bounds.values()))
