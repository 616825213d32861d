"""Resumable parameter sweeps for the accuracy and stability study.

Each case (scene, parameters, driver, simulated time) runs as an independent job
and writes its own JSON file (``<out>/<case id>.json``) with the full scene,
driver record, hardware, the code version, the measured cost (wall milliseconds per simulated
second, stepping only, compilation excluded), the validation metric, and its
status: ``ok``, ``diverged`` (with the reason and step) or ``crashed`` (with the
error).  A rerun skips cases whose file exists (the id hashes the case and the
code version, so records of other code are not reused); a crash or a divergence
never stops the sweep.  ``python -m sph_core.sweep NAME [--quick] --out DIR``.
"""
from __future__ import annotations

import argparse
import datetime
import functools
import hashlib
import json
import math
import os
import sys
import time
import traceback

import numpy as np

from . import diagnostics, hardware, physics, validation
from .diagnostics import Monitor
from .drivers import State, make_driver
from .scenes import make_scene


@functools.cache
def code_version() -> str:
    """Fingerprint of the code a case's result depends on (physics, model registry, grid,
    scenes, drivers, metrics, detectors, this module): part of every case id, so a
    record made by other code is never taken for a finished case.  It hashes what the
    code computes (bytecode and constants, :mod:`sph_core.fingerprint`), so a comment or
    docstring edit keeps the records."""
    import importlib
    import pkgutil

    from . import drivers, fingerprint, grid, model, scenes
    from . import scene as scene_mod

    mods = [physics, grid, scene_mod, scenes, validation, diagnostics, sys.modules[__name__]]
    for pkg in (model, drivers):
        mods.append(pkg)
        mods += [importlib.import_module(f"{pkg.__name__}.{m.name}")
                 for m in pkgutil.iter_modules(pkg.__path__)]
    return fingerprint.modules_fingerprint(mods)


def case_id(case: dict) -> str:
    text = json.dumps(case, sort_keys=True) + code_version()
    return f"{case['sweep']}-{hashlib.sha1(text.encode()).hexdigest()[:12]}"


def _metric(scene, state, series, frames, initial_energy):
    """The scene's validation metric (lower is better) and extras.

    dam-break: the shifted RMS of the body front (validation.front_errors), with the raw
    fronts, the column height and the front series; hydrostatic: the per-particle
    pressure error of the final state (validation.particle_pressure_error), with the
    layer- and time-averaged profile error over ``frames`` (the last third of the run);
    otherwise (the thesis cube, no analytic answer): the mean density deviation
    |rho/rho0 - 1| of the final state, with the kinetic energy left in the settled
    pool and the momentum drift as extras.
    """
    if scene.name == "dam-break":
        T, Z, Zb, hc = (list(c) for c in zip(*series))
        extra = {"front": [[t, z] for t, z in zip(T, Z)],
                 "front_body": [[t, z] for t, z in zip(T, Zb)],
                 "column_height": [[t, c] for t, c in zip(T, hc)]}
        try:
            extra.update(validation.front_errors(T, Z, Zb))
            return extra["front_shifted_rms"], extra
        except ValueError as exc:  # a short (stability) run does not reach T = 3
            return None, {**extra, "note": str(exc)}
    if scene.name == "hydrostatic":
        e = validation.hydrostatic_errors(frames, scene)
        e["profile_error"] = e["pressure_rms"]
        e["particle_error"] = validation.particle_pressure_error(state, scene)
        e["predicted_gradient_error"] = 1.0 / physics.lattice_gradient_sum(
            scene.h, scene.spacing, scene.kernel) - 1.0
        return e["particle_error"], e
    m = diagnostics.metrics(state, scene)
    g = float(np.linalg.norm(scene.gravity))
    v_scale = math.sqrt(2 * g * (scene.box_max[1] - scene.box_min[1]))
    extra = {"rho_dev_max": m["rho_max_deviation"], "rho_mean_ratio": m["rho_mean_ratio"],
             "kinetic_energy_fraction": m["kinetic_energy_j"] / max(initial_energy, 1e-300),
             "momentum_drift": float(np.linalg.norm(m["momentum_kg_m_s"]))
             / (scene.n * scene.mass * v_scale)}
    ratio = state.rho.astype(np.float64) / scene.rho0
    return float(np.abs(ratio - 1).mean()), extra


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
    return physics.time_step_bounds(scene.h, scene.k, physics.physical_viscosity(scene),
                                    scene.rho0, v_max, g)


