"""Resumable parameter sweeps for the accuracy and stability study.

Each case (scene, parameters, driver, simulated time) runs as an independent job
and writes its own JSON file (``<out>/<case id>.json``) with the full scene,
driver record, hardware, the measured cost (wall milliseconds per simulated
second, stepping only, compilation excluded), the validation metric, and its
status: ``ok``, ``diverged`` (with the reason and step) or ``crashed`` (with the
error).  A rerun skips cases whose file exists; a crash or a divergence never
stops the sweep.  ``python -m sph_core.sweep NAME [--quick] --out DIR``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
import traceback

import numpy as np

from . import hardware, physics, validation
from .diagnostics import Monitor
from .drivers import make_driver
from .scenes import make_scene


def case_id(case: dict) -> str:
    text = json.dumps(case, sort_keys=True)
    return f"{case['sweep']}-{hashlib.sha1(text.encode()).hexdigest()[:12]}"


def _metric(scene, state, series):
    """The scene's validation metric (lower is better) and extras, for the final state."""
    if scene.name == "dam-break":
        T, Z = zip(*series)
        try:
            return validation.front_rms(T, Z), {"front": series}
        except ValueError as exc:  # a short (stability) run does not reach T = 3
            return None, {"front": series, "note": str(exc)}
    if scene.name == "hydrostatic":
        e = validation.hydrostatic_errors(state.x, state.p, state.rho, scene)
        return e["pressure_rms"], e
    ratio = state.rho.astype(np.float64) / scene.rho0
    return float(np.abs(ratio - 1).max()), {"rho_mean_ratio": float(ratio.mean())}


def predicted_bounds(scene) -> dict:
    """The CFL, viscous and force bounds of a case (physics.time_step_bounds, h' = h/2),
    with a_max = g and the scene's speed scale: 0 for still water, the collapse speed
    sqrt(2 g 2a) for the dam break, free fall over the box otherwise."""
    g = float(np.linalg.norm(scene.gravity))
    if scene.name == "hydrostatic":
        v_max = 0.0
    elif "a" in scene.extra:
        v_max = math.sqrt(2 * g * 2 * scene.extra["a"])
    else:
        v_max = math.sqrt(2 * g * (scene.box_max[1] - scene.box_min[1]))
    return physics.time_step_bounds(scene.h, scene.k, scene.mu, scene.rho0, v_max, g)


def run_case(case: dict, out_dir: str, check_every: int = 25) -> dict:
    """Run one case unless its file exists; returns its record."""
    path = os.path.join(out_dir, case_id(case) + ".json")
    if os.path.exists(path):
        with open(path) as f:
            return json.load(f)
    rec = {"case": case, "id": case_id(case), "status": "crashed"}
    try:
        params = dict(case["params"])
        scene = make_scene(case["scene"], params.pop("n", None), **params)
        rec["scene"] = scene.to_dict()
        driver = make_driver(case["driver"], scene)
        driver.warm_up()
        rec["driver_info"] = driver.info()
        monitor = Monitor(scene, still=scene.name == "hydrostatic",
                          settle_s=max(2.0 * scene.gravity_ramp_s, 0.5))
        series, wall, reason = [], 0.0, None
        t_end = case["t_end"]
        a = scene.extra.get("a")
        if a:  # the surge front Z(T), starting from the column at rest
            series.append((0.0, validation.surge_front(scene.initial_state()[0], scene)))
        while driver.time < t_end * (1 - 1e-12):
            t0 = time.perf_counter()
            driver.step(check_every)
            driver.sync()
            wall += time.perf_counter() - t0
            state = driver.state()
            reason = monitor.check(state, driver.time)
            if a:
                series.append((float(validation.dimensionless_time(driver.time, scene)),
                               validation.surge_front(state.x, scene)))
            if reason:
                break
        rec.update(steps=driver.steps_done, t_sim=driver.time, wall_s=wall,
                   cost_ms_per_sim_s=1e3 * wall / max(driver.time, 1e-300),
                   dt_mean=driver.time / max(driver.steps_done, 1))
        if reason:
            rec.update(status="diverged", reason=reason, diverged_at_step=driver.steps_done)
        else:
            err, extra = _metric(scene, state, series)
            rec.update(status="ok", error=err, metrics=extra)
        rec["predicted_dt_bounds"] = predicted_bounds(scene)
    except Exception as exc:  # a crashed case is recorded and the sweep goes on
        rec.update(status="crashed", error_message=f"{type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc(limit=5))
    rec["hardware"] = hardware.record()
    os.makedirs(out_dir, exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump(rec, f)
    os.replace(path + ".tmp", path)
    return rec


def _grid(sweep, scene, driver, t_end, **axes):
    """Every combination of the axes (name -> list of values) as cases."""
    import itertools

    names = list(axes)
    for values in itertools.product(*axes.values()):
        yield {"sweep": sweep, "scene": scene, "driver": driver, "t_end": t_end,
               "params": dict(zip(names, values))}


def cases(name: str, quick: bool = False) -> list[dict]:
    """The cases of a named sweep (``quick``: a small variant for tests and smoke runs)."""
    if name == "stability":
        # (dt, k): still water in the hydrostatic tank (h = 1 m), 1.5 s
        dts = [0.0025, 0.005, 0.01, 0.02, 0.04] if not quick else [0.005, 0.02]
        ks = [1e3, 1e4, 1e5] if not quick else [1e4]
        out = list(_grid("stability", "hydrostatic", "numba-parallel", 1.5 if not quick else 0.5,
                         n=[1000], dt=dts, k=ks))
        if not quick:
            # (dt, resolution): the dam break at fixed dt, h = a / (resolution * 0.5)
            out += list(_grid("stability", "dam-break", "numba-parallel", 0.05,
                              resolution=[8, 12, 16],
                              dt=[1.25e-5, 2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3],
                              dt_mode=["fixed"]))
        return out
    if name == "accuracy":
        if quick:
            return list(_grid("accuracy", "dam-break", "numba-parallel", 0.17,
                              resolution=[6], spacing_factor=[0.5], precision=["f32"]))
        out = list(_grid("accuracy", "dam-break", "numba-parallel", 0.17,
                         resolution=[8, 12, 16], spacing_factor=[0.5, 1 / 1.3],
                         precision=["f32", "f64"]))
        out += list(_grid("accuracy", "hydrostatic", "numba-parallel", 2.5,
                          n=[1000, 8000], spacing_factor=[0.95, 0.5], dt_mode=["fixed", "adaptive"],
                          eos=["clamped"]))
        return out
    raise ValueError(f"unknown sweep {name!r}; choose from stability, accuracy")


def run_sweep(name: str, out_dir: str, quick: bool = False, progress: bool = True) -> list[dict]:
    from tqdm import tqdm

    todo = cases(name, quick)
    records = []
    bar = tqdm(todo, desc=f"sweep {name}", unit="case", file=sys.stderr, disable=not progress)
    for case in bar:
        rec = run_case(case, out_dir)
        bar.set_postfix_str(f"{rec['status']}")
        records.append(rec)
    return records


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="sph_core.sweep", description=__doc__.splitlines()[0])
    p.add_argument("name", choices=("stability", "accuracy"))
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default="results/sweeps")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    recs = run_sweep(args.name, args.out, args.quick)
    counts = {s: sum(r["status"] == s for r in recs) for s in ("ok", "diverged", "crashed")}
    print(f"sweep {args.name}: {len(recs)} cases {counts} in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
