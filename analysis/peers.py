"""The peers in the report: the Peers benchmark (``make bench-peers``: ms per step beside
our best CPU driver, same scene and machine) and the peer study (``make peers-study``:
the validation scenes judged by the sweeps' metrics, on the speed-vs-accuracy charts).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from . import accuracy
from .load import (
    PEERS_PREFIX,
    PEERS_T2_CONFIG,
    PEERS_T2_PREFIX,
    SPHERIC_CONFIG,
    _combos,
    _records,
    _spacing,
    _why,
    benchmark_results,
    results_date,
)

OURS = "numba-parallel-linear"  # benchmarks.common.best_label(OUR_BEST_CPU)


def _benchmark_runs(results_dir, prefix: str, what: str, problems: list):
    """Each parameter combination of one peers benchmark class (``prefix``) in every
    machine's asv results: ``(machine, data, params, value, records)``, ``value(track)``
    that run's number of a track (None where missing or not finite), ``records`` the
    machine's sphbench records (:func:`analysis.load._records`); unreadable files are named
    in ``problems`` (for ``what``) and skipped."""
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        return
    for mdir in sorted(p for p in results_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        records = None
        for path in sorted(p for p in mdir.glob("*.json") if p.name != "machine.json"):
            try:
                data = json.loads(path.read_text())
                res = benchmark_results(data, prefix)
            except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
                problems.append(f"{path}: unreadable for {what} ({_why(exc)}); skipped")
                continue
            if "track_ms_per_step" not in res:
                continue
            records = _records(mdir, problems) if records is None else records
            for i, params in enumerate(_combos(res["track_ms_per_step"]["params"])):

                def value(bench, i=i, res=res):
                    r = res.get(bench)
                    v = None if r is None or r.get("result") is None else r["result"][i]
                    return v if isinstance(v, (int, float)) and np.isfinite(v) else None

                yield mdir.name, data, params, value, records


def load_benchmarks(results_dir) -> tuple[pd.DataFrame, list[str]]:
    """Every (machine, commit, code, N) of the Peers benchmark with its record."""
    rows, problems = [], []
    for machine, data, (code, n), value, records in _benchmark_runs(
        results_dir, PEERS_PREFIX, "the peers table", problems
    ):
        commit = data["commit_hash"]
        rec = next(iter(records.get((commit[:8], code, int(n), "peers"), {}).values()), {})
        ms = value("track_ms_per_step")
        peer = rec.get("peer") or {}
        rows.append(
            {
                "machine": machine,
                "commit": commit,
                "date": results_date(data)[0],  # a date in the future: NaT, never the newest
                "code": code,
                "n": int(n),
                "ms_per_step": ms,
                "neighbours": value("track_neighbours_mean"),
                "threads": value("track_threads"),
                "steps": value("track_steps"),
                "timer": rec.get("timer"),
                "version": peer.get("version"),
                "diverged": rec.get("diverged"),
                "divergence": rec.get("divergence"),
                "cpu": (rec.get("hardware") or {}).get("cpu"),
                "status": "ok" if ms is not None else ("diverged" if rec.get("diverged") else "skipped or failed"),
            }
        )
    return pd.DataFrame(rows), problems


def load_spheric_benchmarks(results_dir) -> tuple[pd.DataFrame, list[str]]:
    """Every (machine, commit, code, dx) of the PeersSphericTest2 benchmark (the first
    :data:`benchmarks.common.PEER_T2_T_END` s of Test 2, each code at its own time step): ms
    per step, wall s per simulated s, fluid particle-steps per s, threads, and from its record
    the fluid particles, the peer's version and the load around its run (:func:`peer_load`)."""
    rows, problems = [], []
    for machine, data, (code, dx), value, records in _benchmark_runs(
        results_dir, PEERS_T2_PREFIX, "the peers' Test 2 table", problems
    ):
        commit = data["commit_hash"]
        rec = _t2_record(records, commit[:8], code, float(dx))
        ms = value("track_ms_per_step")
        info = rec.get("driver_info") or {}
        rows.append(
            {
                "machine": machine,
                "commit": commit,
                "date": results_date(data)[0],
                "code": code,
                "dx": float(dx),
                "version": (rec.get("peer") or {}).get("version"),
                "n_fluid": rec.get("n_fluid", info.get("n_fluid")),
                "threads": value("track_threads"),
                "steps": rec.get("steps"),
                "ms_per_step": ms,
                "wall_s_per_sim_s": value("track_wall_s_per_sim_s"),
                "fluid_particle_steps_per_s": value("track_fluid_particle_steps_per_s"),
                "load": peer_load(rec.get("load"), ours=code == OURS) if rec else "no record",
                "status": "ok"
                if ms is not None
                else (f"diverged: {rec.get('divergence')}" if rec.get("diverged") else "skipped or failed"),
            }
        )
    return pd.DataFrame(rows), problems


