"""The peers on the validation scenes, judged by the sweeps' metrics.

``python -m sph_core.peers.study --out results/peers`` runs every case of
:func:`cases` (each peer on the still tank, the dam break and SPHERIC Test 2, the sizes
and simulated times of the accuracy sweep; Test 2's gauges and probes read every exported
millisecond) and writes one JSON record per case in the layout of a
sweep record (``sph_core.study.sweep``), with ``case.sweep = "peers"`` and the peer's name as
``case.driver``: the report puts them on the same speed-vs-accuracy charts.  A rerun
skips finished cases.  Without the peer installed it says why and writes nothing.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import traceback
import types

import numpy as np

from sph_core import safeio
from sph_core.machine import hardware, loadcheck
from sph_core.peers import PEERS, PeerUnavailable, availability, peer, run_peer
from sph_core.peers.splishsplash import judged, peer_scene
from sph_core.sim.diagnostics import Monitor
from sph_core.sim.drivers.base import State
from sph_core.sim.scenes import make_scene
from sph_core.study import judges, sweep

# scene -> (size parameter, sizes, simulated seconds, frames per simulated second);
# SPHERIC Test 2 is probed every millisecond (spheric.Probes), so exported as often
SIZES = {
    "hydrostatic": ("n", (1000, 8000), 3.0, 10.0),
    "dam-break": ("resolution", (8, 16, 24), 0.17, 400.0),
    "spheric-test2": ("dx", (0.04,), 2.5, 1000.0),
}
SIZES_QUICK = {
    "hydrostatic": ("n", (1000,), 0.5, 10.0),
    "dam-break": ("resolution", (8,), 0.05, 400.0),
    "spheric-test2": ("dx", (0.08,), 0.05, 1000.0),
}
# options of the peer's run per scene (sph_core.peers.splishsplash.run): Test 2's pressure
# probes need DFSPH's pressure, which its frames carry only with a fixed step
PEER_OPTIONS = {"spheric-test2": {"fixed_step": True}}


def cases(quick: bool = False) -> list[dict]:
    """Every peer on every size of each validation scene it runs (scene defaults otherwise)."""
    out = []
    for name in PEERS:
        for scene, (param, values, t_end, fps) in (SIZES_QUICK if quick else SIZES).items():
            if not PEERS[name].runs(scene):
                continue
            own = PEERS[name].own_case  # its own case, probed in its run: no frames, no options of ours
            extra = {"peer_options": PEER_OPTIONS[scene]} if scene in PEER_OPTIONS and not own else {}
            extra.update({} if own else {"export_fps": fps})
            out += [
                {"sweep": "peers", "scene": scene, "driver": name, "t_end": t_end, "params": {param: v}, **extra}
                for v in values
            ]
    return out


class _Frames:
    """What the study reads from a peer's frames as they arrive (``splishsplash.run``'s
    ``on_frame``): the divergence checks, the judge's series or its sampler (the peer has no
    wall particles of ours: the samples see the fluid alone), and the frames the metric
    keeps.  After a divergence it reads no more."""

    def __init__(self, scene, judge, t_end: float):
        x0, v0 = scene.initial_state()
        self.scene, self.judge, self.t_end = scene, judge, t_end
        initial = State(x0, v0, None, None)
        self.monitor = Monitor(peer_scene(scene), still=judge.still, settle_s=1.0, initial=initial)
        self.series = [judge.series(x0, 0.0, scene)] if judge.series else []
        self.sampler = judge.sampler(scene) if judge.sampler else None
        self.frames, self.reason, self.t_diverged = [], None, None
        self.no_walls = State(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))

    def __call__(self, t: float, state: State) -> None:
        if self.reason:
            return
        self.reason = self.monitor.check(judged(self.scene, state)[1], t)
        if self.reason:
            self.t_diverged = t
            return
        if self.judge.series:
            self.series.append(self.judge.series(state.x, t, self.scene))
        if self.sampler is not None and self.sampler.due(t):
            self.sampler.sample(t, state, self.no_walls)
        if self.judge.keeps_frame(t, self.t_end):
            self.frames.append(state)

    def metric_series(self):
        return self.sampler.series() if self.sampler is not None else self.series


def adapter_version(driver: str) -> str:
    """Fingerprint of the code that computes a peer's record: its adapter module and its
    worker's (:attr:`Peer.worker`) and this module's computing functions, as
    :func:`sph_core.study.sweep.code_version` fingerprints ours."""
    import importlib

    from sph_core.study import fingerprint

    p = peer(driver)
    computing = types.ModuleType(__name__)
    for f in _COMPUTING:
        setattr(computing, f.__name__, f)
    return fingerprint.modules_fingerprint([p.module, importlib.import_module(p.worker), computing])


def case_id(case: dict) -> str:
    """A peer case's id: :func:`sph_core.study.sweep.case_id` (the case, its scene, our
    code's version) with the peer's :func:`adapter_version`, so a record made by another
    adapter is never taken for a finished case."""
    text = sweep.case_id(case) + adapter_version(case["driver"])
    return f"{case['sweep']}-{hashlib.sha1(text.encode()).hexdigest()[:12]}"


def compute_case(case: dict, threads: int | None = None) -> dict:
    """Run one peer case; the record of ``sweep.compute_case``'s layout plus ``peer`` and
    ``adapter_version``.  A peer that cannot run, or a run that fails, is recorded as
    crashed with the reason, and the study goes on."""
    rec = {
        "case": case,
        "id": case_id(case),
        "code_version": sweep.code_version(),
        "adapter_version": adapter_version(case["driver"]),
        "status": "crashed",
        "worker": sweep.worker_info(),
    }
    try:
        params = dict(case["params"])
        scene = make_scene(case["scene"], params.pop("n", None), **params)
        rec["scene"] = scene.to_dict()
        judge = judges.judge(scene)
        run = _own_case if peer(case["driver"]).own_case else _our_scene
        load = loadcheck.Monitor()  # the machine's load around the run (the peer's process is its own)
        load.before()
        load.start()
        try:
            run(rec, case, scene, judge, threads)
        finally:
            load.stop()
            load.after()
            rec["load"] = load.record()
    except PeerUnavailable as exc:
        rec.update(status="crashed", error_message=f"unavailable: {exc}")
    except Exception as exc:  # a crashed case is recorded and the study goes on
        rec.update(
            status="crashed", error_message=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(limit=5)
        )
    rec["hardware"] = hardware.record()
    rec["finished_utc"] = sweep._now()
    return rec


def _our_scene(rec: dict, case: dict, scene, judge, threads: int | None) -> None:
    """A peer on our scene (its model, our geometry): its frames read as they arrive
    (:class:`_Frames`), judged by the scene's judge; fills ``rec``."""
    seen = _Frames(scene, judge, case["t_end"])
    run = run_peer(
        case["driver"],
        scene,
        t_end=case["t_end"],
        export_fps=case["export_fps"],
        threads=threads,
        on_frame=seen,
        **case.get("peer_options", {}),
    )
    _record_run(rec, case, run, "SPlisHSPlasH", "their build's")
    no_pressure = not np.isfinite(run.final.p).any()  # DFSPH: splishsplash.to_state
    reason = seen.reason
    if reason:
        rec.update(status="diverged", reason=reason, diverged_at_t=seen.t_diverged)
        return
    if no_pressure and judge.still:  # the still tank's metric is its pressure
        note = "no pressure to judge: DFSPH's pressure needs a fixed step (splishsplash.to_state)"
        rec.update(status="ok", error=None, metrics={"note": note})
        return
    err, extra = judge.metric(scene, run.final, seen.metric_series(), seen.frames, seen.monitor.potential_energy)
    rec.update(status="ok", error=err, metrics=extra)