def run_case(case: dict, out_dir: str, check_every: int = 25) -> dict:
    """Run one case unless its file exists; returns its record."""
    path = os.path.join(out_dir, case_id(case) + ".json")
    if os.path.exists(path):
        with open(path) as f:
            return json.load(f)
    rec = {"case": case, "id": case_id(case), "code_version": code_version(), "status": "crashed"}
    try:
        params = dict(case["params"])
        scene = make_scene(case["scene"], params.pop("n", None), **params)
        rec["scene"] = scene.to_dict()
        driver = make_driver(case["driver"], scene)
        driver.warm_up()
        rec["driver_info"] = driver.info()
        x0, v0 = scene.initial_state()
        monitor = Monitor(scene, still=scene.name == "hydrostatic",
                          settle_s=max(2.0 * scene.gravity_ramp_s, 0.5),
                          initial=State(x0, v0, None, None))
        series, frames, wall, reason = [], [], 0.0, None
        t_end = case["t_end"]
        a = scene.extra.get("a")
        def front(x, t):  # the surge fronts and the column height at time t
            return (float(validation.dimensionless_time(t, scene)),
                    validation.surge_front(x, scene), validation.body_front(x, scene),
                    validation.column_height(x, scene))

        if a:  # the surge front Z(T), starting from the column at rest
            series.append(front(x0, 0.0))
        while driver.time < t_end * (1 - 1e-12):
            t0 = time.perf_counter()
            driver.step(check_every)
            driver.sync()
            wall += time.perf_counter() - t0
            state = driver.state()
            reason = monitor.check(state, driver.time)
            if a:
                series.append(front(state.x, driver.time))
            if scene.name == "hydrostatic" and driver.time >= 2.0 * t_end / 3.0:
                frames.append(state)  # the settled tank: the last third of the run
            if reason:
                break
        rec.update(steps=driver.steps_done, t_sim=driver.time, wall_s=wall,
                   cost_ms_per_sim_s=1e3 * wall / max(driver.time, 1e-300),
                   dt_mean=driver.time / max(driver.steps_done, 1))
        if reason:
            rec.update(status="diverged", reason=reason, diverged_at_step=driver.steps_done)
        else:
            err, extra = _metric(scene, state, series, frames, monitor.potential_energy)
            rec.update(status="ok", error=err, metrics=extra)
        rec["predicted_dt_bounds"] = predicted_bounds(scene)
    except Exception as exc:  # a crashed case is recorded and the sweep goes on
        rec.update(status="crashed", error_message=f"{type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc(limit=5))
    rec["hardware"] = hardware.record()
    rec["finished_utc"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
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


def _case(sweep, scene, driver, t_end, **params):
    return {"sweep": sweep, "scene": scene, "driver": driver, "t_end": t_end, "params": params}


SWEEPS = ("stability", "stiffness", "accuracy")


def cases(name: str, quick: bool = False) -> list[dict]:
    """The cases of a named sweep (``quick``: a small variant for tests and smoke runs).

    stability: (dt, k) in the still tank and (dt, resolution) in the dam break, fixed
        steps and the adaptive one.
    stiffness: k at the thesis's fixed dt = 0.005 s, in the still tank and the thesis
        cube: how much stiffness buys how little compression before the run fails.
    accuracy: the validation scenes and the thesis cube over resolution, h/dx,
        precision, dt policy, EOS, wall model and driver.
    """
    par = "numba-parallel"
    if name == "stability":
        # (dt, k): still water in the hydrostatic tank (h = 1 m, h/dx = 2), 1.5 s
        dts = [0.0025, 0.005, 0.01, 0.02, 0.04] if not quick else [0.005, 0.02]
        ks = [1e3, 1e4, 1e5] if not quick else [1e4]
        out = list(_grid("stability", "hydrostatic", par, 1.5 if not quick else 0.5,
                         n=[1000], dt=dts, k=ks, spacing_factor=[0.5]))
        if not quick:
            # the adaptive step beside them (capped by the thesis's 0.005 s)
            out += list(_grid("stability", "hydrostatic", par, 1.5, n=[1000], k=ks,
                              spacing_factor=[0.5], dt_mode=["adaptive"]))
            # (dt, resolution): the dam break at fixed dt, h = a / (resolution * 0.5),
            # and with its default adaptive step
            out += list(_grid("stability", "dam-break", par, 0.05,
                              resolution=[8, 12, 16],
                              dt=[1.25e-5, 2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3],
                              dt_mode=["fixed"]))
            out += list(_grid("stability", "dam-break", par, 0.05, resolution=[8, 12, 16]))
        return out
    if name == "stiffness":
        ks = [1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6] if not quick else [1e3, 1e6]
        t_end = 3.0 if not quick else 0.5
        return (list(_grid("stiffness", "hydrostatic", par, t_end, n=[1000], k=ks,
                           spacing_factor=[0.5]))
                + list(_grid("stiffness", "thesis-cube", par, t_end, n=[1000], k=ks)))
    if name == "accuracy":
        if quick:
            return [_case("accuracy", "dam-break", par, 0.17, resolution=6),
                    _case("accuracy", "hydrostatic", par, 1.5, n=1000, spacing_factor=0.5),
                    _case("accuracy", "thesis-cube", par, 0.5, n=1000)]
        db = [_case("accuracy", "dam-break", par, 0.17, resolution=r) for r in (8, 12, 16, 24)]
        db += [_case("accuracy", "dam-break", par, 0.17, resolution=r, **v)
               for r in (8, 16)
               for v in (dict(precision="f64"), dict(boundary="collide"))]
        db += [_case("accuracy", "dam-break", par, 0.17, resolution=r, spacing_factor=1 / 1.3)
               for r in (8, 12, 16, 24)]
        db += [_case("accuracy", "dam-break", "taichi", 0.17, resolution=r) for r in (8, 16)]
        # hydrostatic: h/dx (the pressure gradient converges with it, not with N), then
        # N, dt policy, EOS, walls and driver at h/dx = 2
        hs = [_case("accuracy", "hydrostatic", par, 3.0, n=8000, spacing_factor=sf)
              for sf in (0.95, 0.6, 0.5, 0.4, 1 / 3)]
        hs += [_case("accuracy", "hydrostatic", par, 3.0, n=n, spacing_factor=0.5, **v)
               for n in (1000, 27000) for v in (dict(), dict(eos="clamped"))]
        hs += [_case("accuracy", "hydrostatic", par, 3.0, n=8000, spacing_factor=0.5, **v)
               for v in (dict(dt_mode="adaptive"), dict(eos="clamped"), dict(boundary="collide"),
                         dict(precision="f64"))]
        hs += [_case("accuracy", "hydrostatic", "taichi", 3.0, n=8000, spacing_factor=0.5)]
        # the thesis cube (no analytic answer: the density deviation of the settled pool)
        tc = [_case("accuracy", "thesis-cube", par, 3.0, n=1000, **v)
              for v in (dict(), dict(precision="f64"), dict(spacing_factor=0.5),
                        dict(spacing_factor=0.5, boundary="mirror"),
                        dict(spacing_factor=0.5, boundary="mirror", dt_mode="adaptive"))]
        tc += [_case("accuracy", "thesis-cube", d, 3.0, n=1000) for d in ("numba-serial", "taichi")]
        return db + hs + tc
    raise ValueError(f"unknown sweep {name!r}; choose from {', '.join(SWEEPS)}")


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
    p.add_argument("name", choices=SWEEPS)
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
