"""Viscosity (concept ``viscosity``): ``viscosity_pair(m_b, rho_a, rho_b, r, r2, vr, g, P)``
returns ``(fr, fv)``, the acceleration of a from b being ``fr r_ab + fv (v_b - v_a)``;
``vr = v_ab . r_ab``, ``g`` the kernel gradient factor, ``P`` the step's
:class:`~sph_core.sim.physics.StepParams` (``P.mu``, ``P.visc_c``, ``P.avc``, ``P.eta2``).
The flag ``VISCOSITY_ALONG_R`` says whether fr can be non-zero (drivers skip it if not);
``ARTIFICIAL_VISCOSITY`` whether ``alpha`` is read.  The host function
``physical_viscosity(scene)`` is the dynamic viscosity (Pa s) the viscous time-step bound
sees: 0 for the artificial viscosity, whose own bound is the CFL one.
"""

from __future__ import annotations

from sph_core.sim.model import Option
from sph_core.sim.model.kernels import viscosity_laplacian, viscosity_laplacian_coefficient
from sph_core.sim.model.scales import smoothing_length, sound_speed


def laplacian(m_b, rho_a, rho_b, r, r2, vr, g, P):
    """(mu / rho_a) m_b (v_b - v_a) / rho_b lap W_visc (Müller Eq. 14 over rho_a; thesis
    Eq. 9, which prints p_b - p_a for the intended velocity difference)."""
    return r - r, P.mu / rho_a * m_b / rho_b * viscosity_laplacian(r, P)


def artificial(m_b, rho_a, rho_b, r, r2, vr, g, P):
    """Monaghan (1992): a_a -= sum_b m_b Pi_ab grad W for approaching pairs (vr < 0),
    Pi_ab = -alpha c0 mu_ab / rho_ab, mu_ab = h' vr / (r^2 + 0.01 h'^2), rho_ab the mean
    density, h' = h/2; ``P.avc`` = alpha c0 h', ``P.eta2`` = (0.1 h')^2.  Zero for
    separating pairs."""
    approach = vr * (vr < 0.0)
    return m_b * P.avc * approach / (r2 + P.eta2) / (0.5 * (rho_a + rho_b)) * g, r - r


def artificial_coefficient(scene) -> float:
    """alpha c0 h' (m^2/s), the ``P.avc`` of :func:`artificial`."""
    return scene.alpha * sound_speed(scene.k) * smoothing_length(scene.h)


# the coefficients every viscosity formula receives (each option reads its own)
COEFFICIENTS = dict(
    visc_c=lambda scene: viscosity_laplacian_coefficient(scene.h), mu=lambda scene: scene.mu, avc=artificial_coefficient
)

OPTIONS = {
    "laplacian": Option(
        "Müller's Laplacian of the viscosity kernel with the scene's mu (the thesis's)",
        bind=dict(viscosity_pair=laplacian, viscosity_laplacian=viscosity_laplacian),
        flags=dict(VISCOSITY_ALONG_R=0, ARTIFICIAL_VISCOSITY=0),
        coefficients=COEFFICIENTS,
        host=dict(physical_viscosity=lambda scene: scene.mu),
    ),
    "artificial": Option(
        "Monaghan (1992) artificial viscosity, alpha = --alpha; mu unused",
        bind=dict(viscosity_pair=artificial),
        flags=dict(VISCOSITY_ALONG_R=1, ARTIFICIAL_VISCOSITY=1),
        coefficients=COEFFICIENTS,
        host=dict(physical_viscosity=lambda scene: 0.0),
    ),
}
