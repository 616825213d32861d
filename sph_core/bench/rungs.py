"""The price of each model rung: ms per step of the thesis cube with each option of the
registry on top of the thesis model, measured in one run (``make rung-costs``).

``python -m sph_core.bench.rungs [--n 75000] [--steps 100] [--warmup 20] --out FILE.json``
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

from sph_core.bench.protocol import run_protocol
from sph_core.machine import hardware
from sph_core.sim import model
from sph_core.sim.scenes import make_scene, scene_models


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
    p = argparse.ArgumentParser(prog="sph_core.bench.rungs", description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=75000)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    if args.n < 1 or args.steps < 1 or not 0 <= args.warmup < args.steps:
        print("sph_core.bench.rungs: error: need n >= 1 and 0 <= warmup < steps", file=sys.stderr)
        return 2
    folder = os.path.dirname(os.path.abspath(args.out))
    if not os.access(folder, os.W_OK):
        print(f"sph_core.bench.rungs: error: cannot write to {folder}", file=sys.stderr)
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
