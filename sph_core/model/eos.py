"""Equations of state (concept ``eos``): ``eos_pressure(rho, P)`` in Pa.

``P`` is the step's :class:`~sph_core.physics.StepParams`: ``P.rho0``, ``P.k`` (m^2/s^2;
the speed of sound c0 = sqrt(k) for every option), the pressure floor ``P.p_min`` and the
Tait constant ``P.tait_b`` = B = rho0 k / 7 (every option receives every EOS coefficient
and reads its own).  Branch-free, so that it also runs elementwise on arrays.  The host
function ``density_at_pressure(scene, p)`` inverts the EOS (the hydrostatic initial
density of continuity density); the flag ``EOS_GAMMA`` is the exponent of its density
ratio (1 for the linear forms).
"""

from __future__ import annotations

from . import Option

NO_PRESSURE_FLOOR = -1.0e30  # Pa: "no floor" (finite, so 0 * (floor - p) stays 0)
TAIT_GAMMA = 7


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


def no_floor(scene) -> float:
    return NO_PRESSURE_FLOOR


def zero_floor(scene) -> float:
    return 0.0


def tait_b(scene) -> float:
    """B = rho0 k / 7 (Pa), the Tait constant (``P.tait_b``)."""
    return scene.rho0 * scene.k / TAIT_GAMMA


def linear_density(scene, p):
    """The density at which the linear EOS gives pressure p: rho0 + p / k (kg/m^3)."""
    return scene.rho0 + p / scene.k


def tait_density(scene, p):
    """The density at which the Tait EOS gives pressure p: rho0 (1 + p / B)^(1/7)."""
    return scene.rho0 * (1.0 + p / tait_b(scene)) ** (1.0 / TAIT_GAMMA)


# the coefficients every EOS formula receives besides its floor (each option reads its own)
COEFFICIENTS = dict(tait_b=tait_b)

OPTIONS = {
    "linear": Option(
        "p = k (rho - rho0), tension allowed (the thesis's)",
        bind=dict(eos_pressure=linear),
        flags=dict(EOS_GAMMA=1),
        coefficients=dict(p_min=no_floor, **COEFFICIENTS),
        host=dict(density_at_pressure=linear_density),
    ),
    "clamped": Option(
        "p = max(k (rho - rho0), 0): no tension at free surfaces and walls",
        bind=dict(eos_pressure=linear),
        flags=dict(EOS_GAMMA=1),
        coefficients=dict(p_min=zero_floor, **COEFFICIENTS),
        host=dict(density_at_pressure=linear_density),
    ),
    "tait": Option(
        "Tait, gamma = 7, B = rho0 k / 7 (Monaghan 1994)",
        bind=dict(eos_pressure=tait),
        flags=dict(EOS_GAMMA=TAIT_GAMMA),
        coefficients=dict(p_min=no_floor, **COEFFICIENTS),
        host=dict(density_at_pressure=tait_density),
    ),
}
