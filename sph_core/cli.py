"""Command line: ``python -m sph_core {run,bench,drivers,models,info}`` (also ``sphbench``).

Bad input gets one line on stderr and exit status 2; no traceback, and
nothing partially written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import warnings

import numpy as np

from sph_core import safeio

EXIT_USAGE = 2
EXIT_DIVERGED = 3


class UsageError(Exception):
    """A user error: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise UsageError(message)


def _number(cast, low, strict, what, high=None):
    """An argparse type: ``cast(text)``, finite, above ``low`` (``strict``) or at least
    ``low``, and at most ``high``."""

    def parse(text):
        try:
            value = cast(text)
        except ValueError:
            shown = text if len(text) <= 40 else text[:40] + "..."
            raise argparse.ArgumentTypeError(f"expected {what}, got {shown!r}") from None
        if (cast is float and not math.isfinite(value)) or (value <= low if strict else value < low):
            bound = f"> {low}" if strict else f">= {low}"
            raise argparse.ArgumentTypeError(
                f"must be {'a finite number ' if cast is float else ''}{bound}, got {text}"
            )
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}, got {text}")
        return value

    return parse


_positive_int = _number(int, 1, False, "a positive integer", safeio.INT64_MAX)
_nonneg_int = _number(int, 0, False, "an integer >= 0", safeio.INT64_MAX)
_positive_float = _number(float, 0, True, "a number")
# particle counts the drivers can index (32-bit in Taichi); the memory check follows
_count = _number(int, 1, False, "a positive integer", safeio.INT32_MAX)


def _add_scene_args(p):
    from sph_core.sim.drivers import DRIVERS
    from sph_core.sim.scenes import SCENES

    p.add_argument(
        "--driver", required=True, choices=list(DRIVERS), metavar="NAME", help=f"one of: {', '.join(DRIVERS)}"
    )
    p.add_argument(
        "--scene",
        default="thesis-cube",
        choices=list(SCENES),
        metavar="NAME",
        help=f"one of: {', '.join(SCENES)} (default thesis-cube)",
    )
    p.add_argument(
        "--n",
        type=_count,
        help="particle count (default: the scene's, thesis-cube "
        "5000, hydrostatic 1000; dam-break: follows from --resolution; spheric-test2: from --dx)",
    )
    p.add_argument(
        "--resolution",
        type=_number(int, 2, False, "an integer >= 2", 2**16),
        help="dam-break: particles across the column width (default 20)",
    )
    p.add_argument(
        "--dx",
        type=_positive_float,
        help="spheric-test2: particle spacing in m, in [0.002, 0.1] (default 0.02: ~85,000 fluid particles)",
    )
    p.add_argument("--dt", type=_positive_float, help="time step in s (default: the scene's, 0.005)")
    p.add_argument("--seed", type=_nonneg_int, help="jitter seed (default 0)")
    p.add_argument("--precision", choices=("f32", "f64"), help="float precision (default f32)")
    p.add_argument(
        "--hash", choices=("prime", "linear"), help="cell key: prime (thesis, default) or linear (locality-preserving)"
    )
    p.add_argument(
        "--spacing-factor", type=_positive_float, help="initial spacing / h (thesis 0.95; 0.5 gives ~30 neighbours)"
    )
    p.add_argument("--k", type=_positive_float, help="EOS stiffness k in m^2/s^2 (c = sqrt(k))")
    _add_model_args(p)
    p.add_argument(
        "--dt-mode", choices=("fixed", "adaptive"), help="adaptive: min(dt, CFL, viscous, force bounds) per step"
    )
    p.add_argument(
        "--arch",
        choices=("auto", "cuda", "vulkan", "metal", "cpu"),
        help="Taichi drivers: backend (default auto: best GPU, else Taichi's CPU)",
    )


