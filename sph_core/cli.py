"""Command line: ``python -m sph_core {run,bench,drivers,info}`` (also ``sphbench``).

Bad input gets one line on stderr and exit status 2; no traceback, and
nothing partially written.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

EXIT_USAGE = 2
EXIT_DIVERGED = 3


class UsageError(Exception):
    """A user error: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise UsageError(message)


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _nonneg_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _add_scene_args(p):
    from .drivers import DRIVERS
    from .scenes import SCENES

    p.add_argument("--driver", required=True, choices=list(DRIVERS), metavar="NAME",
                   help=f"one of: {', '.join(DRIVERS)}")
    p.add_argument("--scene", default="thesis-cube", choices=list(SCENES), metavar="NAME",
                   help=f"one of: {', '.join(SCENES)} (default thesis-cube)")
    p.add_argument("--n", type=_positive_int, default=5000, help="particle count (default 5000)")
    p.add_argument("--dt", type=_positive_float, help="time step in s (default: the scene's, 0.005)")
    p.add_argument("--seed", type=_nonneg_int, help="jitter seed (default 0)")
    p.add_argument("--precision", choices=("f32", "f64"), help="float precision (default f32)")
    p.add_argument("--hash", choices=("prime", "linear"),
                   help="cell key: prime (thesis, default) or linear (locality-preserving)")
    p.add_argument("--arch", choices=("auto", "cuda", "vulkan", "metal", "cpu"),
                   help="Taichi drivers: backend (default auto: best GPU, else Taichi's CPU)")


def _scene_from(args):
    from .scenes import make_scene

    overrides = {k: getattr(args, k) for k in ("dt", "seed", "precision", "hash")
                 if getattr(args, k) is not None}
    return make_scene(args.scene, args.n, **overrides)


def _driver_options(args) -> dict:
    from .drivers import DRIVERS

    if DRIVERS[args.driver].module.endswith("taichi_gpu"):
        return {"arch": args.arch or "auto"}
    if args.arch not in (None, "auto", "cpu"):
        raise UsageError(f"--arch {args.arch} applies to the Taichi drivers only, not {args.driver}")
    return {}


def _check_writable(path: str) -> str:
    path = os.path.abspath(path)
    if not path.endswith(".npz"):
        raise UsageError(f"--out must end in .npz, got {path}")
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise UsageError(f"--out folder does not exist: {folder}")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"--out folder is not writable: {folder}")
    if os.path.isdir(path):
        raise UsageError(f"--out is a directory: {path}")
    return path


def _progress(total, desc):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", file=sys.stderr, disable=None, leave=False)

    def update(done):
        bar.n = done
        bar.refresh()
        if done >= total:
            bar.close()

    return update, bar


def cmd_run(args) -> int:
    from .diagnostics import divergence
    from .drivers import make_driver

    out = _check_writable(args.out)
    scene = _scene_from(args)
    driver = make_driver(args.driver, scene, **_driver_options(args))
    update, bar = _progress(args.steps, f"{args.driver} n={scene.n}")
    reason = None
    done = 0
    chunk = 50
    try:
        while done < args.steps:
            k = min(chunk, args.steps - done)
            driver.step(k)
            driver.sync()
            done += k
            update(done)
            state = driver.state()
            reason = divergence(state, scene)
            if reason is not None:
                break
    finally:
        bar.close()
    if args.steps == 0:
        state = driver.state()
    if reason is not None:
        print(f"sphbench: diverged at step {done}: {reason}; nothing written", file=sys.stderr)
        return EXIT_DIVERGED
    fd, tmp = tempfile.mkstemp(suffix=".npz", dir=os.path.dirname(out))
    os.close(fd)
    try:
        np.savez(tmp, x=state.x, v=state.v, rho=state.rho, p=state.p,
                 scene=np.array(scene.to_json()), driver=np.array(json.dumps(driver.info())),
                 steps=np.array(done))
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    print(f"wrote {out} ({scene.n} particles, {done} steps, t = {done * scene.dt:.4g} s)")
    return 0


def cmd_bench(args) -> int:
    from .protocol import run_protocol, validate_counts

    try:
        validate_counts(args.steps, args.warmup)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    scene = _scene_from(args)
    options = _driver_options(args)
    update, bar = _progress(args.steps, f"bench {args.driver} n={scene.n}")
    try:
        result = run_protocol(args.driver, scene, steps=args.steps, warmup=args.warmup,
                              progress=update, options=options)
    finally:
        bar.close()
    d = result.to_dict()
    if args.json:
        if not args.samples:
            d.pop("samples_ms")
        print(json.dumps(d, indent=None if args.compact else 2))
    else:
        info = d["driver_info"]
        print(f"driver {d['driver']} ({info.get('arch')}, {info.get('precision')}, "
              f"hash {info.get('hash')}, threads {info.get('threads')})  n={d['n']}  "
              f"steps {d['steps']} (first {d['warmup']} dropped)")
        if d["diverged"]:
            print(f"DIVERGED at step {d['diverged_at_step']}: {d['divergence']}")
        else:
            print(f"ms/step  mean {d['mean_ms']:.3f}  min {d['min_ms']:.3f}  max {d['max_ms']:.3f}  "
                  f"median {d['median_ms']:.3f}")
            print("stages ms  " + "  ".join(f"{k} {v:.3f}" for k, v in d["stages_ms"].items()))
        print(f"neighbours per particle (mean) {d['neighbours_mean']:.2f}")
    return EXIT_DIVERGED if d["diverged"] else 0


def cmd_drivers(args) -> int:
    from .drivers import DRIVERS, availability

    rows = []
    for name, entry in DRIVERS.items():
        ok, why = availability(name)
        rows.append({"driver": name, "kind": entry.kind, "available": ok, "reason": why})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(f"{r['driver']:16s} {r['kind']:4s} {'yes' if r['available'] else 'no ':4s} {r['reason']}")
    return 0


def cmd_info(args) -> int:
    from . import hardware

    print(json.dumps(hardware.record(probe_taichi=True), indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .protocol import DEFAULT_STEPS, DEFAULT_WARMUP

    parser = _Parser(prog="sphbench", description="SPH benchmark suite (thesis re-run).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="simulate and save the final state (.npz)")
    _add_scene_args(p)
    p.add_argument("--steps", type=_nonneg_int, required=True, help="number of steps")
    p.add_argument("--out", required=True, help="output file (.npz)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("bench", help="time the thesis protocol for one driver and N")
    _add_scene_args(p)
    p.add_argument("--steps", type=_positive_int, default=DEFAULT_STEPS)
    p.add_argument("--warmup", type=_nonneg_int, default=DEFAULT_WARMUP,
                   help="first steps dropped from the statistics (default 50)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--samples", action="store_true", help="with --json: include per-step samples")
    p.add_argument("--compact", action="store_true", help="with --json: one line")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("drivers", help="list drivers and whether they run here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_drivers)

    p = sub.add_parser("info", help="hardware and software record (JSON)")
    p.set_defaults(func=cmd_info)
    return parser


def main(argv=None) -> int:
    from .drivers import DriverUnavailable

    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except UsageError as exc:
        print(f"sphbench: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, DriverUnavailable) as exc:
        print(f"sphbench: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sphbench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
