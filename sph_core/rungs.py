"""The price of each model rung: ms per step of the thesis cube with each option of the
registry on top of the thesis model, measured in one run (``make rung-costs``).

``python -m sph_core.rungs [--n 75000] [--steps 100] [--warmup 20] --out FILE.json``
times numba-parallel (linear hash, f32) on the thesis cube at spacing 0.5 h (about 30
neighbours, h/dx = 2), for the thesis model, every single option (with what it needs:
continuity density under a diffusion option), and the default models of the validation
scenes (at their own h/dx where it is not 2); the thesis model is timed first and last,
so drift during the run shows.  Records carry the protocol's samples' statistics, the model and
the hardware.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

from . import hardware, model
from .protocol import run_protocol
from .scenes import make_scene, scene_models


def rung_models() -> list[tuple[str, dict]]:
    """(label, model options) per rung: the thesis model, each non-default option of each
    concept alone (plus its prerequisites), and each validation scene's default model."""
    out = [("thesis", {})]
    for name, concept in model.CONCEPTS.items():
        if name == "pressure_form":
            continue  # failure studies, not rungs
        for option in concept.options:
            if option == concept.default:
                continue
            choice = model.prerequisites(name, option)
            out.append((f"{name}={option}", choice))
    for scene, defaults in scene_models().items():
        if scene == "thesis-cube":
            continue
        choice = {k: v for k, v in defaults.items() if k in model.CONCEPTS and v != model.CONCEPTS[k].default}
        label = f"{scene} default"
        sf = make_scene(scene).spacing_factor
        if sf != 0.5:  # its own h/dx: the neighbour count is part of its price
            choice["spacing_factor"] = sf
            label += f" (h/dx {1 / sf:.3g})"
        out.append((label, choice))
    out.append(("thesis (again)", {}))
    return out


def measure(n: int, steps: int, warmup: int, progress=print) -> list[dict]:
    rows = []
    for label, choice in rung_models():
        # dt small enough that every rung stays stable over the timed steps (a step's
        # cost does not depend on dt; the thesis's 0.005 s diverges at h = 2 spacings)
        scene = make_scene("thesis-cube", n, hash="linear", dt=5e-4, **{"spacing_factor": 0.5, **choice})
        res = run_protocol("numba-parallel", scene, steps=steps, warmup=warmup)
        d = res.to_dict(with_hardware=False)
        d.pop("samples_ms")
        row = {
            "rung": label,
            "model": {k: getattr(scene, k) for k in model.CONCEPTS},
            **{
                k: d[k]
                for k in (
                    "n",
                    "steps",
                    "warmup",
                    "median_ms",
                    "mean_ms",
                    "min_ms",
                    "max_ms",
                    "neighbours_mean",
                    "diverged",
                    "driver_info",
                )
            },
        }
        rows.append(row)
        progress(f"{label:40s} median {row['median_ms']} ms/step")
    base = [r["median_ms"] for r in rows if r["rung"].startswith("thesis") and r["median_ms"]]
    ref = min(base) if base else None
    for r in rows:
        r["ratio_to_thesis"] = r["median_ms"] / ref if ref and r["median_ms"] else None
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="sph_core.rungs", description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=75000)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    if args.n < 1 or args.steps < 1 or not 0 <= args.warmup < args.steps:
        print("sph_core.rungs: error: need n >= 1 and 0 <= warmup < steps", file=sys.stderr)
        return 2
    folder = os.path.dirname(os.path.abspath(args.out))
    if not os.access(folder, os.W_OK):
        print(f"sph_core.rungs: error: cannot write to {folder}", file=sys.stderr)
        return 2
    rows = measure(args.n, args.steps, args.warmup, progress=lambda s: print(s, file=sys.stderr))
    doc = {
        "protocol": {
            "driver": "numba-parallel",
            "hash": "linear",
            "precision": "f32",
            "scene": "thesis-cube",
            "spacing_factor": 0.5,
            "dt": 5e-4,
            "n": args.n,
            "steps": args.steps,
            "warmup": args.warmup,
        },
        "hardware": hardware.record(),
        "rungs": rows,
    }
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(args.out) + ".tmp-", dir=folder)
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, indent=1)
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, args.out)
    print(f"wrote {args.out} ({len(rows)} rungs)")
    return 0


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


if __name__ == "__main__":
    sys.exit(main())


# ----------------------------------------------------------------------------
# The ladder sweep: the rungs tried on the validation scenes, cheapest first
# ----------------------------------------------------------------------------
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