def _add_model_args(p):
    """One option per concept and parameter of the model registry (sph_core.sim.model)."""
    from sph_core.sim import model

    for name, c in model.CONCEPTS.items():
        p.add_argument(
            c.cli,
            choices=list(c.options),
            metavar="NAME",
            dest=name,
            help=f"{c.help}: {' | '.join(c.options)} (default: the scene's; see `sphbench models`)",
        )
    for name, par in model.PARAMS.items():
        p.add_argument(
            par.cli,
            type=_number(float, par.low, False, "a number"),
            dest=name,
            help=f"{par.help}, in [{par.low:g}, {par.high:g}] (default {par.default:g})",
        )
    p.add_argument(
        "--preset",
        choices=list(model.PRESETS),
        metavar="NAME",
        help=f"a named model ({', '.join(model.PRESETS)}: Müller et al. 2003 as the "
        "thesis ran it); the options above override it",
    )


def _scene_from(args):
    from sph_core.sim import model
    from sph_core.sim.scenes import SIZE_OPTIONS, make_scene

    keys = ("dt", "seed", "precision", "hash", "k", "dt_mode", "spacing_factor", *model.CONCEPTS, *model.PARAMS)
    overrides = dict(model.PRESETS[args.preset]) if getattr(args, "preset", None) else {}
    overrides.update({k: getattr(args, k) for k in keys if getattr(args, k, None) is not None})
    size = SIZE_OPTIONS.get(args.scene)  # the option the scene's particle count follows from
    for option in sorted(set(SIZE_OPTIONS.values())):
        if getattr(args, option, None) is not None and option != size:
            which = ", ".join(s for s, o in SIZE_OPTIONS.items() if o == option)
            raise UsageError(f"--{option} applies to {which} only, not {args.scene}")
    if size is not None:
        if args.n is not None:
            raise UsageError(f"--n: {args.scene} takes --{size} (the count follows from it)")
        if getattr(args, size, None) is not None:
            overrides[size] = getattr(args, size)
        return _build(args, make_scene, args.scene, **overrides)
    return _build(args, make_scene, args.scene, args.n, **overrides)  # no --n: the scene's default


def _build(args, make_scene, *a, **kw):
    """``make_scene(*a, **kw)``; a spacing so far from h that the scene's constants over-
    or underflow (its kernel's h^9, its lattice sums) is one line naming the option."""
    with np.errstate(all="ignore"):  # the lattice sums of an absurd spacing overflow
        try:
            return make_scene(*a, **kw)
        except ArithmeticError as exc:
            what = f"--spacing-factor {args.spacing_factor:g}" if args.spacing_factor is not None else args.scene
            raise UsageError(
                f"{what}: too large for the {args.scene} box, its constants cannot be computed "
                f"({type(exc).__name__}: {exc})"
            ) from None


def _driver_options(args) -> dict:
    from sph_core.sim.drivers import DRIVERS

    if DRIVERS[args.driver].module.endswith("taichi_gpu"):
        return {"arch": args.arch or "auto"}
    if args.arch not in (None, "auto", "cpu"):
        raise UsageError(f"--arch {args.arch} applies to the Taichi drivers only, not {args.driver}")
    return {}


def _check_writable(path: str) -> str:
    try:
        return safeio.check_output_file(path, ".npz")
    except safeio.CheckFailed as exc:
        raise UsageError(str(exc)) from None


def _check_vtk(path: str, out: str) -> str:
    """The --vtk folder, checked before any work (sph_core.vtkio.check_folder), and not
    holding --out (the folder is replaced whole)."""
    from sph_core import vtkio

    try:
        folder = vtkio.check_folder(path)
    except safeio.CheckFailed as exc:
        raise UsageError(str(exc)) from None
    real_out = os.path.realpath(out)
    if real_out == folder or os.path.commonpath([folder, real_out]) == folder:
        raise UsageError(
            f"--out {safeio.show(out)} lies in the --vtk folder {safeio.show(folder)}, which is replaced whole: "
            "give it another place"
        )
    return folder


def _is_taichi(args) -> bool:
    from sph_core.sim.drivers import DRIVERS

    return DRIVERS[args.driver].module.endswith("taichi_gpu")