def _own_case(rec: dict, case: dict, scene, judge, threads: int | None) -> None:
    """A peer that runs its own case of ``scene`` (:attr:`Peer.own_case`), our probes
    sampled in its run, judged by the scene's judge on those series; fills ``rec``:
    ``rec["scene"]`` is our scene at the same size, the instrument's (its kernel and
    support radius read the gauges), ``rec["peer"]`` says what ran."""
    run = run_peer(case["driver"], scene, t_end=case["t_end"], threads=threads)
    _record_run(rec, case, run, "PySPH", "float64", n_fluid=run.n, n_wall=run.n_wall)
    if run.reason:
        rec.update(status="diverged", reason=run.reason)
    else:
        err, extra = judge.metric(scene, run.final, run.series(), [], 0.0)
        rec.update(status="ok", error=err, metrics=extra)


def _record_run(rec: dict, case: dict, run, backend: str, precision: str, **info) -> None:
    """What ran and what it cost, into ``rec``: the peer's own record, ``driver_info``
    (``backend`` and its version, ``precision``, ``info``), and its steps, simulated time,
    the wall time of its steps and their cost per simulated second."""
    rec["peer"] = run.record()
    rec["driver_info"] = {
        "driver": case["driver"],
        "backend": f"{backend} {run.version}",
        "arch": "cpu (OpenMP)",
        "threads": run.threads,
        "precision": precision,
        **info,
    }
    rec.update(
        steps=run.steps,
        t_sim=run.t_sim,
        wall_s=run.step_total_ms / 1e3,
        cost_ms_per_sim_s=run.step_total_ms / max(run.t_sim, 1e-300),
        dt_mean=run.dt_mean,
        neighbours_mean=run.neighbours_mean(),
    )


# the functions of this module that compute a record (their edits change the records' ids)
_COMPUTING = (compute_case, _our_scene, _own_case, _record_run, _Frames)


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
        path = os.path.join(args.out, f"{case_id(case)}.json")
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
