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
    if quick:  # the foot and the cheapest rungs only (tests, smoke runs)
        hydro, dam = hydro[:1] + hydro[3:4], dam[:1]
    out = [("hydrostatic", label, {"n": 1000}, params) for label, params in hydro]
    res = [6] if quick else [12]
    out += [("dam-break", label, {"resolution": r}, params) for label, params in dam for r in res]
    return out


def ladder_cases(quick: bool = False) -> list[dict]:
    """The ladder as sweep cases (sph_core.sweep, sweep name ``ladder``)."""
    t_end = {"hydrostatic": 1.0 if quick else 2.0, "dam-break": 0.17}
    return [
        {
            "sweep": "ladder",
            "scene": scene,
            "driver": "numba-parallel",
            "t_end": t_end[scene],
            "params": {**size, **params},
            "label": label,
        }
        for scene, label, size, params in ladder_rungs(quick)
    ]
