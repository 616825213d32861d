"""The model ladder: the rungs tried on the validation scenes, cheapest first (the
``ladder`` sweep of :mod:`sph_core.study.sweep`).  Each rung is a complete model, every
concept named, so the ladder does not move when a default does."""

from __future__ import annotations

from sph_core.sim import model

THESIS = {name: c.default for name, c in model.CONCEPTS.items()}
# the validation scenes' old default (summation density, Müller kernel, h = 2 spacings,
# mirror walls): the ladder's foot
HYDRO_FOOT = {**THESIS, "boundary": "mirror", "spacing_factor": 0.5, "gravity_ramp_s": 0.5, "dt_mode": "fixed"}
# continuity density from the hydrostatic start (no ramp), diffusion, hydrostatic ghosts
HYDRO_CONTINUITY = {
    **HYDRO_FOOT,
    "density": "continuity",
    "diffusion": "fourtakas",
    "boundary": "mirror-hydrostatic",
    "gravity_ramp_s": 0.0,
    "dt_mode": "adaptive",
}
WIDE_WENDLAND = {"kernel": "wendland-c2", "spacing_factor": 1.0 / 3.0}
DAM_FOOT = {**THESIS, "eos": "clamped", "boundary": "mirror"}
# SPHERIC Test 2: walls and box of DBC particles (continuity density), h = 2 spacings
SPHERIC_FOOT = {**THESIS, "density": "continuity", "boundary": "dbc", "spacing_factor": 0.5}
SPHERIC_WENDLAND = {**SPHERIC_FOOT, "kernel": "wendland-c2", "eos": "tait"}
SPHERIC_ADAMI = {**SPHERIC_WENDLAND, "boundary": "adami"}
SPHERIC_DEFAULT_RUNG = "... + artificial viscosity"  # the rung that is the scene's default model
SPHERIC_DX = 0.04  # m: the ladder's resolution on this 2-core machine (~11,000 fluid particles)
# the finer resolution the scene's default (DBC walls + artificial viscosity) and the rung
# with the lowest worst ratio at dx = 0.04 (Adami's no-slip walls, 3.05 on code 509529a06919)
# also run at (~26,000 fluid particles), by their labels
SPHERIC_DX_FINE = 0.03
SPHERIC_FINE_RUNGS = (SPHERIC_DEFAULT_RUNG, "Adami no-slip walls, Wendland C2, Tait EOS + Fourtakas diffusion")
# the test's own resolution (~85,000 fluid + 62,000 wall particles), for the scene's default
# only: one run of it costs about 16 minutes on 2 cores, an Adami run about twice that
SPHERIC_DX_FINEST = 0.02
SPHERIC_FINEST_RUNGS = (SPHERIC_DEFAULT_RUNG,)
# Test 2's chaotic metrics (P1's peak and its time above all) are judged over an ensemble:
# runs per rung at each resolution, differing only by their initial positions, jittered by
# this fraction of the spacing with seeds 1..K.  1e-4 and not less: in float32 a position
# near x = 3 m rounds to 2.4e-7 m, 6e-6 of dx = 0.04 m, so a smaller jitter would vanish
SPHERIC_ENSEMBLE = {SPHERIC_DX: 5, SPHERIC_DX_FINE: 3, SPHERIC_DX_FINEST: 3}
SPHERIC_ENSEMBLE_QUICK = 2
SPHERIC_JITTER = 1e-4


