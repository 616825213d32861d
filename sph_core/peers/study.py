"""The peers on the validation scenes, judged by the sweeps' metrics.

``python -m sph_core.peers.study --out results/peers`` runs every case of
:func:`cases` (each peer on the still tank and the dam break, the sizes and simulated
times of the accuracy sweep) and writes one JSON record per case in the layout of a
sweep record (``sph_core.study.sweep``), with ``case.sweep = "peers"`` and the peer's name as
``case.driver``: the report puts them on the same speed-vs-accuracy charts.  A rerun
skips finished cases.  Without the peer installed it says why and writes nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback

import numpy as np

from sph_core import safeio
from sph_core.machine import hardware
from sph_core.peers import PEERS, PeerUnavailable, availability, run_peer
from sph_core.peers.splishsplash import judged
from sph_core.sim.diagnostics import Monitor
from sph_core.sim.drivers.base import State
from sph_core.sim.scenes import make_scene
from sph_core.study import judges, sweep

# scene -> (size parameter, sizes, simulated seconds, frames per simulated second)
SIZES = {"hydrostatic": ("n", (1000, 8000), 3.0, 10.0), "dam-break": ("resolution", (8, 16, 24), 0.17, 400.0)}
SIZES_QUICK = {"hydrostatic": ("n", (1000,), 0.5, 10.0), "dam-break": ("resolution", (8,), 0.05, 400.0)}


def cases(quick: bool = False) -> list[dict]:
    """Every peer on every size of each validation scene (scene defaults otherwise)."""
    out = []
    for peer in PEERS:
        for scene, (param, values, t_end, fps) in (SIZES_QUICK if quick else SIZES).items():
            out += [
                {
                    "sweep": "peers",
                    "scene": scene,
                    "driver": peer,
                    "t_end": t_end,
                    "export_fps": fps,
                    "params": {param: v},
                }
                for v in values
            ]
    return out


def compute_case(case: dict, threads: int | None = None) -> dict:
    """Run one peer case; the record of ``sweep.compute_case``'s layout plus ``peer``."""
    rec = {
        "case": case,
        "id": sweep.case_id(case),
        "code_version": sweep.code_version(),
        "status": "crashed",
        "worker": sweep.worker_info(),
    }
    try:
        params = dict(case["params"])
        scene = make_scene(case["scene"], params.pop("n", None), **params)
        rec["scene"] = scene.to_dict()
        run = run_peer(case["driver"], scene, t_end=case["t_end"], export_fps=case["export_fps"], threads=threads)
        rec["peer"] = run.record()
        rec["driver_info"] = {
            "driver": case["driver"],
            "backend": f"SPlisHSPlasH {run.version}",
            "arch": "cpu (OpenMP)",
            "threads": run.threads,
            "precision": "their build's",
        }
        x0, v0 = scene.initial_state()
        judge = judges.judge(scene)
        monitor = Monitor(
            judged(scene, run.final)[0],
            still=judge.still,
            settle_s=1.0,
            initial=State(x0, v0, None, None),
        )
        series, frames, reason = [], [], None
        if judge.series:
            series.append(judge.series(x0, 0.0, scene))
        no_pressure = not np.isfinite(run.final.p).any()  # DFSPH: splishsplash.to_state
        for t, state in run.frames:
            reason = monitor.check(judged(scene, state)[1], t)
            if reason:
                rec.update(status="diverged", reason=reason, diverged_at_t=t)
                break
            if judge.series:
                series.append(judge.series(state.x, t, scene))
            if judge.keeps_frame(t, case["t_end"]):
                frames.append(state)
        rec.update(
            steps=run.steps,
            t_sim=run.t_sim,
            wall_s=run.step_total_ms / 1e3,
            cost_ms_per_sim_s=run.step_total_ms / max(run.t_sim, 1e-300),
            dt_mean=run.dt_mean,
            neighbours_mean=run.neighbours_mean(),
        )
        if reason:
            pass
        elif no_pressure and judge.still:  # the still tank's metric is its pressure
            rec.update(
                status="ok",
                error=None,
                metrics={"note": "no pressure to judge: DFSPH's pressure needs a fixed step (splishsplash.to_state)"},
            )
        else:
            err, extra = judge.metric(scene, run.final, series, frames, monitor.potential_energy)
            rec.update(status="ok", error=err, metrics=extra)
    except PeerUnavailable as exc:
        rec.update(status="crashed", error_message=f"unavailable: {exc}")
    except Exception as exc:  # a crashed case is recorded and the study goes on
        rec.update(
            status="crashed", error_message=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(limit=5)
        )
    rec["hardware"] = hardware.record()
    rec["finished_utc"] = sweep._now()
    return rec


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sph_core.peers.study", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="results/peers", help="folder of the records (default results/peers)")
    p.add_argument("--quick", action="store_true", help="small sizes and short runs (smoke test)")
    p.add_argument("--threads", type=int, default=None, help="OpenMP threads (default: every core here)")
    args = p.parse_args(argv)
    todo = cases(args.quick)
    missing = {c["driver"]: availability(c["driver"]) for c in todo}
    gone = {k: why for k, (ok, why) in missing.items() if not ok}
    for k, why in gone.items():
        print(f"peers: {k} skipped: unavailable: {why}")
    todo = [c for c in todo if c["driver"] not in gone]
    os.makedirs(args.out, exist_ok=True)
    for i, case in enumerate(todo, 1):
        path = os.path.join(args.out, f"{sweep.case_id(case)}.json")
        what = f"{case['driver']} {case['scene']} {case['params']}"
        if os.path.exists(path):
            print(f"[{i}/{len(todo)}] {what}: done before, skipped")
            continue
        rec = compute_case(case, args.threads)
        with safeio.atomic_file(path, "w") as f:
            json.dump(rec, f, indent=1, default=_plain)
        err = rec.get("error")
        print(
            f"[{i}/{len(todo)}] {what}: {rec['status']}"
            + (f", error {err:.4g}" if isinstance(err, float) else "")
            + (f", {rec['cost_ms_per_sim_s']:.4g} ms per simulated s" if "cost_ms_per_sim_s" in rec else "")
            + (f" ({rec.get('reason') or rec.get('error_message')})" if rec["status"] != "ok" else ""),
            flush=True,
        )
    return 0


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON: {type(o).__name__}")


if __name__ == "__main__":
    sys.exit(main())
