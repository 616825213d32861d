"""How the pressure acceleration is formed (concept ``pressure_form``):
``pressure_pair(m_b, p_a, rho_a, p_b, rho_b, g, r2, P)`` returns the factor of r_ab in the
acceleration of a from b; ``g`` is the kernel gradient factor, ``P`` the step's
:class:`~sph_core.sim.physics.StepParams`.
The non-default forms reproduce the failures the thesis discusses.
"""

from __future__ import annotations

from sph_core.sim.model import Option
from sph_core.sim.model.kernels import poly6_gradient, poly6_gradient_coefficient

# the coefficient every pressure form receives (``P.poly6_grad_c``; the poly6-gradient form
# reads it)
COEFFICIENTS = dict(poly6_grad_c=lambda scene: poly6_gradient_coefficient(scene.h))


def symmetric(m_b, p_a, rho_a, p_b, rho_b, g, r2, P):
    """a = -sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2) grad W (thesis Eq. 8): pair forces
    cancel exactly, so linear momentum is conserved."""
    return -m_b * (p_a / (rho_a * rho_a) + p_b / (rho_b * rho_b)) * g


def muller_eq10(m_b, p_a, rho_a, p_b, rho_b, g, r2, P):
    """Müller's first, non-symmetric form (his Eq. 10): a = -(1/rho_a) sum_b m_b p_b /
    rho_b grad W; pair forces do not cancel (a free droplet self-propels)."""
    return -m_b * p_b / (rho_b * rho_a) * g


def poly6_gradient_form(m_b, p_a, rho_a, p_b, rho_b, g, r2, P):
    """The symmetric form with grad W_poly6, which vanishes as r -> 0: nothing keeps
    particles apart (clustering)."""
    return -m_b * (p_a / (rho_a * rho_a) + p_b / (rho_b * rho_b)) * poly6_gradient(r2, P)


OPTIONS = {
    "symmetric": Option(
        "symmetric WCSPH pressure term (thesis Eq. 8), momentum-conserving",
        bind=dict(pressure_pair=symmetric),
        coefficients=COEFFICIENTS,
    ),
    "muller-eq10": Option(
        "Müller's Eq. 10, not symmetric (failure study: self-propulsion)",
        bind=dict(pressure_pair=muller_eq10),
        coefficients=COEFFICIENTS,
    ),
    "poly6-gradient": Option(
        "symmetric with the Poly6 gradient (failure study: clustering)",
        bind=dict(pressure_pair=poly6_gradient_form, poly6_gradient=poly6_gradient),
        coefficients=COEFFICIENTS,
    ),
}