def ladder_rungs(quick: bool = False) -> list[tuple[str, str, dict, dict]]:
    """(scene, label, size, parameters) of every ladder case: each parameter set is a full
    model (every concept named), so the ladder does not move when a default does."""
    hydro = [
        ("summation, Müller, h/dx 2 (foot)", HYDRO_FOOT),
        ("+ hydrostatic ghosts", {**HYDRO_FOOT, "boundary": "mirror-hydrostatic"}),
        ("+ hydrostatic ghosts, clamped EOS", {**HYDRO_FOOT, "boundary": "mirror-hydrostatic", "eos": "clamped"}),
        ("Wendland C2, h/dx 2", {**HYDRO_FOOT, "kernel": "wendland-c2"}),
        ("Wendland C2, h/dx 3", {**HYDRO_FOOT, **WIDE_WENDLAND}),
        ("continuity + Fourtakas, Müller, h/dx 2", HYDRO_CONTINUITY),
        ("continuity + Molteni, Müller, h/dx 2", {**HYDRO_CONTINUITY, "diffusion": "molteni"}),
        ("continuity + Fourtakas, Wendland, h/dx 2", {**HYDRO_CONTINUITY, "kernel": "wendland-c2"}),
        ("continuity + Fourtakas, Wendland, h/dx 3", {**HYDRO_CONTINUITY, **WIDE_WENDLAND}),
        ("... at the fixed dt", {**HYDRO_CONTINUITY, **WIDE_WENDLAND, "dt_mode": "fixed"}),
        ("... + artificial viscosity", {**HYDRO_CONTINUITY, **WIDE_WENDLAND, "viscosity": "artificial"}),
        ("... + Tait EOS", {**HYDRO_CONTINUITY, **WIDE_WENDLAND, "eos": "tait"}),
    ]
    dam = [
        ("default: clamped, mirror, summation", DAM_FOOT),
        ("+ no-slip walls", {**DAM_FOOT, "wall_slip": "no-slip"}),
        ("+ hydrostatic ghosts", {**DAM_FOOT, "boundary": "mirror-hydrostatic"}),
        ("Wendland C2", {**DAM_FOOT, "kernel": "wendland-c2"}),
        ("Tait EOS", {**DAM_FOOT, "eos": "tait"}),
        ("artificial viscosity", {**DAM_FOOT, "viscosity": "artificial"}),
        (
            "continuity + Fourtakas, hydrostatic ghosts",
            {**DAM_FOOT, "density": "continuity", "diffusion": "fourtakas", "boundary": "mirror-hydrostatic"},
        ),
    ]
    spheric = [
        ("DBC foot: continuity, Müller, linear EOS, no diffusion", SPHERIC_FOOT),
        ("Wendland C2, Tait EOS", SPHERIC_WENDLAND),
        ("Wendland C2, Tait EOS + Fourtakas diffusion", {**SPHERIC_WENDLAND, "diffusion": "fourtakas"}),
        (SPHERIC_DEFAULT_RUNG, {**SPHERIC_WENDLAND, "diffusion": "fourtakas", "viscosity": "artificial"}),
        (
            "... Molteni diffusion instead",
            {**SPHERIC_WENDLAND, "diffusion": "molteni", "viscosity": "artificial"},
        ),
        # the walls' pressure extrapolated from the fluid instead of integrated (Adami)
        ("Adami walls, Wendland C2, Tait EOS + Fourtakas diffusion", {**SPHERIC_ADAMI, "diffusion": "fourtakas"}),
        (
            "Adami walls, ... + artificial viscosity",
            {**SPHERIC_ADAMI, "diffusion": "fourtakas", "viscosity": "artificial"},
        ),
        # the walls' ghost velocity against the fluid's in the viscous term (Adami's no slip)
        (
            "Adami no-slip walls, Wendland C2, Tait EOS + Fourtakas diffusion",
            {**SPHERIC_ADAMI, "diffusion": "fourtakas", "wall_slip": "no-slip"},
        ),
    ]
    if quick:  # the foot and the cheapest rungs only (tests, smoke runs)
        hydro, dam, spheric = hydro[:1] + hydro[3:4], dam[:1], spheric[:1]
    out = [("hydrostatic", label, {"n": 1000}, params) for label, params in hydro]
    res = [6] if quick else [12]
    out += [("dam-break", label, {"resolution": r}, params) for label, params in dam for r in res]
    dx = 0.08 if quick else SPHERIC_DX
    out += [("spheric-test2", label, {"dx": dx}, params) for label, params in spheric]
    if not quick:
        for finer, labels in ((SPHERIC_DX_FINE, SPHERIC_FINE_RUNGS), (SPHERIC_DX_FINEST, SPHERIC_FINEST_RUNGS)):
            out += [("spheric-test2", label, {"dx": finer}, params) for label, params in spheric if label in labels]
    return out


def ensemble_size(scene: str, size: dict, quick: bool = False) -> int:
    """How many runs judge one rung of ``scene`` at ``size``: :data:`SPHERIC_ENSEMBLE` for
    Test 2 (:data:`SPHERIC_ENSEMBLE_QUICK` in the quick ladder), one run elsewhere."""
    if scene != "spheric-test2":
        return 1
    return SPHERIC_ENSEMBLE_QUICK if quick else SPHERIC_ENSEMBLE.get(size["dx"], 1)


def ladder_cases(quick: bool = False) -> list[dict]:
    """The ladder as sweep cases (sph_core.sweep, sweep name ``ladder``).  A rung judged by
    an ensemble (:func:`ensemble_size` K > 1) is K cases, ``member`` 1..K of ``members``
    K, whose initial positions are jittered by :data:`SPHERIC_JITTER` of the spacing with
    seed = member (:func:`sph_core.sim.spheric.ensemble` judges them together)."""
    t_end = {"hydrostatic": 1.0 if quick else 2.0, "dam-break": 0.17, "spheric-test2": 0.05 if quick else 2.5}
    out = []
    for scene, label, size, params in ladder_rungs(quick):
        case = {
            "sweep": "ladder",
            "scene": scene,
            "driver": "numba-parallel",
            "t_end": t_end[scene],
            "params": {**size, **params},
            "label": label,
        }
        k = ensemble_size(scene, size, quick)
        if k == 1:
            out.append(case)
            continue
        for member in range(1, k + 1):
            perturbed = {**case["params"], "jitter": SPHERIC_JITTER, "seed": member}
            out.append({**case, "params": perturbed, "member": member, "members": k})
    return out
