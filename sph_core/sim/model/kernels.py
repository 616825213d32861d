"""Smoothing kernels (concept ``kernel``).

Each option gives the density kernel ``kernel_w(r2, P)`` and the factor ``g`` of its
gradient, ``grad_a W(r_ab) = kernel_grad(r, r2, P) * r_ab``; ``P`` is the step's
:class:`~sph_core.sim.physics.StepParams` (a kernel reads ``P.h``, ``P.h2`` and its own
normalisation constants ``P.w_c``, ``P.grad_c``, coefficients of the scene that read its
support radius ``scene.h`` only; Müller's convention: W = 0 for r >= h).
Scalar arithmetic only (compiled by Numba and Taichi, evaluated on arrays by the
reference); ``sqrt`` is bound by the backend.
"""

from __future__ import annotations

import math

from sph_core.sim.model import Option


def poly6_coefficient(h: float) -> float:
    """315 / (64 pi h^9): normalisation of W_poly6 (Müller 2003, Eq. 20)."""
    return 315.0 / (64.0 * math.pi * h**9)


def spiky_coefficient(h: float) -> float:
    """15 / (pi h^6): normalisation of W_spiky (Müller 2003, Eq. 21)."""
    return 15.0 / (math.pi * h**6)


def spiky_gradient_coefficient(h: float) -> float:
    """-45 / (pi h^6): factor of grad W_spiky (Müller 2003, Eq. 21, differentiated)."""
    return -45.0 / (math.pi * h**6)


def poly6_gradient_coefficient(h: float) -> float:
    """-945 / (32 pi h^9): factor of grad W_poly6 (Müller 2003, Eq. 20, differentiated)."""
    return -945.0 / (32.0 * math.pi * h**9)


def viscosity_laplacian_coefficient(h: float) -> float:
    """45 / (pi h^6): factor of lap W_viscosity (Müller 2003, Eq. 22)."""
    return 45.0 / (math.pi * h**6)


def poly6(r2, P):
    """W_poly6 = 315/(64 pi h^9) (h^2 - r^2)^3 for r <= h (Müller Eq. 20); ``P.w_c`` its
    coefficient.  Valid for r2 <= h2; the caller masks pairs outside the support."""
    d = P.h2 - r2
    return P.w_c * d * d * d


def spiky(r, h, c):
    """W_spiky = 15/(pi h^6) (h - r)^3 for r <= h (Müller Eq. 21): only its gradient
    enters the step; the kernel is here so the gradient can be checked against it."""
    d = h - r
    return c * d * d * d


def spiky_gradient(r, r2, P):
    """grad W_spiky = -45/(pi h^6) (h - r)^2 r_ab / r (Müller Eq. 21): the factor of
    r_ab (``P.grad_c`` = -45/(pi h^6)).  Requires 0 < r <= h (the caller skips
    coincident pairs)."""
    d = P.h - r
    return P.grad_c * d * d / r


def poly6_gradient(r2, P):
    """grad W_poly6 = -945/(32 pi h^9) (h^2 - r^2)^2 r_ab: the factor of r_ab
    (``P.poly6_grad_c`` = -945/(32 pi h^9)).  It vanishes as r -> 0 (the
    ``poly6-gradient`` pressure form's failure)."""
    d = P.h2 - r2
    return P.poly6_grad_c * d * d


def viscosity_laplacian(r, P):
    """lap W_viscosity = 45/(pi h^6) (h - r) for r <= h (Müller Eq. 22): >= 0 on [0, h]
    (``P.visc_c`` = 45/(pi h^6))."""
    return P.visc_c * (P.h - r)


def wendland_c2_coefficient(h: float) -> float:
    """21 / (2 pi h^3): normalisation of the 3D Wendland C2 kernel with support h."""
    return 21.0 / (2.0 * math.pi * h**3)


def wendland_c2_gradient_coefficient(h: float) -> float:
    """-210 / (pi h^5): dW/dr / r = -210/(pi h^5) (1 - q)^3 for the 3D Wendland C2."""
    return -210.0 / (math.pi * h**5)


def wendland_c2(r2, P):
    """W = 21/(2 pi h^3) (1 - q)^4 (1 + 4 q), q = r/h <= 1 (Wendland 1995; Dehnen &
    Aly 2012, 3D, support h).  Zero at r = h, so it may be evaluated at min(r2, h2)."""
    q = sqrt(r2) / P.h  # noqa: F821 - bound by the backend
    d = 1.0 - q
    d2 = d * d
    return P.w_c * d2 * d2 * (1.0 + 4.0 * q)


def wendland_c2_gradient(r, r2, P):
    """grad W = -210/(pi h^5) (1 - q)^3 r_ab (dW/dr = -210/(pi h^4) q (1 - q)^3):
    the factor of r_ab; finite at r = 0."""
    d = 1.0 - r / P.h
    return P.grad_c * d * d * d


OPTIONS = {
    "muller": Option(
        "Poly6 density, Spiky pressure gradient, Müller's viscosity Laplacian (Müller et al. 2003, the thesis's)",
        bind=dict(kernel_w=poly6, kernel_grad=spiky_gradient),
        coefficients=dict(
            w_c=lambda scene: poly6_coefficient(scene.h), grad_c=lambda scene: spiky_gradient_coefficient(scene.h)
        ),
    ),
    "wendland-c2": Option(
        "Wendland C2 for density and gradient: no pairing instability, a gradient "
        "moment closer to 1 on the lattice (Wendland 1995)",
        bind=dict(kernel_w=wendland_c2, kernel_grad=wendland_c2_gradient),
        coefficients=dict(
            w_c=lambda scene: wendland_c2_coefficient(scene.h),
            grad_c=lambda scene: wendland_c2_gradient_coefficient(scene.h),
        ),
    ),
}