def _check_fits(args, scene, frames: int = 0, samples: int = 0) -> None:
    """Index widths and a memory estimate, before any driver allocates."""
    what = (
        f"--n {args.n}"
        if args.n is not None
        else f"--resolution {args.resolution}"
        if args.resolution is not None
        else f"--dx {args.dx:g}"
        if getattr(args, "dx", None) is not None
        else f"{args.scene} (n={scene.n})"
    )
    # name the option that dominates the estimate: saved frames or timing samples
    if frames * 8 * np.dtype(scene.dtype).itemsize > safeio.BYTES_PER_PARTICLE:
        what = f"--save-every {args.save_every}"
    if samples * 32 > scene.n * safeio.BYTES_PER_PARTICLE:
        what = f"--steps {args.steps}"
    # the grid: box / h per axis, which the spacing factor scales in every scene (the
    # thesis cube's box grows with the spacing, the dam break's h shrinks with it)
    grid = f"--spacing-factor {args.spacing_factor:g} (with {what})" if args.spacing_factor is not None else what
    try:
        safeio.check_run(scene, taichi=_is_taichi(args), frames=frames, samples=samples, what=what, what_grid=grid)
    except safeio.CheckFailed as exc:
        raise UsageError(str(exc)) from None


def _progress(total, desc, unit="step"):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=None, leave=False)

    def update(done):
        bar.n = min(done, total)
        bar.refresh()
        if done >= total:
            bar.close()

    return update, bar


def cmd_run(args) -> int:
    from sph_core.sim.diagnostics import divergence
    from sph_core.sim.drivers import make_driver

    if (args.steps is None) == (args.t_end is None):
        raise UsageError("give exactly one of --steps and --t-end")
    out = _check_writable(args.out)
    vtk = _check_vtk(args.vtk, out) if args.vtk is not None else None
    scene = _scene_from(args)
    sampler = _sampler(args, scene)  # the scene's probes (spheric-test2), else None
    frames = 0
    if args.save_every:
        steps = args.steps if args.steps is not None else min(args.t_end / scene.dt, 1e30)
        frames = 1 + math.ceil(steps / args.save_every)
    _check_fits(args, scene, frames=frames)
    driver = make_driver(args.driver, scene, **_driver_options(args))
    by_time = args.t_end is not None
    update, bar = (
        _progress(args.t_end, f"{args.driver} n={scene.n}", unit="s")
        if by_time
        else _progress(args.steps, f"{args.driver} n={scene.n}")
    )

    def more():
        return driver.time < args.t_end * (1 - 1e-12) if by_time else driver.steps_done < args.steps

    frames = []
    state, walls = driver.states()

    def keep(state, walls):
        frames.append((driver.time, state, walls))

    if args.save_every:
        keep(state, walls)
    if sampler is not None:
        sampler.sample(driver.time, state, walls)
    reason = None
    # the warnings of the run (numpy's overflow on a state blowing up) are held back: a
    # diverged run names them in its one line, a finished one shows them as before
    with warnings.catch_warnings(record=True) as caught:
        try:
            while more():
                k = args.save_every or 50
                if not by_time:
                    k = min(k, args.steps - driver.steps_done)
                for _ in range(k):
                    if not more():
                        break
                    driver.step(1)
                    if sampler is not None and sampler.due(driver.time):
                        reason = _sample(sampler, driver, scene, divergence)
                        if reason is not None:
                            break
                if reason is not None:
                    break
                driver.sync()
                update(driver.time if by_time else driver.steps_done)
                state, walls = driver.states()
                reason = divergence(state, scene)
                if reason is not None:
                    break
                if args.save_every:
                    keep(state, walls)
        finally:
            bar.close()
    done = driver.steps_done
    if reason is not None:
        print(f"sphbench: diverged at step {done}: {reason}{_warned(caught)}; nothing written", file=sys.stderr)
        return EXIT_DIVERGED
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if args.save_every:  # frames: t = 0, then every K steps, the last at the final state
        arrays = dict(
            t=np.array([t for t, _, _ in frames]),
            **{k: np.stack([getattr(s, k) for _, s, _ in frames]) for k in ("x", "v", "rho", "p")},
        )
    else:
        arrays = dict(x=state.x, v=state.v, rho=state.rho, p=state.p, t=np.array(driver.time))
    if driver.n_wall:  # the fixed wall particles: positions once, density and pressure as saved
        last = [w for _, _, w in frames] if args.save_every else [walls]
        arrays.update(
            wall_x=walls.x,
            wall_rho=np.stack([w.rho for w in last]) if args.save_every else walls.rho,
            wall_p=np.stack([w.p for w in last]) if args.save_every else walls.p,
        )
    verdict = None
    if sampler is not None:  # the probes' time series: one row per sample
        columns = sampler.columns()
        arrays.update(probes=np.array(sampler.rows, dtype=np.float64).reshape(-1, len(columns)))
        arrays.update(probe_columns=np.array(columns))
        verdict = _verdict(scene, sampler, driver.time)
    info = driver.info()
    saved = frames if args.save_every else [(driver.time, state, walls)]
    target, wrote = vtk or out, False  # what is being written, for the message of a failure
    try:
        # the --vtk folder is built first, in a hidden sibling, the old one moved aside (a folder
        # that cannot be moved fails here, nothing written), then the .npz, then the swap
        with _vtk_series(vtk, saved, scene, args):
            target = out
            with safeio.atomic_file(out) as f:
                np.savez(
                    f,
                    **arrays,
                    scene=np.array(scene.to_json()),
                    driver=np.array(json.dumps(info)),
                    steps=np.array(done),
                )
            target, wrote = vtk or out, True
    except OSError as exc:
        if wrote:  # only the folder's final swap failed
            raise UsageError(f"{safeio.describe(exc, target)}; wrote {safeio.show(out)} but not the series") from None
        kept = "; the old file is kept" if os.path.exists(out) else ""
        raise UsageError(f"{safeio.describe(exc, target)}; nothing written{kept}") from None
    if vtk:
        print(f"wrote {safeio.show(vtk)} (run.pvd and {len(saved)} .vtu frame{'s' if len(saved) > 1 else ''})")
    print(
        f"wrote {out} ({scene.n} particles"
        + (f" and {driver.n_wall} wall particles" if driver.n_wall else "")
        + f", {done} steps, t = {driver.time:.4g} s"
        + (f", {len(frames)} frames" if args.save_every else "")
        + (f", on {info['arch']}" + ("" if info.get("is_gpu") else ", not a GPU") if "arch" in info else "")
        + ")"
    )
    if verdict:
        print(verdict)
    return 0


