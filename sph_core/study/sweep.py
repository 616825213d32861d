"""Resumable parameter sweeps for the accuracy and stability study.

Each case (scene, parameters, driver, simulated time) runs as an independent job
and has its own JSON record (``<out>/<case id>.json``) with the full scene,
driver record, hardware, the code version, the worker that ran it (host, process,
Dask address), the measured cost (wall milliseconds per simulated second, stepping
only, compilation excluded), the validation metric, and its status: ``ok``,
``diverged`` (with the reason and step) or ``crashed`` (with the error, or Dask's
reason when the case killed its worker on every try).  A rerun skips cases whose
record exists (the id hashes the case and the code version, so records of other
code are not reused); a crash or a divergence never stops the sweep; an unreadable
record is moved aside (``.bad``) and its case runs again.

``python -m sph_core.study.sweep NAME [NAME ...] [--quick] --out DIR`` runs the cases on a
local Dask cluster sized to the machine; ``--scheduler tcp://HOST:PORT`` (or
``--scheduler-file``) on an existing Dask cluster; ``--serial`` in this process.
Where the cases run and who writes the records: ``sph_core.study.engine``.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import functools
import hashlib
import json
import math
import os
import platform
import signal
import sys
import tempfile
import time
import traceback
import types

import numpy as np

from sph_core import safeio
from sph_core.machine import hardware, loadcheck
from sph_core.sim import diagnostics, physics
from sph_core.sim.diagnostics import Monitor
from sph_core.sim.drivers import State, make_driver
from sph_core.sim.scenes import SCENES, THESIS_CUBE_DEFAULTS, make_scene
from sph_core.study import engine, judges, validation


@functools.cache
def code_version() -> str:
    """Fingerprint of the code a case's result depends on (physics, model registry, grid,
    Scene, wall particles, drivers, metrics and judges, SPHERIC Test 2's probes, detectors,
    this module): part of every case id, so a record
    made by other code is never taken for a finished case.  It hashes what the code
    computes (bytecode and constants, :mod:`sph_core.study.fingerprint`), so a comment or
    docstring edit keeps the records.  The named scenes' factories are left out: the
    case id holds the complete scene they build (:func:`resolved_scene`)."""
    import importlib
    import pkgutil

    from sph_core.sim import drivers, grid, model, spheric, walls
    from sph_core.sim import scene as scene_mod
    from sph_core.study import fingerprint

    # of this module, the functions that compute a record (not the case lists, the engine
    # or the command line, whose edits change no result)
    computing = types.ModuleType(__name__)
    for f in _COMPUTING:
        setattr(computing, f.__name__, f)
    mods = [physics, grid, scene_mod, walls, spheric, validation, judges, diagnostics, computing]
    for pkg in (model, drivers):
        mods.append(pkg)
        mods += [importlib.import_module(f"{pkg.__name__}.{m.name}") for m in pkgutil.iter_modules(pkg.__path__)]
    return fingerprint.modules_fingerprint(mods)


def resolved_scene(case: dict) -> str:
    """The complete scene a case runs (JSON), defaults resolved; "" where it cannot be
    built (the case then records the error)."""
    try:
        params = dict(case["params"])
        return make_scene(case["scene"], params.pop("n", None), **params).to_json()
    except (ValueError, TypeError, KeyError):
        return ""


def case_id(case: dict) -> str:
    """The case, the complete scene it resolves to (so a changed scene default changes
    exactly the cases that use it) and the code version."""
    text = json.dumps(case, sort_keys=True) + resolved_scene(case) + code_version()
    return f"{case['sweep']}-{hashlib.sha1(text.encode()).hexdigest()[:12]}"


def predicted_bounds(scene) -> dict:
    """The CFL, viscous and force bounds of a case (physics.time_step_bounds, h' = h/2),
    with a_max = g and the speed scale of the scene's judge (:mod:`sph_core.study.judges`)."""
    g = float(np.linalg.norm(scene.gravity))
    v_max = judges.judge(scene).speed(scene)
    return physics.time_step_bounds(scene.h, scene.k, physics.physical_viscosity(scene), scene.rho0, v_max, g)


def worker_info() -> dict:
    """Who runs a case: host, process, and the Dask worker's address (None in-process)."""
    address = None
    if "distributed" in sys.modules:  # only a Dask worker has imported it
        try:
            address = sys.modules["distributed"].get_worker().address
        except (AttributeError, ValueError):  # not inside a Dask task
            pass
    return {"host": platform.node(), "address": address, "pid": os.getpid()}


def advance(driver, steps: int, sampler=None) -> float:
    """``steps`` steps of ``driver``; with a ``sampler`` (a judge's probes) in runs that end
    where a sample falls due (as estimated from the last dt), each followed by the sample
    when due.  Returns the seconds spent stepping (the sampling left out)."""
    wall, done = 0.0, 0
    while done < steps:
        k = steps - done
        if sampler is not None:
            ahead = (sampler.next_t - driver.time) / max(driver.last_dt, 1e-300)
            k = max(1, min(k, int(ahead)))
        t0 = time.perf_counter()
        driver.step(k)
        driver.sync()
        wall += time.perf_counter() - t0
        done += k
        if sampler is not None and sampler.due(driver.time):
            sampler.sample(driver.time, *driver.states())
    return wall


def compute_case(case: dict, check_every: int = 25) -> dict:
    """Run one case and return its record (nothing is written: see ``run_case``); its
    ``load`` (:class:`sph_core.machine.loadcheck.Monitor`) says how busy the machine was
    around and during the run, so a cost taken beside other work is known as such."""
    rec = {
        "case": case,
        "id": case_id(case),
        "code_version": code_version(),
        "status": "crashed",
        "worker": worker_info(),
    }
    try:
        params = dict(case["params"])
        scene = make_scene(case["scene"], params.pop("n", None), **params)
        rec["scene"] = scene.to_dict()
        driver = make_driver(case["driver"], scene)
        driver.warm_up()
        rec["driver_info"] = driver.info()
        x0, v0 = scene.initial_state()
        judge = judges.judge(scene)
        monitor = Monitor(
            scene,
            still=judge.still,
            settle_s=max(2.0 * scene.gravity_ramp_s, 0.5),
            initial=State(x0, v0, None, None),
        )
        series, frames, wall, reason = [], [], 0.0, None
        t_end = case["t_end"]
        load = loadcheck.Monitor()  # how busy the machine was: the bench's rule on the cost
        load.before()
        load.start()
        if judge.series:  # from the state at rest
            series.append(judge.series(x0, 0.0, scene))
        sampler = judge.sampler(scene) if judge.sampler else None
        if sampler is not None:
            sampler.sample(0.0, *driver.states())
        while driver.time < t_end * (1 - 1e-12):
            wall += advance(driver, check_every, sampler)
            state = driver.state()
            reason = monitor.check(state, driver.time)
            if judge.series:
                series.append(judge.series(state.x, driver.time, scene))
            if judge.keeps_frame(driver.time, t_end):
                frames.append(state)
            if reason:
                break
        load.stop()
        load.after()
        rec.update(
            steps=driver.steps_done,
            t_sim=driver.time,
            wall_s=wall,
            load=load.record(),
            cost_ms_per_sim_s=1e3 * wall / max(driver.time, 1e-300),
            dt_mean=driver.time / max(driver.steps_done, 1),
        )
        if reason:
            rec.update(status="diverged", reason=reason, diverged_at_step=driver.steps_done)
        else:
            if sampler is not None:
                series = sampler.series()
            err, extra = judge.metric(scene, state, series, frames, monitor.potential_energy)
            rec.update(status="ok", error=err, metrics=extra)
        rec["predicted_dt_bounds"] = predicted_bounds(scene)
    except Exception as exc:  # a crashed case is recorded and the sweep goes on
        rec.update(
            status="crashed", error_message=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(limit=5)
        )
    rec["hardware"] = hardware.record()
    rec["finished_utc"] = _now()
    return rec


# the functions that compute a record, as defined here (a test may wrap compute_case)
_COMPUTING = (compute_case, advance, predicted_bounds)


def failure_record(case: dict, message: str) -> dict:
    """The record of a case that left no record of its own (its worker died every time)."""
    return {
        "case": case,
        "id": case_id(case),
        "code_version": code_version(),
        "status": "crashed",
        "error_message": message,
        "traceback": None,
        "worker": None,
        "finished_utc": _now(),
    }


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def run_case(case: dict, out_dir: str, check_every: int = 25) -> dict:
    """Run one case in this process unless its record exists; returns its record."""
    store = engine.RecordStore(out_dir)
    rec = store.load(case_id(case))
    if rec is None:
        rec = compute_case(case, check_every)
        if not store.write(rec):  # written meanwhile by another run: that one counts
            rec = store.load(rec["id"]) or rec
    return rec


def _grid(sweep, scene, driver, t_end, **axes):
    """Every combination of the axes (name -> list of values) as cases."""
    import itertools

    names = list(axes)
    for values in itertools.product(*axes.values()):
        yield {"sweep": sweep, "scene": scene, "driver": driver, "t_end": t_end, "params": dict(zip(names, values))}


def _case(sweep, scene, driver, t_end, **params):
    return {"sweep": sweep, "scene": scene, "driver": driver, "t_end": t_end, "params": params}


SWEEPS = ("stability", "stiffness", "accuracy", "ladder", "large")
STUDY = SWEEPS[:4]  # the sweeps of `make sweep`, which the report is about

# The large study (``make sweep-large``): the cheapest model candidates at sizes a cluster
# makes affordable.  One entry per candidate (scene, driver, model options); a new rung of
# the model ladder is one more line here, and runs at every size of its scene.
LARGE_CANDIDATES = [
    ("dam-break", "numba-parallel", {}),  # h/dx = 2, mirror walls: the scene's default
    ("dam-break", "numba-parallel", {"spacing_factor": 1 / 1.3}),  # h/dx = 1.3
    ("hydrostatic", "numba-parallel", {"spacing_factor": 0.5}),  # h/dx = 2, linear EOS
    ("hydrostatic", "numba-parallel", {"spacing_factor": 0.5, "eos": "clamped"}),
    # the tank's default model (continuity + Fourtakas, Wendland C2 at h/dx = 3)
    ("hydrostatic", "numba-parallel", {"model": "default"}),
    # SPHERIC Test 2 in its default model (DBC walls and box) at the test's own resolutions
    ("spheric-test2", "numba-parallel", {}),
]
# scene -> (size parameter, sizes, simulated seconds); quick: the smoke-test variant
LARGE_SIZES = {
    "dam-break": ("resolution", (16, 24, 32, 40), 0.17),
    "hydrostatic": ("n", (8000, 27000, 64000), 3.0),
    "spheric-test2": ("dx", (0.02, 0.015, 0.01), 2.5),
}
LARGE_SIZES_QUICK = {
    "dam-break": ("resolution", (6,), 0.05),
    "hydrostatic": ("n", (1000,), 0.5),
    "spheric-test2": ("dx", (0.08,), 0.05),
}


# SPHERIC Test 2's impact window, 0 to 0.65 s (the front's run to the box, P1's rise, peak
# and impulse), in the scene's default at the finest dx: whether they converge toward the
# experiment (the series 0.04, 0.03, 0.02 of the ladder); quick: the smoke-test variant
IMPACT_WINDOW = {"label": "impact window, default", "t_end": 0.65, "dx": (0.01,)}
IMPACT_WINDOW_QUICK = {**IMPACT_WINDOW, "t_end": 0.02, "dx": (0.08,)}


def large_cases(quick: bool = False) -> list[dict]:
    """Every candidate of ``LARGE_CANDIDATES`` at every size of its scene, and Test 2's
    :data:`IMPACT_WINDOW`."""
    sizes = LARGE_SIZES_QUICK if quick else LARGE_SIZES
    out = []
    for scene, driver, options in LARGE_CANDIDATES:
        param, values, t_end = sizes[scene]
        out += _pin_tank([_case("large", scene, driver, t_end, **{param: v}, **options) for v in values])
    w = IMPACT_WINDOW_QUICK if quick else IMPACT_WINDOW
    window = [_case("large", "spheric-test2", "numba-parallel", w["t_end"], dx=dx) for dx in w["dx"]]
    return out + [{**c, "label": w["label"]} for c in window]


# the stiffness the foot-model tank cases keep at every depth (the thesis's k and dt)
FOOT_STIFFNESS = {"k": THESIS_CUBE_DEFAULTS["k"], "dt": THESIS_CUBE_DEFAULTS["dt"]}


def _pin_tank(todo: list[dict]) -> list[dict]:
    """The still-tank cases of the stability, stiffness, accuracy and large sweeps study the
    ladder's foot (summation density, Müller kernel, mirror walls, gravity ramp, fixed dt:
    ``ladder.HYDRO_FOOT``), whatever the scene's default model is; their own parameters
    (h/dx, k, dt, EOS, walls, ...) on top, and the thesis's k and dt at every depth (the
    scene's default stiffness follows its depth beyond ``scenes.HYDROSTATIC_LAYERS``
    layers; these cases keep the stiffness they studied it with).  A case with
    ``model="default"`` runs the scene's own default model instead (the key is dropped,
    nothing is pinned)."""
    from sph_core.study.ladder import HYDRO_FOOT

    out = []
    for c in todo:
        params = dict(c["params"])
        if params.pop("model", None) == "default":
            out.append({**c, "params": params})
        elif c["scene"] == "hydrostatic":
            params = {**HYDRO_FOOT, **params}
            p = dict(params)
            if "k" not in p and make_scene("hydrostatic", p.pop("n", None), **p).k != FOOT_STIFFNESS["k"]:
                params = {**FOOT_STIFFNESS, **params}  # a dt of the case's own stays
            out.append({**c, "params": params})
        else:
            out.append(c)
    return out


def cases(name: str, quick: bool = False) -> list[dict]:
    """The cases of a named sweep (``quick``: a small variant for tests and smoke runs).

    stability: (dt, k) in the still tank and (dt, resolution) in the dam break, fixed
        steps and the adaptive one.
    stiffness: k at the thesis's fixed dt = 0.005 s, in the still tank and the thesis
        cube: how much stiffness buys how little compression before the run fails.
    accuracy: the validation scenes and the thesis cube over resolution, h/dx,
        precision, dt policy, EOS, wall model and driver.
    ladder: the model ladder on the validation scenes (``ladder.ladder_cases``).
    large: the cheapest model candidates (``LARGE_CANDIDATES``) at the dam break's
        finest resolutions and the largest still tanks.
    The still-tank cases other than the ladder's study the ladder's foot (:func:`_pin_tank`).
    """
    if name == "large":
        return large_cases(quick)
    if name == "ladder":
        from sph_core.study.ladder import ladder_cases

        return ladder_cases(quick)
    return _pin_tank(_study_cases(name, quick))


def select(todo: list[dict], scenes=(), labels=(), dxs=()) -> list[dict]:
    """The cases of ``todo`` of one of ``scenes``, whose label is one of ``labels`` and whose
    ``dx`` is one of ``dxs`` (each: all where empty): part of a sweep, with the same case
    ids (a later full run of the sweep keeps their records)."""
    return [
        c
        for c in todo
        if (not scenes or c["scene"] in scenes)
        and (not labels or c.get("label") in labels)
        and (not dxs or any(math.isclose(c["params"].get("dx", math.nan), d, rel_tol=1e-9) for d in dxs))
    ]


def _study_cases(name: str, quick: bool) -> list[dict]:
    par = "numba-parallel"
    if name == "stability":
        # (dt, k): still water in the hydrostatic tank (h = 1 m, h/dx = 2), 1.5 s
        dts = [0.0025, 0.005, 0.01, 0.02, 0.04] if not quick else [0.005, 0.02]
        ks = [1e3, 1e4, 1e5] if not quick else [1e4]
        out = list(
            _grid(
                "stability", "hydrostatic", par, 1.5 if not quick else 0.5, n=[1000], dt=dts, k=ks, spacing_factor=[0.5]
            )
        )
        if not quick:
            # the adaptive step beside them (capped by the thesis's 0.005 s)
            out += list(
                _grid("stability", "hydrostatic", par, 1.5, n=[1000], k=ks, spacing_factor=[0.5], dt_mode=["adaptive"])
            )
            # (dt, resolution): the dam break at fixed dt, h = a / (resolution * 0.5),
            # and with its default adaptive step
            out += list(
                _grid(
                    "stability",
                    "dam-break",
                    par,
                    0.05,
                    resolution=[8, 12, 16],
                    dt=[1.25e-5, 2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3],
                    dt_mode=["fixed"],
                )
            )
            out += list(_grid("stability", "dam-break", par, 0.05, resolution=[8, 12, 16]))
        return out
    if name == "stiffness":
        ks = [1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6] if not quick else [1e3, 1e6]
        t_end = 3.0 if not quick else 0.5
        return list(_grid("stiffness", "hydrostatic", par, t_end, n=[1000], k=ks, spacing_factor=[0.5])) + list(
            _grid("stiffness", "thesis-cube", par, t_end, n=[1000], k=ks)
        )
    if name == "accuracy":
        if quick:
            return [
                _case("accuracy", "dam-break", par, 0.17, resolution=6),
                _case("accuracy", "hydrostatic", par, 1.5, n=1000, spacing_factor=0.5),
                _case("accuracy", "thesis-cube", par, 0.5, n=1000),
            ]
        db = [_case("accuracy", "dam-break", par, 0.17, resolution=r) for r in (8, 12, 16, 24)]
        db += [
            _case("accuracy", "dam-break", par, 0.17, resolution=r, **v)
            for r in (8, 16)
            for v in (dict(precision="f64"), dict(boundary="collide"))
        ]
        db += [_case("accuracy", "dam-break", par, 0.17, resolution=r, spacing_factor=1 / 1.3) for r in (8, 12, 16, 24)]
        db += [_case("accuracy", "dam-break", "taichi", 0.17, resolution=r) for r in (8, 16)]
        # hydrostatic: h/dx (the pressure gradient converges with it, not with N), then
        # N, dt policy, EOS, walls and driver at h/dx = 2
        hs = [
            _case("accuracy", "hydrostatic", par, 3.0, n=8000, spacing_factor=sf) for sf in (0.95, 0.6, 0.5, 0.4, 1 / 3)
        ]
        hs += [
            _case("accuracy", "hydrostatic", par, 3.0, n=n, spacing_factor=0.5, **v)
            for n in (1000, 27000)
            for v in (dict(), dict(eos="clamped"))
        ]
        hs += [
            _case("accuracy", "hydrostatic", par, 3.0, n=8000, spacing_factor=0.5, **v)
            for v in (dict(dt_mode="adaptive"), dict(eos="clamped"), dict(boundary="collide"), dict(precision="f64"))
        ]
        hs += [_case("accuracy", "hydrostatic", "taichi", 3.0, n=8000, spacing_factor=0.5)]
        # the tank's default model over N
        hs += [_case("accuracy", "hydrostatic", par, 3.0, n=n, model="default") for n in (1000, 8000, 27000)]
        # ... with particle walls instead of its mirror walls: DBC's and Adami's
        hs += [
            _case("accuracy", "hydrostatic", par, 3.0, n=n, model="default", boundary=b)
            for n in (1000, 8000)
            for b in ("dbc", "adami")
        ]
        # the thesis cube (no analytic answer: the density deviation of the settled pool)
        tc = [
            _case("accuracy", "thesis-cube", par, 3.0, n=1000, **v)
            for v in (
                dict(),
                dict(precision="f64"),
                dict(spacing_factor=0.5),
                dict(spacing_factor=0.5, boundary="mirror"),
                dict(spacing_factor=0.5, boundary="mirror", dt_mode="adaptive"),
            )
        ]
        tc += [_case("accuracy", "thesis-cube", d, 3.0, n=1000) for d in ("numba-serial", "taichi")]
        # SPHERIC Test 2 in its default model at the ladder's spacing (the ladder's rungs
        # at the same dx name every concept; this case is the scene's own default)
        t2 = [_case("accuracy", "spheric-test2", par, 2.5, dx=0.04)]
        return db + hs + tc + t2
    raise ValueError(f"unknown sweep {name!r}; choose from {', '.join(SWEEPS)}")


def run_cases(
    todo: list[dict], out_dir: str, engine_=None, progress: bool | None = True, fn=None, desc: str = "sweep"
) -> list[dict]:
    """Run the cases of ``todo`` that have no record in ``out_dir`` on ``engine_``
    (default: ``engine.Serial()``), one task per case, and return every case's record in
    the order of ``todo``.  ``fn`` computes a record (default ``compute_case``).

    The client writes each record as its task finishes; a case that killed its worker on
    every try (``KilledWorker``, see ``engine.DaskEngine``) is recorded as a crashed case
    with Dask's reason.  Raises ``engine.OutputError`` before any work if ``out_dir``
    cannot be written; ``engine.EngineError``, with nothing recorded for the case, if a
    task fails otherwise (the cluster's fault, e.g. a worker that cannot import the
    code) or a worker runs other code.
    """
    from tqdm import tqdm

    if fn is None:  # through the importable module, not __main__ (python -m): workers import it
        from sph_core.study import sweep as module

        fn = module.compute_case
    engine_ = engine_ or engine.Serial()
    store = engine.RecordStore(out_dir)
    ids = [case_id(c) for c in todo]
    records = {}
    for cid in dict.fromkeys(ids):
        rec = store.load(cid)
        if rec is not None:
            records[cid] = rec
    pending = [(cid, c) for cid, c in dict(zip(ids, todo)).items() if cid not in records]
    counts = dict.fromkeys(engine.STATUSES, 0)
    for rec in records.values():
        counts[rec["status"]] += 1
    running = [0]
    # progress: True shows the bar, False hides it, None shows it on a terminal only
    bar = tqdm(
        total=len(records) + len(pending),
        initial=len(records),
        desc=desc,
        unit="case",
        file=sys.stderr,
        disable=None if progress is None else not progress,
    )

    def show(n_running):  # the engine reports how many cases run now
        running[0] = n_running
        bar.set_postfix_str(
            f"running {n_running}, failed {counts['crashed']}, diverged {counts['diverged']}, ok {counts['ok']}",
            refresh=True,
        )

    results = engine_.run(fn, pending, show)
    try:
        for cid, result in results:
            if isinstance(result, BaseException):
                if not engine.is_worker_death(result):  # the cluster's fault, not the case's
                    raise engine.EngineError(
                        f"case {cid} failed on the cluster: {type(result).__name__}: {result}".strip()
                    )
                rec = failure_record(dict(zip(ids, todo))[cid], f"{type(result).__name__}: {result}")
            else:
                rec = result
                if rec.get("code_version") != code_version():
                    where = (rec.get("worker") or {}).get("address") or "in-process"
                    raise engine.EngineError(
                        f"worker {where} runs sphbench code {rec.get('code_version')}, this "
                        f"client {code_version()}: install the same code on every worker"
                    )
            if not store.write(rec):  # written meanwhile by another run: that one counts
                rec = store.load(cid) or rec
            records[cid] = rec
            counts[rec["status"]] += 1
            bar.update(1)
            show(running[0])
    finally:
        results.close()
        bar.close()
    return [records[cid] for cid in ids]


def run_sweep(name: str, out_dir: str, quick: bool = False, progress: bool | None = True, engine_=None) -> list[dict]:
    """The cases of the sweep ``name`` (see ``cases``) through ``run_cases``."""
    return run_cases(cases(name, quick), out_dir, engine_, progress, desc=f"sweep {name}")


def _engine(args):
    if args.serial:
        return engine.Serial()
    if args.scheduler or args.scheduler_file:
        return engine.DaskEngine.connect(args.scheduler, args.scheduler_file, args.retries, args.connect_timeout)
    return engine.DaskEngine.local(args.workers, args.threads, args.retries)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not the usage and the message
        print(f"{self.prog}: error: {' '.join(message.split())}", file=sys.stderr)
        sys.exit(2)


def _check_inputs(p, args) -> None:
    """Every input checked before anything waits: counts, the options that apply to the
    chosen engine only, and the scheduler file (``engine.scheduler_address``)."""
    for opt in ("workers", "threads"):
        if getattr(args, opt) is not None and getattr(args, opt) < 1:
            p.error(f"--{opt} must be >= 1")
        if getattr(args, opt) is not None and (args.serial or args.scheduler or args.scheduler_file):
            where = "--serial" if args.serial else "an existing scheduler (its workers have their own)"
            p.error(f"--{opt} sizes a local cluster; it does nothing with {where}")
    if args.retries < 0:
        p.error("--retries must be >= 0")
    if not (math.isfinite(args.connect_timeout) and 0 < args.connect_timeout <= 3600):
        p.error(f"--connect-timeout must be in (0, 3600] seconds, got {args.connect_timeout:g}")
    if not (args.scheduler or args.scheduler_file) and args.connect_timeout != engine.CONNECT_TIMEOUT_S:
        p.error("--connect-timeout applies to --scheduler and --scheduler-file only")
    if args.scheduler:
        engine.check_address(args.scheduler)
    if args.scheduler_file:
        engine.scheduler_address(args.scheduler_file)
    if not args.serial and not (args.scheduler or args.scheduler_file):
        engine.check_local_size(args.workers, args.threads)


def main(argv=None) -> int:
    p = _Parser(prog="sph_core.study.sweep", description=__doc__.splitlines()[0])
    p.add_argument("name", nargs="+", choices=SWEEPS, help="one or more sweeps, run together")
    p.add_argument("--quick", action="store_true", help="the small variant (tests, smoke runs)")
    p.add_argument("--out", default="results/sweeps", help="the folder of the records")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="run every case in this process, one after another")
    where.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler (default: a local cluster)"
    )
    where.add_argument(
        "--scheduler-file", metavar="FILE", help="an existing Dask scheduler's file (dask scheduler --scheduler-file)"
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=engine.CONNECT_TIMEOUT_S,
        metavar="S",
        help=f"seconds an existing scheduler has to answer, at the start and after a lost connection "
        f"(default {engine.CONNECT_TIMEOUT_S:g}); then one line and exit 2",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="local cluster: worker processes, at most the cores (default: 1, or cores / threads)",
    )
    p.add_argument(
        "--threads",
        type=int,
        help="local cluster: Numba threads per worker, at most the cores "
        "(default: cores / workers; every core if neither is given: one case at a time, its cost its own)",
    )
    p.add_argument(
        "--retries", type=int, default=2, help="tries after a case's worker died or its task failed (default 2)"
    )
    p.add_argument(
        "--log",
        metavar="FILE",
        help="Dask's log: the client's, a local cluster's and its workers' (default: a file in the "
        "temporary folder, named by any message about the cluster)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--scene",
        action="append",
        choices=sorted(SCENES),
        metavar="NAME",
        help=f"only the cases of this scene, one of {', '.join(sorted(SCENES))} (repeatable; default: all)",
    )
    p.add_argument(
        "--label",
        action="append",
        metavar="LABEL",
        help="only the cases of this ladder rung, its whole label (repeatable)",
    )
    p.add_argument("--dx", action="append", type=float, metavar="M", help="only the cases at this dx (m; repeatable)")
    args = p.parse_args(argv)
    safeio.printable_streams()
    try:
        _check_inputs(p, args)
    except engine.InputError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    names = list(dict.fromkeys(args.name))
    todo = select(
        [c for name in names for c in cases(name, args.quick)],
        scenes=args.scene or (),
        labels=args.label or (),
        dxs=args.dx or (),
    )
    if not todo:
        print(f"sweep: no case of {' '.join(names)} matches --scene/--label/--dx", file=sys.stderr)
        return 2
    log = args.log or os.path.join(tempfile.gettempdir(), f"sph_core.study.sweep-{os.getpid()}.log")
    if not args.serial:
        engine.log_to(log)  # no Dask traceback on the terminal: the message names this file

    def kept() -> str:
        if not os.path.isdir(args.out):
            return f"{safeio.show(args.out)} is gone, with every record; the same command starts again"
        n = sum(engine.has_record(args.out, case_id(c)) for c in todo)
        return f"{n} of {len(todo)} records in {safeio.show(args.out)} are kept, the same command resumes"

    def logged() -> str:
        return f" (Dask's log: {safeio.show(log)})" if os.path.isfile(log) and os.path.getsize(log) else ""

    t0 = time.perf_counter()
    started = False
    try:
        with safeio.sigterm_raises():
            store = engine.RecordStore(args.out)  # an unwritable --out is found before any work
            done_before = sum(store.has(case_id(c)) for c in todo)  # usable records only
            with _engine(args) as eng:
                started = True
                print(
                    f"sweep {' '.join(names)}: {len(todo)} cases, {done_before} recorded "
                    f"before, on {eng.label} -> {safeio.show(args.out)}",
                    flush=True,
                )
                recs = run_cases(todo, args.out, eng, not args.no_progress and None, desc=f"sweep {' '.join(names)}")
    except engine.OutputError as exc:
        print(f"sweep: {' '.join(str(exc).split())}" + (f"; {kept()}" if started else ""), file=sys.stderr)
        return 2
    except engine.InputError as exc:
        print(f"sweep: {' '.join(str(exc).split())}{logged()}", file=sys.stderr)
        return 2
    except engine.EngineError as exc:
        print(f"sweep: {' '.join(str(exc).split())}; {kept()}{logged()}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"sweep: interrupted; {kept()}{logged()}", file=sys.stderr)
        return 130
    except safeio.Terminated:
        print(f"sweep: terminated; {kept()}{logged()}", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        with contextlib.suppress(OSError):
            if os.path.isfile(log) and not os.path.getsize(log) and not args.log:
                os.unlink(log)  # nothing was logged
    counts = {s: sum(r["status"] == s for r in recs) for s in engine.STATUSES}
    print(
        f"sweep {' '.join(names)}: {len(recs)} cases {counts} in {time.perf_counter() - t0:.0f} s "
        f"-> {safeio.show(args.out)}{logged()}"
    )
    return 0


if __name__ == "__main__":
    # run as the importable module, not as __main__: case ids and code versions are then
    # the same here and on the workers, which import sph_core.study.sweep
    from sph_core.study import sweep as _module

    sys.exit(_module.main())
