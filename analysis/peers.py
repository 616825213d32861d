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
from .load import PEERS_PREFIX, _combos, _records, _why, benchmark_results, results_date

OURS = "numba-parallel-linear"  # benchmarks.common.best_label(OUR_BEST_CPU)


def load_benchmarks(results_dir) -> tuple[pd.DataFrame, list[str]]:
    """Every (machine, commit, code, N) of the Peers benchmark with its record."""
    rows, problems = [], []
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        return pd.DataFrame(), problems
    for mdir in sorted(p for p in results_dir.iterdir() if p.is_dir() and not p.name.startswith(".")):
        records = None
        for path in sorted(p for p in mdir.glob("*.json") if p.name != "machine.json"):
            try:
                data = json.loads(path.read_text())
                res = benchmark_results(data, PEERS_PREFIX)
            except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
                problems.append(f"{path}: unreadable for the peers table ({_why(exc)}); skipped")
                continue
            if "track_ms_per_step" not in res:
                continue
            records = _records(mdir, problems) if records is None else records
            base = res["track_ms_per_step"]
            commit = data["commit_hash"]
            for i, (code, n) in enumerate(_combos(base["params"])):
                rec = next(iter(records.get((commit[:8], code, int(n), "peers"), {}).values()), {})

                def value(bench, i=i, res=res):
                    r = res.get(bench)
                    v = None if r is None or r.get("result") is None else r["result"][i]
                    return v if isinstance(v, (int, float)) and np.isfinite(v) else None

                ms = value("track_ms_per_step")
                peer = rec.get("peer") or {}
                rows.append(
                    {
                        "machine": mdir.name,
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
                        "status": "ok"
                        if ms is not None
                        else ("diverged" if rec.get("diverged") else "skipped or failed"),
                    }
                )
    return pd.DataFrame(rows), problems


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
        keep.append(g[g["commit"] == g.sort_values("date", na_position="first")["commit"].iloc[-1]])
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