def _sample(sampler, driver, scene, divergence) -> str | None:
    """Sample the probes on the driver's state; where they cannot (a non-finite state,
    which a k-d tree refuses), the state's divergence, which is then the run's end; a
    failure on a state that has not diverged is raised as it is."""
    state, walls = driver.states()
    try:
        sampler.sample(driver.time, state, walls)
    except (ValueError, ArithmeticError):
        with np.errstate(all="ignore"):
            reason = divergence(state, scene)
        if reason is None:
            raise
        return reason
    return None


def _warned(caught) -> str:
    """The warnings held back during a diverged run, for its one line ('' for none)."""
    if not caught:
        return ""
    first = caught[0]
    where = f"{os.path.basename(first.filename)}:{first.lineno}"
    more = f" and {len(caught) - 1} more" if len(caught) > 1 else ""
    return f" (warned before: {first.category.__name__} {' '.join(str(first.message).split())} at {where}{more})"


def _sampler(args, scene):
    """The probes of the scene's judge, sampled every --probe-every s (default 1 ms);
    None for a scene without probes (where --probe-every is refused)."""
    from sph_core.study import judges

    make = judges.judge(scene).sampler
    if make is None:
        if args.probe_every is not None:
            probed = ", ".join(name for name, j in judges.JUDGES.items() if j.sampler is not None)
            raise UsageError(f"--probe-every applies to scenes with probes ({probed}), not {args.scene}")
        return None
    return make(scene, every_s=args.probe_every if args.probe_every is not None else 0.001)


