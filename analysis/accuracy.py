"""The accuracy and stability study: sweep records -> frame -> maps, charts, tables."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from sph_core import physics

TOLERANCE = {"dam-break": 0.1, "hydrostatic": 0.05}  # front RMS (in a); pressure / (rho0 g H)
METRIC = {"dam-break": "surge-front RMS over T <= 3 (units of a)",
          "hydrostatic": "bulk pressure RMS / (rho0 g H)"}


def load_sweeps(folder) -> tuple[pd.DataFrame, list[str]]:
    """Every case record under ``folder`` as one row; unreadable files are reported."""
    rows, problems = [], []
    for path in sorted(Path(folder).glob("*.json")):
        try:
            r = json.loads(path.read_text())
            case, sc = r["case"], r.get("scene", {})
        except (OSError, ValueError, KeyError) as exc:
            problems.append(f"{path}: unreadable sweep record ({exc})")
            continue
        rows.append({
            "id": r["id"], "sweep": case["sweep"], "scene": case["scene"], "driver": case["driver"],
            "arch": (r.get("driver_info") or {}).get("arch"), **{f"p_{k}": v for k, v in case["params"].items()},
            "status": r["status"], "reason": r.get("reason") or r.get("error_message"),
            "error": r.get("error"), "cost_ms_per_sim_s": r.get("cost_ms_per_sim_s"),
            "steps": r.get("steps"), "t_sim": r.get("t_sim"), "dt_mean": r.get("dt_mean"),
            "n": sc.get("n"), "h": sc.get("h"), "k": sc.get("k"), "mu": sc.get("mu"),
            "rho0": sc.get("rho0"), "dt": sc.get("dt"), "dt_mode": sc.get("dt_mode"),
            "spacing_factor": sc.get("spacing_factor"), "precision": sc.get("precision"),
            "eos": sc.get("eos"), "box_height": (sc.get("box_max") or [0, 0])[1] - (sc.get("box_min") or [0, 0])[1],
            "a": sc.get("a"), "machine": (r.get("hardware") or {}).get("hostname"),
            "predicted_dt": min((r.get("predicted_dt_bounds") or {"": math.nan}).values()),
            "cpu": (r.get("hardware") or {}).get("cpu"),
        })
    return pd.DataFrame(rows), problems


def config_label(r) -> str:
    parts = [f"N={r['n']}", f"h/dx={1 / r['spacing_factor']:.3g}", r["precision"],
             "adaptive dt" if r["dt_mode"] == "adaptive" else f"dt={r['dt']:g}"]
    return ", ".join(parts)


def stability_table(df: pd.DataFrame) -> pd.DataFrame:
    """Largest stable and smallest unstable dt per (scene, k or resolution) beside the prediction."""
    st = df[df["sweep"] == "stability"]
    rows = []
    for scene, g in st.groupby("scene"):
        axis = "k" if scene == "hydrostatic" else "p_resolution"
        for val, gg in g.groupby(axis):
            ok = gg[gg["status"] == "ok"]["dt"]
            bad = gg[gg["status"] == "diverged"]["dt"]
            r0 = gg.iloc[0]
            rows.append({"scene": scene, "axis": "k [m^2/s^2]" if axis == "k" else "resolution",
                         "value": val,
                         "largest stable dt": ok.max() if len(ok) else np.nan,
                         "smallest unstable dt": bad.min() if len(bad) else np.nan,
                         "predicted dt (min of CFL, viscous, force)": r0["predicted_dt"],
                         "detector that fired": "; ".join(sorted(set(
                             re.sub(r"(?<![\w/])[-+]?\d[\d.e+-]*", "#", str(x)) for x in
                             gg.loc[gg["status"] == "diverged", "reason"])))})
    return pd.DataFrame(rows)


def pareto(df: pd.DataFrame) -> pd.Series:
    """True for the cases no other case beats in both cost and error."""
    ok = df.dropna(subset=["error", "cost_ms_per_sim_s"])
    flags = pd.Series(False, index=df.index)
    for i, r in ok.iterrows():
        dominated = ((ok["cost_ms_per_sim_s"] <= r["cost_ms_per_sim_s"]) & (ok["error"] <= r["error"])
                     & ((ok["cost_ms_per_sim_s"] < r["cost_ms_per_sim_s"]) | (ok["error"] < r["error"])))
        flags[i] = not dominated.any()
    return flags


def cheapest(df: pd.DataFrame) -> pd.DataFrame:
    """Per scene: the cheapest case meeting the tolerance, and the most accurate case."""
    acc = df[(df["sweep"] == "accuracy") & (df["status"] == "ok")].dropna(subset=["error"])
    rows = []
    for scene, g in acc.groupby("scene"):
        tol = TOLERANCE.get(scene)
        meet = g[g["error"] <= tol]
        best = g.loc[g["error"].idxmin()]
        row = {"scene": scene, "metric": METRIC.get(scene), "tolerance": tol,
               "best error": best["error"], "best config": config_label(best),
               "best cost ms/sim s": best["cost_ms_per_sim_s"]}
        if len(meet):
            c = meet.loc[meet["cost_ms_per_sim_s"].idxmin()]
            row.update({"cheapest meeting tolerance": config_label(c), "its error": c["error"],
                        "its cost ms/sim s": c["cost_ms_per_sim_s"],
                        "x cheaper than the most accurate": best["cost_ms_per_sim_s"] / c["cost_ms_per_sim_s"]})
        else:
            row["cheapest meeting tolerance"] = "none of the swept configurations"
        rows.append(row)
    return pd.DataFrame(rows)


def plot_stability(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from .plots import STYLE, _save

    st = df[df["sweep"] == "stability"]
    paths = []
    for scene, axis, xlabel in (("hydrostatic", "k", "stiffness k [m^2/s^2] (c = sqrt(k))"),
                                ("dam-break", "p_resolution", "resolution (particles across a)")):
        g = st[st["scene"] == scene]
        if g.empty:
            continue
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            for status, marker, color in (("ok", "o", "tab:green"), ("diverged", "x", "tab:red"),
                                          ("crashed", "s", "0.4")):
                s = g[g["status"] == status]
                ax.scatter(s[axis], s["dt"], marker=marker, color=color, s=60,
                           label={"ok": "stable", "diverged": "unstable (detector fired)",
                                  "crashed": "crashed"}[status])
            xs = np.array(sorted(set(g[axis])), dtype=float)
            r0 = g.iloc[0]
            hp = lambda r: physics.smoothing_length(r["h"])  # noqa: E731
            if scene == "hydrostatic":
                xx = np.geomspace(xs.min() / 2, xs.max() * 2, 50)
                ax.plot(xx, 0.25 * hp(r0) / np.sqrt(xx), "k--", label="CFL 0.25 h'/c (v = 0), h' = h/2")
                ax.axhline(0.25 * math.sqrt(hp(r0) / 9.81), color="tab:blue", ls=":",
                           label="force 0.25 sqrt(h'/g)")
                ax.axhline(0.125 * hp(r0) ** 2 / (r0["mu"] / r0["rho0"]), color="tab:purple", ls="-.",
                           label="viscous 0.125 h'^2/nu")
                ax.set_xscale("log")
            else:
                by = g.groupby(axis).first()
                ax.plot(by.index, by["predicted_dt"], "k--", marker=".", label="min(CFL, viscous, force), v = sqrt(2 g 2a)")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("time step dt [s]")
            ax.set_title(f"Stability map: {scene} ({r0['machine']}, {r0['driver']})")
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
            paths.append(_save(fig, out / f"fig_stability_{scene}.png"))
    return paths


def plot_speed_accuracy(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from .plots import STYLE, _save

    acc = df[(df["sweep"] == "accuracy") & (df["status"] == "ok")].dropna(subset=["error"])
    paths = []
    for scene, g in acc.groupby("scene"):
        front = pareto(g)
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            for (sf, prec), s in g.groupby(["spacing_factor", "precision"]):
                ax.scatter(s["cost_ms_per_sim_s"], s["error"], s=45,
                           label=f"h/dx = {1 / sf:.3g}, {prec}")
            pf = g[front].sort_values("cost_ms_per_sim_s")
            ax.plot(pf["cost_ms_per_sim_s"], pf["error"], "k-", lw=1, label="Pareto front")
            ax.axhline(TOLERANCE[scene], color="0.4", ls="--", label=f"tolerance {TOLERANCE[scene]}")
            ax.axvline(1000.0, color="tab:red", ls=":", label="real time (1 s of wall per simulated s)")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("cost [ms of wall time per simulated second]")
            ax.set_ylabel(f"error: {METRIC[scene]}")
            ax.set_title(f"Speed vs accuracy: {scene} ({g.iloc[0]['machine']}, {g.iloc[0]['driver']})")
            ax.legend(fontsize=8, loc="lower left")
            paths.append(_save(fig, out / f"fig_speed_accuracy_{scene}.png"))
    return paths
