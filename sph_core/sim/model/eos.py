"""Equations of state (concept ``eos``): ``eos_pressure(rho, P)`` in Pa.

``P`` is the step's :class:`~sph_core.sim.physics.StepParams`: ``P.rho0``, ``P.k`` (m^2/s^2;
the speed of sound c0 = sqrt(k) for every option), the pressure floor ``P.p_min``, the
Tait constant ``P.tait_b`` = B = rho0 k / 7 and the background pressure ``P.p_background``
(every option receives every EOS coefficient and reads its own).  Branch-free, so that it
also runs elementwise on arrays.  Each option's ``eos_density(p, P)`` inverts its
``eos_pressure``: compiled for extrapolated walls, and on the host the hydrostatic initial
density of continuity density (:func:`sph_core.sim.physics.density_at_pressure`); the
flag ``EOS_GAMMA`` is the exponent of its density ratio (1 for the linear forms).
"""

from __future__ import annotations

from sph_core.sim.model import Option

NO_PRESSURE_FLOOR = -1.0e30  # Pa: "no floor" (finite, so 0 * (floor - p) stays 0)
TAIT_GAMMA = 7
BACKGROUND = 0.05  # the background pressure of linear-background, in units of rho0 k


def linear(rho, P):
    """p = k (rho - rho0) (thesis Eq. 7; Müller Eq. 12), not below ``P.p_min``."""
    q = P.k * (rho - P.rho0)
    return q + (P.p_min - q) * (q < P.p_min)


def tait(rho, P):
    """p = B ((rho/rho0)^7 - 1), B = rho0 c0^2 / 7 (Monaghan 1994): to first order in
    rho - rho0 the linear EOS; stiffer under compression."""
    s = rho / P.rho0
    s2 = s * s
    s4 = s2 * s2
    return P.tait_b * (s4 * s2 * s - 1.0)


def linear_background(rho, P):
    """p = k (rho - rho0) + p_b: the linear EOS on a constant background pressure
    ``P.p_background`` (Morris, Fox & Zhu 1997, whose p = c^2 rho is the background
    rho0 c^2; Adami, Hu & Adams 2013).  A uniform background adds no force inside the
    fluid; it keeps the pressure positive where the density falls up to p_b / k below
    rho0, the remedy for the tensile instability (particles clumping under negative
    pressure).  At a free surface nothing outside balances it and it pushes the outer
    particles out: for confined flows."""
    return P.k * (rho - P.rho0) + P.p_background


def linear_inverse(p, P):
    """The density at which the linear EOS gives pressure p >= p_min: rho0 + p / k
    (the wall density of extrapolated-pressure walls)."""
    return P.rho0 + p / P.k


def tait_inverse(p, P):
    """The density at which the Tait EOS gives pressure p > -B: rho0 (1 + p / B)^(1/7)."""
    return P.rho0 * (1.0 + p / P.tait_b) ** (
        1.0 / 7.0
    )  # gamma = TAIT_GAMMA (a literal: compiled copies see no module names)


def linear_background_inverse(p, P):
    """The density at which :func:`linear_background` gives pressure p: rho0 + (p - p_b) / k."""
    return P.rho0 + (p - P.p_background) / P.k


def no_floor(scene) -> float:
    return NO_PRESSURE_FLOOR


def zero_floor(scene) -> float:
    return 0.0


def tait_b(scene) -> float:
    """B = rho0 k / 7 (Pa), the Tait constant (``P.tait_b``)."""
    return scene.rho0 * scene.k / TAIT_GAMMA


def background_pressure(scene) -> float:
    """p_b = 0.05 rho0 k (Pa): the background of :func:`linear_background`, 5 % of
    rho0 c0^2, which keeps the pressure positive down to a 5 % density deficit."""
    return BACKGROUND * scene.rho0 * scene.k


# the coefficients every EOS formula receives besides its floor (each option reads its own)
COEFFICIENTS = dict(tait_b=tait_b, p_background=background_pressure)

OPTIONS = {
    "linear": Option(
        "p = k (rho - rho0), tension allowed (the thesis's)",
        bind=dict(eos_pressure=linear, eos_density=linear_inverse),
        flags=dict(EOS_GAMMA=1),
        coefficients=dict(p_min=no_floor, **COEFFICIENTS),
    ),
    "clamped": Option(
        "p = max(k (rho - rho0), 0): no tension at free surfaces and walls",
        bind=dict(eos_pressure=linear, eos_density=linear_inverse),
        flags=dict(EOS_GAMMA=1),
        coefficients=dict(p_min=zero_floor, **COEFFICIENTS),
    ),
    "tait": Option(
        "Tait, gamma = 7, B = rho0 k / 7 (Monaghan 1994)",
        bind=dict(eos_pressure=tait, eos_density=tait_inverse),
        flags=dict(EOS_GAMMA=TAIT_GAMMA),
        coefficients=dict(p_min=no_floor, **COEFFICIENTS),
    ),
    "linear-background": Option(
        "p = k (rho - rho0) + p_b, p_b = 0.05 rho0 k: a background pressure against the "
        "tensile instability (Morris et al. 1997; Adami et al. 2013), for confined flows",
        bind=dict(eos_pressure=linear_background, eos_density=linear_background_inverse),
        flags=dict(EOS_GAMMA=1),
        coefficients=dict(p_min=no_floor, **COEFFICIENTS),
    ),
}