def _verdict(scene, sampler, t_end: float) -> str:
    """One line: how many of the scene's tolerances the probed run (ended at simulated
    time ``t_end``) met, and the worst; arrivals judged at the run's gauge threshold."""
    from sph_core.sim import spheric

    series = sampler.series()
    if len(series["t"]) < 2:
        return f"{scene.name}: too short a run to judge against the experiment"
    threshold = spheric.arrival_threshold(scene)
    ev = spheric.evaluate(series, float(series["t"][-1]), threshold)
    ratios = {k: r for k, r in ev["tolerance_ratios"].items() if r == r}  # NaN: not reached
    worst = max(ratios, key=ratios.get) if ratios else None
    return (
        f"{scene.name} against the experiment: {ev['met_count']} of {ev['tolerance_count']} tolerances met"
        + (f"; worst {worst} at {ratios[worst]:.2f} x its tolerance" if worst else "")
        + (
            f"; {ev['tolerance_count'] - len(ratios)} not reached by t = {t_end:.3g} s"
            if len(ratios) < ev["tolerance_count"]
            else ""
        )
        + f" (arrivals at {100 * threshold:.2g} cm, the gauge's floor or 1 cm)"
    )


def _vtk_series(vtk, frames, scene, args):
    """The context that writes ``frames`` ((t, fluid State, wall State) each) as the --vtk
    series, or nothing without --vtk: the fluid (kind 0), then the wall particles (kind 1)."""
    if vtk is None:
        return contextlib.nullcontext()
    from sph_core import vtkio

    rows = []
    for t, s, w in frames:
        kind = np.concatenate(
            [np.full(len(s.x), vtkio.KIND_FLUID, np.uint8), np.full(len(w.x), vtkio.KIND_WALL, np.uint8)]
        )
        rows.append((t, *(np.concatenate([getattr(s, k), getattr(w, k)]) for k in ("x", "v", "rho", "p")), kind))
    return vtkio.series_folder(vtk, rows, note=f"scene {scene.name}, n {scene.n}, driver {args.driver}")


def _warn_if_loaded(load: dict, what: str) -> None:
    """One line on stderr where the load rule (:func:`loadcheck.load_reasons`) calls the
    machine busy; ``what``: the start of the line."""
    from sph_core.machine import loadcheck

    why = loadcheck.load_reasons(load)
    if why:
        print(f"sphbench: warning: {what} ({'; '.join(why)})", file=sys.stderr)