def _t2_record(records: dict, commit: str, code: str, dx: float) -> dict:
    """A PeersSphericTest2 run's record: a peer's own (config :data:`PEERS_T2_CONFIG`), or for
    ours the SphericTest2 run it reuses (``benchmarks.common.spheric_run``) at that spacing."""
    for (c, name, _, config), by_env in records.items():
        if c != commit:
            continue
        for rec in by_env.values():
            if config == PEERS_T2_CONFIG and name == code and rec.get("dx") == dx:
                return rec
            if config == SPHERIC_CONFIG and code == OURS and _spacing(rec.get("scene") or {}) == dx:
                return rec
    return {}


def peer_load(load, ours: bool = False) -> str:
    """The load around a timed run (:func:`sph_core.machine.loadcheck.status`); a peer's
    runs in a child process (``children``), ours (``ours``) in the process itself."""
    from sph_core.machine import loadcheck

    return loadcheck.status(load, children=not ours)


def _newest_commit(g: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``g``'s newest commit by date (a missing date is never the newest)."""
    return g[g["commit"] == g.sort_values("date", na_position="first")["commit"].iloc[-1]]


def spheric_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per machine, its newest commit's PeersSphericTest2 runs: per spacing each code's ms per
    step, wall s per simulated s, fluid particle-steps per s, and its wall time per simulated
    second over ours (a step's cost is not comparable across codes with other time steps)."""
    if df.empty:
        return df
    rows = []
    for machine, g in df.groupby("machine", sort=True):
        g = _newest_commit(g)
        for dx, d in g.groupby("dx"):
            ours = d[(d["code"] == OURS) & d["wall_s_per_sim_s"].notna()]
            ref = float(ours["wall_s_per_sim_s"].iloc[0]) if len(ours) else np.nan
            for _, r in d.sort_values("code").iterrows():
                wall = r["wall_s_per_sim_s"]
                rows.append(
                    {
                        "machine": machine,
                        "commit": r["commit"][:8],
                        "dx (m)": dx,
                        "code": r["code"],
                        "version": r["version"] if isinstance(r["version"], str) else "(ours)",
                        "fluid particles": r["n_fluid"],
                        "threads": r["threads"],
                        "steps": r["steps"],
                        "ms per step": r["ms_per_step"],
                        "wall s per simulated s": wall,
                        "fluid particle-steps per s": r["fluid_particle_steps_per_s"],
                        "wall per sim s / ours": wall / ref if wall is not None else np.nan,
                        "load": r["load"],
                        "status": r["status"],
                    }
                )
    return pd.DataFrame(rows)


def peers_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per machine and thread count (the newest commit that ran the benchmark with that
    many threads: a run's most threads of any code) and N: each code's ms per step,
    neighbours and threads, and its time over our best CPU driver's in the same run."""
    if df.empty:
        return df
    most = pd.to_numeric(df["threads"], errors="coerce").groupby([df["machine"], df["commit"]]).transform("max")
    df = df.assign(_threads=most.fillna(-1))
    keep = []
    for _, g in df.groupby(["machine", "_threads"]):
        keep.append(_newest_commit(g))
    df = pd.concat(keep)
    rows = []
    for (machine, _, _, n), g in df.groupby(["machine", "_threads", "commit", "n"]):
        ours = g[(g["code"] == OURS) & g["ms_per_step"].notna()]
        ref = float(ours["ms_per_step"].iloc[0]) if len(ours) else np.nan
        for _, r in g.sort_values("code").iterrows():
            version = r["version"] if isinstance(r["version"], str) else "(ours)"
            rows.append(
                {
                    "machine": machine,
                    "commit": r["commit"],
                    "N": n,
                    "code": r["code"],
                    "version": version,
                    "neighbours": r["neighbours"],
                    "threads": r["threads"],
                    "steps": r["steps"],
                    "ms per step": r["ms_per_step"],
                    "time / ours": (r["ms_per_step"] / ref if r["ms_per_step"] is not None else np.nan),
                    "status": r["status"] if r["status"] != "diverged" else f"diverged: {r['divergence']}",
                }
            )
    return pd.DataFrame(rows)


def load_study(folder) -> tuple[pd.DataFrame, list[str]]:
    """The peer study's records (``python -m sph_core.peers.study``) as sweep rows."""
    folder = Path(folder)
    why = "no peer study records" if os.path.isdir(folder) else "no peer study folder"
    empty = f"{folder}: {why} (run `make peers-study` with the extra installed); the peers are not on the charts"
    return accuracy.load_sweeps(folder, study=False, what="peer study", refresh="make peers-study", empty=empty)


def peer_label(r) -> str:
    """A peer case: the peer, N, h/dx and its time step (the model is the peer's own)."""
    dt = f"dt={r['dt_mean']:.3g} s" if r["dt_mode"] == "fixed" or "wcsph" in r["driver"] else "their CFL"
    size = (
        f"resolution {int(r['p_resolution'])} (N={int(r['n'])})"
        if pd.notna(r.get("p_resolution"))
        else f"N={int(r['n'])}"
    )
    return f"{r['driver']}, {size}, h/dx={1 / r['spacing_factor']:.3g}, {dt}"


def against_ours(sweeps: pd.DataFrame, peers: pd.DataFrame) -> pd.DataFrame:
    """Every peer point beside the cheapest of our cases (the accuracy and ladder sweeps)
    whose error is no larger: whether ours is cheaper, and by how much."""
    if sweeps.empty or peers.empty:
        return pd.DataFrame()
    ours = sweeps[sweeps["sweep"].isin(accuracy.STUDY_SWEEPS) & (sweeps["status"] == "ok")]
    ours = ours.dropna(subset=["error", "cost_ms_per_sim_s"])
    rows = []
    for _, p in peers.sort_values(["scene", "driver", "n"]).iterrows():
        row = {
            "scene": p["scene"],
            "peer": peer_label(p),
            "status": p["status"],
            "peer error": p["error"],
            "peer cost ms/sim s": p["cost_ms_per_sim_s"],
        }
        if p["status"] != "ok" or not pd.notna(p["error"]):
            why = p["reason"] if pd.notna(p["reason"]) else (p["metrics"] or {}).get("note")
            row["ours"] = f"({why or 'no error to compare'})"
            rows.append(row)
            continue
        g = ours[(ours["scene"] == p["scene"]) & (ours["error"] <= p["error"])]
        if g.empty:
            row["ours"] = "none of our cases is this accurate"
        else:
            c = g.loc[g["cost_ms_per_sim_s"].idxmin()]
            row.update(
                {
                    "ours": accuracy.config_label(c),
                    "our error": c["error"],
                    "our cost ms/sim s": c["cost_ms_per_sim_s"],
                    "peer cost / ours": p["cost_ms_per_sim_s"] / c["cost_ms_per_sim_s"],
                }
            )
        rows.append(row)
    return pd.DataFrame(rows)
