"""How density is found (concept ``density``) and how it diffuses (concept ``diffusion``).

``summation``: rho_a = sum_b m_b W_ab over the neighbours (self term included), every step.
``continuity``: d rho_a / dt = sum_b m_b v_ab . grad_a W_ab, integrated with the
velocities; it starts from the scene's initial density (hydrostatic under gravity).
``diffusion_rate(m_b, rho_a, rho_b, g, r2, gr, P)`` adds to d rho_a/dt (``g`` the kernel
gradient factor, ``gr = gravity . r_ab``; of the step's
:class:`~sph_core.sim.physics.StepParams` ``P`` it reads ``P.dcoef = 2 delta h' c0``,
``P.eta2``, ``P.rho0``, ``P.k``).
"""

from __future__ import annotations

from sph_core.sim.model import Option
from sph_core.sim.model.scales import smoothing_length, sound_speed


def continuity_rate(m_b, g, vr):
    """m_b v_ab . grad_a W_ab = m_b g (v_ab . r_ab): the pair's share of d rho_a / dt."""
    return m_b * g * vr


def no_diffusion(m_b, rho_a, rho_b, g, r2, gr, P):
    return g - g


def molteni(m_b, rho_a, rho_b, g, r2, gr, P):
    """Molteni & Colagrossi (2009): delta h' c0 sum_b V_b psi_ab . grad W,
    psi_ab = 2 (rho_a - rho_b) r_ab / (r^2 + eta^2), eta = 0.1 h'."""
    return P.dcoef * m_b / rho_b * (rho_a - rho_b) * g * r2 / (r2 + P.eta2)


def fourtakas(m_b, rho_a, rho_b, g, r2, gr, P):
    """Fourtakas et al. (2019): Molteni's term less its hydrostatic part,
    rho_a - rho_b -> rho_a - rho_b - rho0 g . r_ab / c0^2 (linearised EOS), so a
    hydrostatic column does not diffuse."""
    return P.dcoef * m_b / rho_b * (rho_a - rho_b - P.rho0 * gr / P.k) * g * r2 / (r2 + P.eta2)


DENSITY = {
    "summation": Option(
        "rho = sum_b m_b W_ab every step (the thesis's)",
        flags=dict(CONTINUITY=0),
        bind=dict(continuity_rate=continuity_rate),
    ),
    "continuity": Option(
        "d rho/dt = sum_b m_b v_ab . grad W, from the hydrostatic initial density; exact at rest",
        flags=dict(CONTINUITY=1),
        bind=dict(continuity_rate=continuity_rate),
    ),
}


def diffusion_coefficient(scene) -> float:
    """2 delta h' c0 (m^2/s), the ``P.dcoef`` of the diffusion formulas."""
    return 2.0 * scene.delta * smoothing_length(scene.h) * sound_speed(scene.k)


DIFFUSION = {
    "none": Option(
        "no density diffusion",
        bind=dict(diffusion_rate=no_diffusion),
        flags=dict(DIFFUSION=0),
        coefficients=dict(dcoef=diffusion_coefficient),
    ),
    "molteni": Option(
        "Molteni & Colagrossi (2009) density diffusion, delta = --delta (continuity only)",
        bind=dict(diffusion_rate=molteni),
        flags=dict(DIFFUSION=1),
        coefficients=dict(dcoef=diffusion_coefficient),
    ),
    "fourtakas": Option(
        "Fourtakas et al. (2019): Molteni less its hydrostatic part (continuity only)",
        bind=dict(diffusion_rate=fourtakas),
        flags=dict(DIFFUSION=1),
        coefficients=dict(dcoef=diffusion_coefficient),
    ),
}