def cmd_bench(args) -> int:
    from sph_core.bench.protocol import run_protocol, validate_counts
    from sph_core.machine import loadcheck

    try:
        validate_counts(args.steps, args.warmup)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    scene = _scene_from(args)
    if (args.floor or args.skin is not None) and args.driver != "numba-parallel":
        flag = "--floor" if args.floor else "--skin"
        raise UsageError(f"{flag} applies to numba-parallel only, not {args.driver}")
    if args.skin is not None:
        scene = scene.replace(skin=args.skin)
    options = _driver_options(args)
    _check_fits(args, scene, samples=args.steps)
    monitor = loadcheck.Monitor()  # warns, does not refuse: the run goes on
    _warn_if_loaded(
        {"cores": monitor.load["cores"], "before": monitor.before()},
        "the machine is busy before the run, so its timings will be noisy",
    )
    update, bar = _progress(args.steps, f"bench {args.driver} n={scene.n}")
    try:
        result = run_protocol(
            args.driver, scene, steps=args.steps, warmup=args.warmup, progress=update, options=options, monitor=monitor
        )
    finally:
        bar.close()
    d = result.to_dict()
    if args.floor and not d["diverged"]:
        from sph_core.bench.floor import DEFAULT_EVERY, measure_floor

        every = min(DEFAULT_EVERY, args.steps - args.warmup)
        update, bar = _progress(args.steps, f"floor {args.driver} n={scene.n}")
        try:  # the step again, alternating with the floor on its states (its own record)
            floor = measure_floor(scene, steps=args.steps, warmup=args.warmup, every=every, progress=update)
        finally:
            bar.close()
        for key in ("scene", "driver_info"):  # the run's own, above
            floor.pop(key)
        d["floor"] = floor
        if not floor["diverged"]:
            d["floor_ms"] = floor["floor_ms"]
            d["floor_ratio"] = floor["ratio"]  # its mean step: a Verlet list's rebuilds included
        _warn_if_loaded(floor["load"], "the floor's run was taken under load; its record says so (`floor.load`)")
    _warn_if_loaded(d["load"], "this run was taken under load; its record says so (`load`)")
    if args.json:
        if not args.samples:
            d.pop("samples_ms")
        print(json.dumps(d, indent=None if args.compact else 2))
    else:
        info = d["driver_info"]
        print(
            f"driver {d['driver']} ({info.get('arch')}, {info.get('precision')}, "
            f"hash {info.get('hash')}, threads {info.get('threads')})  n={d['n']}  "
            f"steps {d['steps']} (first {d['warmup']} dropped)"
        )
        if d["diverged"]:
            print(f"DIVERGED at step {d['diverged_at_step']}: {d['divergence']}")
        else:
            print(
                f"ms/step  mean {d['mean_ms']:.3f}  min {d['min_ms']:.3f}  max {d['max_ms']:.3f}  "
                f"median {d['median_ms']:.3f}"
            )
            print("stages ms  " + "  ".join(f"{k} {v:.3f}" for k, v in d["stages_ms"].items()))
            if "floor_ratio" in d:
                f, st = d["floor"], d["stages_ms"]
                print(
                    f"floor ms  {f['floor_ms']:.3f} (density {f['density_ms']:.3f}, forces {f['forces_ms']:.3f}; "
                    f"{f['pairs']:.0f} pairs, {f['pairs_per_s']:.3g} pair interactions/s): {f['samples']} samples, "
                    f"one after every {f['every']} kept steps of a second run, whose step mean is {f['step_ms']:.3f}"
                )
                lo, hi = f["ratio_range"]
                # a continuity step's density pair pass is in its integrate stage
                continuity = f.get("density_pass") == "continuity"
                dens = st["density"] + (st["integrate"] if continuity else 0.0)
                print(
                    f"ms per step = {d['floor_ratio']:.2f} times its floor (per block {lo:.2f} to {hi:.2f}; "
                    f"this run's density{' + integrate stages' if continuity else ' stage'} "
                    f"{dens / f['density_ms']:.2f}x, "
                    f"forces stage {st['forces'] / f['forces_ms']:.2f}x the floor's passes)"
                )
            elif "floor" in d:
                print(f"floor: its run DIVERGED at step {d['floor']['diverged_at_step']}: {d['floor']['divergence']}")
        print(f"neighbours per particle (mean) {d['neighbours_mean']:.2f}")
        print(
            f"machine load: before {loadcheck.describe(d['load']['before'])}; timed steps "
            f"{loadcheck.describe(d['load']['during'])} ({loadcheck.status(d['load'])})"
        )
    return EXIT_DIVERGED if d["diverged"] else 0


def cmd_drivers(args) -> int:
    from sph_core.sim.drivers import DRIVERS, availability

    rows = []
    for name, entry in DRIVERS.items():
        taichi = entry.module.endswith("taichi_gpu")
        ok, why = availability(name, **({"arch": args.arch} if taichi else {}))
        if args.arch != "auto" and not taichi:
            why += " (--arch applies to the Taichi drivers only)"
        rows.append({"driver": name, "kind": entry.kind, "available": ok, "reason": why})
    from sph_core import peers  # the codes a user would pick instead (optional extra "peers")

    for name in peers.PEERS:
        ok, why = peers.availability(name)
        rows.append({"driver": name, "kind": "peer", "available": ok, "reason": why if ok else f"unavailable: {why}"})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(f"{r['driver']:18s} {r['kind']:4s} {'yes' if r['available'] else 'no ':4s} {r['reason']}")
    return 0


def cmd_models(args) -> int:
    from sph_core.sim import model
    from sph_core.sim.scenes import scene_models

    rows = model.describe(scene_models())
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for r in rows:
        defaults = "  ".join(f"{s}={d}" for s, d in r["defaults"].items())
        if "concept" in r:
            print(f"{r['cli']} ({r['help']}); thesis={r['thesis']}; defaults: {defaults}")
            for o in r["options"]:
                print(f"    {o['name']:20s} {o['description']}")
        else:
            print(f"{r['cli']} ({r['help']}); range [{r['range'][0]:g}, {r['range'][1]:g}]; defaults: {defaults}")
    return 0


