"""Equations of state (concept ``eos``): ``eos_pressure(rho, rho0, k, p_min, b)`` in Pa.

``k`` is in m^2/s^2 (the speed of sound c0 = sqrt(k) for every option); ``p_min`` the
pressure floor, ``b`` the Tait constant B = rho0 k / 7.  Branch-free, so that it also
runs elementwise on arrays.
"""
from __future__ import annotations

from . import Option

NO_PRESSURE_FLOOR = -1.0e30  # Pa: "no floor" (finite, so 0 * (floor - p) stays 0)
TAIT_GAMMA = 7


def linear(rho, rho0, k, p_min, b):
    """p = k (rho - rho0) (thesis Eq. 7; Müller Eq. 12), not below ``p_min``."""
    q = k * (rho - rho0)
    return q + (p_min - q) * (q < p_min)


def tait(rho, rho0, k, p_min, b):
    """p = B ((rho/rho0)^7 - 1), B = rho0 c0^2 / 7 (Monaghan 1994): to first order in
    rho - rho0 the linear EOS; stiffer under compression."""
    s = rho / rho0
    s2 = s * s
    s4 = s2 * s2
    return b * (s4 * s2 * s - 1.0)


def no_floor(scene) -> float:
    return NO_PRESSURE_FLOOR


def zero_floor(scene) -> float:
    return 0.0


OPTIONS = {
    "linear": Option("p = k (rho - rho0), tension allowed (the thesis's)",
                     bind=dict(eos_pressure=linear), coefficients=dict(p_min=no_floor)),
    "clamped": Option("p = max(k (rho - rho0), 0): no tension at free surfaces and walls",
                      bind=dict(eos_pressure=linear), coefficients=dict(p_min=zero_floor)),
    "tait": Option("Tait, gamma = 7, B = rho0 k / 7 (Monaghan 1994)",
                   bind=dict(eos_pressure=tait), coefficients=dict(p_min=no_floor)),
}
