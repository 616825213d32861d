"""Walls (concepts ``boundary`` and ``wall_slip``).

``collide``: box collisions only (thesis 4.1).  ``mirror``: also ghost particles, the
mirror images of the particles within h of a wall (edges and corners: images in two
and three walls), in every pair sum.  A ghost of particle b carries
``ghost_state(rho_b, p_b, dp, P)`` (``P`` the step's
:class:`~sph_core.sim.physics.StepParams`); ``mirror-hydrostatic`` adds the hydrostatic
difference between the ghost and b, dp = rho_b g . (x_ghost - x_b) (Adami et al. 2012),
to the pressure, and dp / k to the density (linearised EOS).  The ghost's velocity,
per axis in the image frame, is ``ghost_velocity(v_b, s)`` (s = -1 on a mirrored axis):
free slip reverses the normal component, no slip every component (a wall at rest).

Flag ``PARTICLE_WALLS``: 1 for an option whose walls are particles (fixed wall particles
filling the container's walls and every obstacle, :mod:`sph_core.sim.walls`), so that it
can hold a scene's ``obstacles``; the Scene refuses obstacles under any option that sets
it to 0.  The collide and mirror options are 0: the box is the only geometry they know
(collisions and mirror images in its six planes).

``dbc``: dynamic boundary conditions (Crespo, Gomez-Gesteira & Dalrymple 2007, the
walls of DualSPHysics).  The drivers append the wall particles after the fluid (each
with the fluid's mass); they never move (no kick, no drift, no collision), and each
carries a density integrated by the continuity equation over its neighbours (so the
option requires ``density="continuity"``), d rho_w/dt = sum_b m_b (v_w - v_b) . grad
W_wb with v_w = 0, floored at rho0 after each step, and the EOS pressure of that
density; the fluid feels them through the ordinary pair terms (pressure, viscosity and
diffusion alike).  The box collisions stay on as a backstop for the container.  Its
wall particles start at the hydrostatic density of their depth below the fluid's
surface where some fluid particle lies within h of them, rho0 elsewhere
(:func:`sph_core.sim.physics.wall_density`).

``adami``: fixed wall particles whose pressure is extrapolated from the fluid around
them (Adami, Hu & Adams 2012, Eq. 27, walls at rest):

    p_w = [sum_f p_f W_wf + g . sum_f rho_f (x_w - x_f) W_wf] / sum_f W_wf,

over the fluid particles f within h of w, floored at 0 (a wall never pulls on the
fluid: no suction at a free surface), 0 where no fluid is near; the wall's density is
the EOS's inverse at p_w (``eos_density``).  Flag ``EXTRAPOLATED_WALLS``: the drivers
evaluate it for every wall particle after the fluid's pressures and before the forces
(:func:`sph_core.sim.physics.pair_wall_share`, :func:`sph_core.sim.physics.wall_state`),
and the walls' own continuity rate is unused.  Like DBC it needs continuity density
(the fluid's density is carried, so the walls' mass never enters a kernel sum); the
fluid feels the walls through the ordinary pair terms.  With ``wall_slip="no-slip"``
(flag ``NO_SLIP``) a pass before the forces gives every wall particle the paper's ghost
velocity for the viscous terms (walls at rest: 2 v_w - v~_w with v_w = 0, v~_w the
fluid's velocity smoothed at the wall particle),

    v_g = -sum_f v_f W_wf / sum_f W_wf,

(:func:`sph_core.sim.physics.wall_velocity`; 0 where no fluid is near), held in the
wall particle's velocity slot from that pass to the end of the force pass: the viscous
and artificial-viscosity terms of a fluid particle read it; the kick puts every wall
particle back at rest, so the continuity pass, the outputs and the next step see
v_w = 0.  Free slip (the default) leaves the walls at rest in the viscous terms too.

Flag ``GHOST_VELOCITY``: 1 for an option whose ghosts carry a velocity that
``wall_slip`` sets (the mirror options and ``adami``); ``wall_slip="no-slip"`` is
refused under the others (``collide``, and ``dbc``, whose walls are always at rest).
"""

from __future__ import annotations

from sph_core.sim.model import Option


def same_state(rho_b, p_b, dp, P):
    return rho_b, p_b


def hydrostatic_state(rho_b, p_b, dp, P):
    """(rho_b + dp / k, p_b + dp): the ghost continues the hydrostatic field."""
    return rho_b + dp / P.k, p_b + dp


def free_slip(vb, s):
    """Image-frame velocity of a free-slip ghost: b's own (its normal part reverses
    when reflected back)."""
    return vb


def no_slip(vb, s):
    """Image-frame velocity of a no-slip ghost: -R v_b, i.e. every component reversed."""
    return -s * vb


OPTIONS = {
    "collide": Option(
        "box collisions only (the thesis's)",
        flags=dict(MIRROR=0, HYDRO_GHOST=0, PARTICLE_WALLS=0, EXTRAPOLATED_WALLS=0, GHOST_VELOCITY=0),
        bind=dict(ghost_state=same_state),
    ),
    "mirror": Option(
        "ghost particles mirrored in the walls, carrying b's density and pressure",
        flags=dict(MIRROR=1, HYDRO_GHOST=0, PARTICLE_WALLS=0, EXTRAPOLATED_WALLS=0, GHOST_VELOCITY=1),
        bind=dict(ghost_state=same_state),
    ),
    "mirror-hydrostatic": Option(
        "mirror ghosts with the hydrostatic pressure of their depth (Adami et al. 2012)",
        flags=dict(MIRROR=1, HYDRO_GHOST=1, PARTICLE_WALLS=0, EXTRAPOLATED_WALLS=0, GHOST_VELOCITY=1),
        bind=dict(ghost_state=hydrostatic_state),
    ),
    "dbc": Option(
        "fixed wall particles with continuity density and the EOS (Crespo et al. 2007; needs continuity)",
        flags=dict(MIRROR=0, HYDRO_GHOST=0, PARTICLE_WALLS=1, EXTRAPOLATED_WALLS=0, GHOST_VELOCITY=0),
        bind=dict(ghost_state=same_state),
        requires="CONTINUITY",
    ),
    "adami": Option(
        "fixed wall particles with the pressure extrapolated from the fluid, hydrostatic term "
        "included, and the EOS's density (Adami et al. 2012; needs continuity)",
        flags=dict(MIRROR=0, HYDRO_GHOST=0, PARTICLE_WALLS=1, EXTRAPOLATED_WALLS=1, GHOST_VELOCITY=1),
        bind=dict(ghost_state=same_state),
        requires="CONTINUITY",
    ),
}

SLIP = {
    "free": Option(
        "free slip: a mirror ghost's normal velocity reversed; Adami walls at rest in the viscous terms",
        flags=dict(NO_SLIP=0),
        bind=dict(ghost_velocity=free_slip),
    ),
    "no-slip": Option(
        "no slip (floor friction): a mirror ghost's whole velocity reversed; an Adami wall particle "
        "moving against the fluid around it (Adami et al. 2012)",
        flags=dict(NO_SLIP=1),
        bind=dict(ghost_velocity=no_slip),
    ),
}