def cmd_info(args) -> int:
    from sph_core.machine import hardware

    print(json.dumps(hardware.record(probe_taichi=True), indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from sph_core.bench.protocol import DEFAULT_STEPS, DEFAULT_WARMUP

    parser = _Parser(prog="sphbench", description="SPH benchmark suite (thesis re-run).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="simulate and save the final state (.npz)")
    _add_scene_args(p)
    p.add_argument("--steps", type=_nonneg_int, help="number of steps")
    p.add_argument(
        "--t-end", type=_positive_float, help="simulated seconds instead of --steps (the scene's dt decides the steps)"
    )
    p.add_argument(
        "--save-every",
        type=_positive_int,
        help="save a time series: every K steps (arrays t, x, v, rho, p with a time axis)",
    )
    p.add_argument("--out", required=True, help="output file (.npz)")
    p.add_argument(
        "--probe-every",
        type=_positive_float,
        metavar="S",
        help="spheric-test2: sample the gauges and probes every S simulated seconds (default 0.001); "
        "saved as the arrays probes (one row per sample) and probe_columns, and judged at the end",
    )
    p.add_argument(
        "--vtk",
        metavar="DIR",
        help="also write the run as a ParaView time series: DIR/run.pvd and one .vtu per saved frame "
        "(those of --save-every, else the final state); an existing DIR must be empty or an earlier --vtk's",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("bench", help="time the thesis protocol for one driver and N")
    _add_scene_args(p)
    p.add_argument("--steps", type=_positive_int, default=DEFAULT_STEPS)
    p.add_argument(
        "--warmup",
        type=_nonneg_int,
        default=DEFAULT_WARMUP,
        help="first steps dropped from the statistics (default 50)",
    )
    p.add_argument(
        "--floor",
        action="store_true",
        help="numba-parallel: then run the steps again, alternating with the floor (a density and a "
        "force pass over a list of the state's pairs, sph_core.bench.floor) after every 10 kept steps, "
        "and report the step as a multiple of it",
    )
    p.add_argument(
        "--skin",
        type=_number(float, 0, False, "a number"),
        help="numba-parallel: Verlet-list skin in m (list of pairs within h + skin, rebuilt when "
        "a particle has moved more than skin/2; default: the scene's, spheric-test2 0.2 h, the others 0: a new "
        "list every step)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--samples", action="store_true", help="with --json: include per-step samples")
    p.add_argument("--compact", action="store_true", help="with --json: one line")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("drivers", help="list drivers and whether they run here")
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--arch",
        choices=("auto", "cuda", "vulkan", "metal", "cpu"),
        default="auto",
        help="for the Taichi drivers: whether they run on this backend, and on what",
    )
    p.set_defaults(func=cmd_drivers)

    p = sub.add_parser("models", help="the model registry: every concept, its options, each scene's default")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_models)

    p = sub.add_parser("info", help="hardware and software record (JSON)")
    p.set_defaults(func=cmd_info)
    return parser


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv=None) -> int:
    from sph_core.sim.drivers import DriverUnavailable

    safeio.printable_streams()
    try:
        with safeio.sigterm_raises():
            args = build_parser().parse_args(argv)
            return args.func(args)
    except UsageError as exc:
        print(f"sphbench: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, OverflowError, DriverUnavailable) as exc:
        print(f"sphbench: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError as exc:
        print(f"sphbench: error: out of memory ({_one_line(exc)}); nothing written", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"sphbench: error: {exc.strerror or _one_line(exc)}{where}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sphbench: interrupted; nothing written", file=sys.stderr)
        return 130
    except safeio.Terminated:
        print("sphbench: terminated; nothing written", file=sys.stderr)
        return 128 + signal.SIGTERM


if __name__ == "__main__":
    sys.exit(main())
