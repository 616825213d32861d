"""The accuracy and stability study: sweep records -> frame -> maps, charts, tables."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from sph_core import safeio
from sph_core.sim import model as _model
from sph_core.sim import physics

from . import records

# Every tolerance a scene must meet: (scene, metric key in the record, tolerance, what)
TOLERANCES = (
    (
        "hydrostatic",
        "particle_error",
        0.02,
        "per-particle median |p - rho0 g d| / (rho0 g H), worst over the last third",
    ),
    ("hydrostatic", "profile_error", 0.01, "bulk pressure profile RMS / (rho0 g H), layer and time averaged"),
    (
        "dam-break",
        "front_shifted_rms",
        0.08,
        "body-front RMS vs Martin & Moyce shifted by the gate delay, T in [1, 3] (units of a)",
    ),
    ("thesis-cube", "rho_dev_mean", 0.01, "mean |rho/rho0 - 1| of the settled pool"),
    (
        "spheric-test2",
        "worst_ratio",
        1.0,
        "worst of SPHERIC Test 2's ten metrics over its tolerance (4 gauge RMS, 2 arrivals, P1 peak, time, "
        "plateau, impulse), on an ensemble's medians",
    ),
)
# the primary metric of each scene (a record's "error"): charts and the Pareto front
TOLERANCE = {"hydrostatic": 0.02, "dam-break": 0.08, "thesis-cube": 0.01, "spheric-test2": 1.0}
METRIC = {
    "dam-break": TOLERANCES[2][3],
    "hydrostatic": TOLERANCES[0][3],
    "thesis-cube": TOLERANCES[3][3],
    "spheric-test2": TOLERANCES[4][3],
}
STUDY_SWEEPS = ("accuracy", "ladder")  # the sweeps whose cases are judged by the tolerances
# the model vocabulary comes from the registry (a new concept or option needs no edit here)
MODEL_KEYS = tuple(_model.CONCEPTS)
THESIS_MODEL = dict(_model.PRESETS["thesis"])


STATUSES = ("ok", "diverged", "crashed")
# the case parameters the tables and charts read: always columns, NaN where not swept
PARAM_COLUMNS = ("p_n", "p_dt", "p_k", "p_resolution", "p_dx", "p_spacing_factor")


def _number_or_none(name, v):
    if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
        raise TypeError(f"{name} is not a number: {v!r}")
    return v


def _row(r: dict) -> dict:
    """One case record as a row; ``TypeError``/``KeyError`` name what is malformed."""
    if not isinstance(r, dict):
        raise TypeError(f"a JSON {type(r).__name__}, not an object")
    case = r["case"]
    if not isinstance(case, dict):
        raise TypeError("case is not an object")
    for key in ("sweep", "scene", "driver"):
        if not isinstance(case[key], str):
            raise TypeError(f"case.{key} is not a string: {case[key]!r}")
    if not isinstance(case["params"], dict):
        raise TypeError("case.params is not an object")
    if r["status"] not in STATUSES:
        raise TypeError(f"status {r['status']!r} is none of {', '.join(STATUSES)}")
    for key in ("scene", "driver_info", "hardware", "metrics", "predicted_dt_bounds"):
        if not isinstance(r.get(key) or {}, dict):
            raise TypeError(f"{key} is not an object")
    for key in ("id", "code_version", "finished_utc", "reason", "error_message"):
        if r.get(key) is not None and not isinstance(r[key], str):
            raise TypeError(f"{key} is not a string: {r[key]!r}")
    sc, hw = r.get("scene") or {}, r.get("hardware") or {}
    bounds = [_number_or_none("predicted_dt_bounds", v) for v in (r.get("predicted_dt_bounds") or {}).values()]
    box_min, box_max = sc.get("box_min") or [0, 0], sc.get("box_max") or [0, 0]
    num = {k: _number_or_none(k, r.get(k)) for k in ("error", "cost_ms_per_sim_s", "steps", "t_sim", "dt_mean")}
    scene_num = {
        k: _number_or_none(f"scene.{k}", sc.get(k)) for k in ("n", "h", "k", "mu", "rho0", "dt", "spacing_factor", "a")
    }
    # a peer that ran its own case (PySPH's Test 2) stepped its own fluid: its count, not our scene's
    fluid = (r.get("driver_info") or {}).get("n_fluid")
    own_count = {"n": fluid} if r["case"].get("sweep") == "peers" and isinstance(fluid, int) else {}
    return {
        "id": str(r["id"]),
        "sweep": case["sweep"],
        "scene": case["scene"],
        "driver": case["driver"],
        "arch": (r.get("driver_info") or {}).get("arch"),
        "threads": (r.get("driver_info") or {}).get("threads"),
        "n_wall": (r.get("driver_info") or {}).get("n_wall", 0),
        **{f"p_{k}": v for k, v in case["params"].items()},
        "status": r["status"],
        "reason": r.get("reason") or r.get("error_message"),
        "code_version": r.get("code_version"),
        "finished_utc": r.get("finished_utc"),
        "boundary": sc.get("boundary", THESIS_MODEL["boundary"]),
        "metrics": r.get("metrics") or {},
        **num,
        **scene_num,
        **own_count,
        "peer_geometry": (r.get("peer") or {}).get("geometry") if isinstance(r.get("peer"), dict) else None,
        "dt_mode": sc.get("dt_mode"),
        "precision": sc.get("precision"),
        "eos": sc.get("eos"),
        "box_height": _number_or_none("scene.box_max", box_max[1]) - _number_or_none("scene.box_min", box_min[1]),
        "machine": hw.get("hostname"),
        "predicted_dt": min((b for b in bounds if b is not None), default=math.nan),
        "cpu": hw.get("cpu"),
        **{k: str(sc.get(k, THESIS_MODEL[k])) for k in MODEL_KEYS if k not in ("eos", "boundary")},
        "alpha": sc.get("alpha"),
        "delta": sc.get("delta"),
        "label": case.get("label"),
        "member": case.get("member"),
        "members": case.get("members"),
        "load": r.get("load") if isinstance(r.get("load"), dict) else None,
    }


def _completeness(df: pd.DataFrame, folder) -> list[str]:
    """Sweeps of ``sph_core.study.sweep`` that are missing or partly run in ``df``."""
    from sph_core.study import sweep

    problems = []
    have = {json.dumps(c, sort_keys=True) for c in df["case"]} if not df.empty else set()
    for name in sweep.STUDY:
        found = {q: sum(json.dumps(c, sort_keys=True) in have for c in sweep.cases(name, q)) for q in (False, True)}
        quick = found[True] > found[False]
        total = len(sweep.cases(name, quick))
        if found[quick] == 0:
            problems.append(
                f"{folder}: no records of the {name} sweep; its tables and charts are left out (run `make sweep`)"
            )
        elif found[quick] < total:
            problems.append(
                f"{folder}: {name} sweep{' (quick)' if quick else ''} has "
                f"{found[quick]} of {total} cases (interrupted? rerun `make sweep` "
                "to finish it: finished cases are kept)"
            )
    return problems


def _impossible(row: dict) -> str | None:
    """What in a record's row no run can give (a negative or NaN error or cost); None if
    nothing."""
    for key, what in (("error", "error"), ("cost_ms_per_sim_s", "cost")):
        v = row.get(key)
        if v is not None and not (math.isfinite(v) and v >= 0):
            return f"impossible {what} {v!r} (a finite number >= 0 or none)"
    return None


def _current(df: pd.DataFrame, folder, what: str, refresh: str) -> tuple[pd.DataFrame, list[str]]:
    """Scene by scene, the records of the checked-out code (``sweep.code_version()``); a
    scene with no record of that code shows its newest code version's records (by
    ``finished_utc``), said to be of other code (``refresh`` makes them again); every other
    record is named and left out.  So no scene's tables and charts mix code versions, and
    a part of a study rerun on new code (one scene's cases) replaces that scene's records
    without hiding the other scenes' older ones."""
    from sph_core.study import sweep

    current = sweep.code_version()
    versions = df["code_version"].map(str)
    keep = pd.Series(False, index=df.index)
    older = []  # (scene, its version shown, its records)
    for scene, g in df.groupby("scene", sort=True):
        v = versions[g.index]
        shown = current
        if not (v == current).any():
            shown = str(g.sort_values("finished_utc", na_position="first")["code_version"].iloc[-1])
            older.append((scene, shown, int((v == shown).sum())))
        keep[g.index[v == shown]] = True
    problems = []
    if older and len(older) == df["scene"].nunique() and len({o[1] for o in older}) == 1:
        problems.append(
            f"{folder}: no {what} record is of the checked-out code: the {sum(o[2] for o in older)} "
            f"shown were made by code version {older[0][1]} while the checked-out code is {current}; "
            f"`{refresh}` refreshes them"
        )
    elif older:
        parts = ", ".join(f"{scene} ({n} of code version {shown})" for scene, shown, n in older)
        problems.append(
            f"{folder}: these scenes have no {what} record of the checked-out code {current}, so each shows "
            f"its newest: {parts}; `{refresh}` refreshes them"
        )
    old = df[~keep]
    if len(old):
        problems.append(
            f"{folder}: {len(old)} {what} record(s) of other code left out "
            f"(versions {', '.join(sorted(set(old['code_version'].map(str))))}); "
            f"delete them or rerun `{refresh}`"
        )
    return df[keep].reset_index(drop=True), problems


def load_sweeps(
    folder, study: bool = True, what: str = "sweep", refresh: str = "make sweep", empty: str | None = None
) -> tuple[pd.DataFrame, list[str]]:
    """Every case record under ``folder`` as one row; unreadable or malformed files, and
    records with impossible values, are reported and skipped; only the records of the
    checked-out code are kept (the others are counted; where there are none, the newest
    code version's, named as such: see :func:`_current`), and (``study``) sweeps that are
    missing or partly run are named.  ``what``, ``refresh``: the records' name and the
    command that makes them, in the problems; ``empty``: the problem of a folder with
    no usable record (default: the accuracy section's)."""
    rows, problems = [], []
    folder = Path(folder)
    empty = empty or f"{folder}: no {what} records; accuracy section empty"
    why = safeio.folder_problem(folder)  # true of a folder that exists (a path too long, ...)
    if why:
        return pd.DataFrame(), [f"{folder}: {what} folder {why}; accuracy section empty" if what == "sweep" else empty]
    parsed = []
    for path in sorted(folder.glob("*.json")):
        try:
            parsed.append((path, json.loads(path.read_text())))
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            problems.append(f"{path}: unreadable {what} record ({type(exc).__name__}: {exc}); skipped")
    valid = []
    for path, r in parsed:
        try:
            row = _row(r)
        except KeyError as exc:
            problems.append(f"{path}: malformed {what} record (missing key {exc}); skipped")
            continue
        except (TypeError, ValueError, IndexError, AttributeError) as exc:
            problems.append(f"{path}: malformed {what} record ({exc}); skipped")
            continue
        bad = _impossible(row)
        if bad:
            problems.append(f"{path}: {bad}; left out of the tables and charts")
            continue
        row["case"] = r["case"]
        valid.append((path, r, row))
    # of the well-formed, one that cannot be placed in time or code, or a second one of an
    # id, never ranks (records.check): it cannot hide the others
    ranked, unranked = records.check([(path, r) for path, r, _ in valid])
    problems += unranked
    keep = {str(path) for path, _ in ranked}
    rows = [row for path, _, row in valid if str(path) in keep]
    df = pd.DataFrame(rows)
    if df.empty:
        return df, problems + [empty]
    for col in PARAM_COLUMNS:
        if col not in df.columns:
            df[col] = np.nan
    df, stale = _current(df, folder, what, refresh)
    problems += stale
    if study:
        problems += _completeness(df, folder)
    return collapse_ensembles(df.drop(columns="case")), problems


ENSEMBLE_KEYS = ("sweep", "scene", "driver", "label", "p_dx")  # what the members of one ensemble share


def _members(df: pd.DataFrame) -> pd.Series:
    """Which rows are members of an ensemble (a case with ``member`` and ``members``)."""
    if "member" not in df:
        return pd.Series(False, index=df.index)
    return pd.to_numeric(df["member"], errors="coerce").notna()


def _text(v) -> str:
    """A cell's text: "" for a missing value (None or NaN)."""
    return v if isinstance(v, str) else ""


def collapse_ensembles(df: pd.DataFrame) -> pd.DataFrame:
    """The frame with each ensemble's members (runs of one configuration differing only by
    a perturbation far below the resolution: :func:`sph_core.study.ladder.ladder_cases`)
    replaced by one row: judged on the members' medians (:func:`sph_core.sim.spheric.ensemble`;
    its ``metrics`` hold the medians where a single run holds its values, the ensemble
    itself under ``ensemble``, and the series of the member whose worst ratio is the
    median), the members' median cost, ``runs`` K (1 for every other row); where some
    member did not finish, the row is that member's failure, its reason saying how many
    of the K failed.  Where fewer members than planned have records, ``ensemble_note``
    says how many; one alone is judged as a single run, its spread "not measured".
    Metric by metric: :func:`ensemble_table`."""
    from sph_core.sim import spheric

    if df.empty or not _members(df).any():
        return df
    single, members = df[~_members(df)], df[_members(df)]
    rows = []
    keys = [c for c in ENSEMBLE_KEYS if c in members.columns]
    for _, g in members.groupby(keys, dropna=False, sort=False):
        ok = g[g["status"] == "ok"]
        if len(ok) < len(g):
            bad = g[g["status"] != "ok"].iloc[0].to_dict()
            bad["reason"] = f"{len(g) - len(ok)} of {len(g)} runs did not finish; the first: {bad['reason']}"
            bad["runs"] = len(g)
            rows.append(bad)
            continue
        planned = pd.to_numeric(g["members"], errors="coerce").max() if "members" in g else math.nan
        planned = int(planned) if planned == planned else len(g)
        short = f"{len(ok)} of {planned} runs made" if len(ok) < planned else ""
        if len(ok) == 1:  # one run has no spread: judged as a single run, and said so
            rows.append(
                {**ok.iloc[0].to_dict(), "runs": 1, "member": None, "ensemble_note": f"spread not measured ({short})"}
            )
            continue
        ens = spheric.ensemble(list(ok["metrics"]))
        worst = pd.to_numeric(pd.Series([m.get("worst_ratio") for m in ok["metrics"]], index=ok.index))
        order = worst.sort_values(na_position="last").index
        middle = ok.loc[order[(len(order) - 1) // 2]].to_dict()
        medians = {k: r["median"] for k, r in ens["metrics"].items()}
        metrics = {
            **middle["metrics"],
            "gauges": _median_rows(middle["metrics"].get("gauges") or {}, medians, "gauge"),
            "probes": _median_rows(middle["metrics"].get("probes") or {}, medians, "probe"),
            **{k: ens[k] for k in ("tolerance_ratios", "worst_ratio", "met", "met_count", "tolerance_count")},
            "ensemble": ens,
            "series_member": middle.get("member"),
        }
        from sph_core.machine import loadcheck

        loaded = [ld for ld in ok["load"] if loadcheck.is_loaded(ld)] if "load" in ok else []
        row = {
            **middle,
            "load": loaded[0] if loaded else middle.get("load"),  # loaded if any member was
            "id": "+".join(sorted(map(str, ok["id"]))),
            "metrics": metrics,
            "error": ens["worst_ratio"],
            "cost_ms_per_sim_s": float(ok["cost_ms_per_sim_s"].median()),
            "steps": float(ok["steps"].median()),
            "runs": len(ok),
            "member": None,
            "ensemble_note": short,
        }
        rows.append(row)
    out = pd.concat([single, pd.DataFrame(rows)], ignore_index=True)
    out["runs"] = pd.to_numeric(out["runs"], errors="coerce").fillna(1).astype(int)
    return out


def _median_rows(rows: dict, medians: dict, kind: str) -> dict:
    """A run's gauge or probe rows with each judged metric's value replaced by the
    ensemble's median (the other fields, e.g. a probe's peak in Pa, are the run's)."""
    out = {where: dict(row) for where, row in rows.items()}
    for key, value in medians.items():
        field, where = key.split("@")
        if where in out and field in out[where]:
            out[where][field] = value
    return out


def ensemble_table(df: pd.DataFrame) -> pd.DataFrame:
    """The ensembles of ``df`` (rows of :func:`collapse_ensembles`), metric by metric: its
    median, range (min to max over the runs), tolerance, the median's ratio to it, met,
    and whether the runs resolve it (their range within the tolerance)."""
    rows = []
    for _, r in df.iterrows():
        ens = (r["metrics"] or {}).get("ensemble") if isinstance(r["metrics"], dict) else None
        if not ens:
            continue
        for key, m in ens["metrics"].items():
            rows.append(
                {
                    "case": r.get("label"),
                    "dx [m]": r.get("p_dx"),
                    "runs": ens["members"],
                    "metric": key,
                    "median": m["median"],
                    "min": m["min"],
                    "max": m["max"],
                    "tolerance": m["tolerance"],
                    "median / tolerance": ens["tolerance_ratios"][key],
                    "met": ens["met"][key],
                    "resolved": m["resolved"],
                }
            )
    return pd.DataFrame(rows)


_LABEL_SUFFIX = {"viscosity": " viscosity", "diffusion": " diffusion", "wall_slip": " walls"}


def config_label(r) -> str:
    if not pd.notna(r["n"]) or not r["spacing_factor"]:  # a case that crashed before its scene
        return f"{r['driver']}, {r['scene']} (no scene recorded)"
    parts = [
        r["driver"],
        f"N={int(r['n'])}",
        f"h/dx={1 / r['spacing_factor']:.3g}",
        r["precision"],
        "adaptive dt" if r["dt_mode"] == "adaptive" else f"dt={r['dt']:g}",
        f"{r['eos']} EOS",
        f"{r['boundary']} walls",
    ]
    for key in MODEL_KEYS:
        value = r.get(key, THESIS_MODEL[key])
        if key in ("eos", "boundary") or not isinstance(value, str) or value == THESIS_MODEL[key]:
            continue
        option = _model.CONCEPTS[key].options.get(value)
        # the parameters this option reads (artificial viscosity: alpha; diffusion: delta)
        read = [p for p in _model.PARAMS.values() if option is not None and p.requires and option.flags.get(p.requires)]
        parts.append(value + _LABEL_SUFFIX.get(key, "") + "".join(f" {p.field}={r.get(p.field)}" for p in read))
    return ", ".join(map(str, parts))


def metric_value(r, key: str) -> float:
    """A record's value of metric ``key`` (the primary error stands in where a record
    of an older metric set lacks it), NaN where it has none."""
    m = r["metrics"] if isinstance(r["metrics"], dict) else {}
    value = m.get(key)
    if value is None and key == {
        "hydrostatic": "particle_error",
        "dam-break": "front_shifted_rms",
        "thesis-cube": "rho_dev_mean",
        "spheric-test2": "worst_ratio",
    }.get(r["scene"]):
        value = r["error"]
    return float(value) if value is not None else np.nan


def stability_table(df: pd.DataFrame) -> pd.DataFrame:
    """Largest stable and smallest unstable dt per (scene, k or resolution) beside the prediction."""
    st = df[df["sweep"] == "stability"]
    rows = []
    for scene, g in st.groupby("scene"):
        axis = "k" if scene == "hydrostatic" else "p_resolution"
        for val, g_all in g.groupby(axis):
            gg = g_all[g_all["dt_mode"] == "fixed"]
            adaptive = g_all[g_all["dt_mode"] == "adaptive"]
            ok = gg[gg["status"] == "ok"]["dt"]
            bad = gg[gg["status"] == "diverged"]["dt"]
            r0 = g_all.iloc[0]
            rows.append(
                {
                    "scene": scene,
                    "axis": "k [m^2/s^2]" if axis == "k" else "resolution",
                    "value": val,
                    "largest stable dt": ok.max() if len(ok) else np.nan,
                    "smallest unstable dt": bad.min() if len(bad) else np.nan,
                    "predicted dt (min of CFL, viscous, force)": r0["predicted_dt"],
                    "adaptive: status, mean dt": "; ".join(
                        f"{a['status']}, {a['dt_mean']:.3g}" for _, a in adaptive.iterrows()
                    ),
                    "detector that fired": "; ".join(
                        sorted(
                            set(
                                re.sub(r"(?<![\w/])[-+]?\d[\d.e+-]*", "#", str(x))
                                for x in gg.loc[gg["status"] == "diverged", "reason"]
                            )
                        )
                    ),
                }
            )
    return pd.DataFrame(rows)


def pareto(df: pd.DataFrame) -> pd.Series:
    """True for the cases no other case beats in both cost and error."""
    ok = df.dropna(subset=["error", "cost_ms_per_sim_s"])
    flags = pd.Series(False, index=df.index)
    for i, r in ok.iterrows():
        dominated = (
            (ok["cost_ms_per_sim_s"] <= r["cost_ms_per_sim_s"])
            & (ok["error"] <= r["error"])
            & ((ok["cost_ms_per_sim_s"] < r["cost_ms_per_sim_s"]) | (ok["error"] < r["error"]))
        )
        flags[i] = not dominated.any()
    return flags


def cheapest(df: pd.DataFrame) -> pd.DataFrame:
    """Per scene and tolerance: the cheapest swept case that meets it and the runner-up;
    where none does, the closest case and how far it is."""
    acc = df[df["sweep"].isin(STUDY_SWEEPS) & (df["status"] == "ok")]
    rows = []
    for scene, key, tol, what in TOLERANCES:
        g = acc[acc["scene"] == scene].copy()
        if g.empty:
            continue
        g["value"] = [metric_value(r, key) for _, r in g.iterrows()]
        g = g.dropna(subset=["value", "cost_ms_per_sim_s"]).sort_values("cost_ms_per_sim_s")
        if g.empty:
            continue
        meet = g[g["value"] <= tol]
        row = {"scene": scene, "metric": what, "tolerance": tol, "cases": len(g), "meeting it": len(meet)}
        if len(meet):
            c = meet.iloc[0]
            row.update(
                {
                    "cheapest meeting it": config_label(c),
                    "its value": c["value"],
                    "its cost ms/sim s": c["cost_ms_per_sim_s"],
                }
            )
            if len(meet) > 1:
                c2 = meet.iloc[1]
                row.update(
                    {
                        "runner-up": config_label(c2),
                        "runner-up value": c2["value"],
                        "runner-up cost ms/sim s": c2["cost_ms_per_sim_s"],
                    }
                )
        else:
            best = g.loc[g["value"].idxmin()]
            row.update(
                {
                    "cheapest meeting it": "none of the swept configurations",
                    "closest": config_label(best),
                    "closest value": best["value"],
                    "closest cost ms/sim s": best["cost_ms_per_sim_s"],
                }
            )
        rows.append(row)
    return pd.DataFrame(rows)


def plot_stability(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from .plots import STYLE, _save

    st = df[df["sweep"] == "stability"]
    paths = []
    for scene, axis, xlabel in (
        ("hydrostatic", "k", "stiffness k [m^2/s^2] (c = sqrt(k))"),
        ("dam-break", "p_resolution", "resolution (particles across a)"),
    ):
        g = st[st["scene"] == scene]
        if g.empty:
            continue
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            fixed, adaptive = g[g["dt_mode"] == "fixed"], g[g["dt_mode"] == "adaptive"]
            for status, marker, color in (
                ("ok", "o", "tab:green"),
                ("diverged", "x", "tab:red"),
                ("crashed", "s", "0.4"),
            ):
                s = fixed[fixed["status"] == status]
                ax.scatter(
                    s[axis],
                    s["dt"],
                    marker=marker,
                    color=color,
                    s=60,
                    label={"ok": "stable", "diverged": "unstable (detector fired)", "crashed": "crashed"}[status],
                )
                a = adaptive[adaptive["status"] == status]
                if len(a):
                    ax.scatter(
                        a[axis],
                        a["dt_mean"],
                        marker="*",
                        color=color,
                        s=160,
                        edgecolor="k",
                        label=f"adaptive dt (mean), {status}",
                    )
            xs = np.array(sorted(set(g[axis])), dtype=float)
            r0 = g.iloc[0]
            hp = lambda r: physics.smoothing_length(r["h"])  # noqa: E731
            if scene == "hydrostatic":
                xx = np.geomspace(xs.min() / 2, xs.max() * 2, 50)
                ax.plot(xx, 0.25 * hp(r0) / np.sqrt(xx), "k--", label="CFL 0.25 h'/c (v = 0), h' = h/2")
                ax.axhline(0.25 * math.sqrt(hp(r0) / 9.81), color="tab:blue", ls=":", label="force 0.25 sqrt(h'/g)")
                ax.axhline(
                    0.125 * hp(r0) ** 2 / (r0["mu"] / r0["rho0"]),
                    color="tab:purple",
                    ls="-.",
                    label="viscous 0.125 h'^2/nu",
                )
                ax.set_xscale("log")
            else:
                by = g.groupby(axis).first()
                ax.plot(
                    by.index, by["predicted_dt"], "k--", marker=".", label="min(CFL, viscous, force), v = sqrt(2 g 2a)"
                )
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("time step dt [s]")
            ax.set_title(f"Stability map: {scene} ({r0['machine']}, {r0['driver']})")
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
            paths.append(_save(fig, out / f"fig_stability_{scene}.png"))
    return paths


def plot_speed_accuracy(df: pd.DataFrame, out: Path, peers: pd.DataFrame | None = None) -> list[Path]:
    """Per scene: every ok case's cost and error, our Pareto front, the tolerance, and
    (``peers``: rows of the peer study) each peer's points, starred.  The cost is each
    run's own wall time per simulated second; a run whose record says the machine was
    loaded while it ran (:func:`_load_status`) is ringed in red and counted in the title,
    and the title says how many records carry no load at all (made before it was
    recorded), so loaded and quiet costs are never mixed unsaid."""
    import matplotlib.pyplot as plt

    from .plots import STYLE, _save

    acc = df[df["sweep"].isin(STUDY_SWEEPS) & (df["status"] == "ok")].dropna(subset=["error"])
    paths = []
    for scene, g in acc.groupby("scene"):
        front = pareto(g)
        every = pd.concat([g, peers[peers["scene"] == scene]]) if peers is not None and not peers.empty else g
        status = every.apply(_load_status, axis=1) if len(every) else pd.Series(dtype=str)
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            loaded = every[status == "loaded"]
            if len(loaded):
                ax.scatter(
                    loaded["cost_ms_per_sim_s"],
                    loaded["error"],
                    s=260,
                    facecolors="none",
                    edgecolors="tab:red",
                    linewidths=1.2,
                    label="cost taken on a loaded machine",
                )
            for (sf, prec, wall, drv), s in g.groupby(["spacing_factor", "precision", "boundary", "driver"]):
                ax.scatter(
                    s["cost_ms_per_sim_s"],
                    s["error"],
                    s=45,
                    marker="o" if wall == "mirror" else "s",
                    label=f"h/dx = {1 / sf:.3g}, {prec}, {wall} walls, {drv}",
                )
            if peers is not None and not peers.empty:
                mine = peers[(peers["scene"] == scene) & (peers["status"] == "ok")].dropna(subset=["error"])
                for peer, s in mine.groupby("driver"):
                    ax.scatter(
                        s["cost_ms_per_sim_s"],
                        s["error"],
                        s=120,
                        marker="*",
                        edgecolors="k",
                        linewidths=0.5,
                        label=f"peer: {peer}",
                    )
            pf = g[front].sort_values("cost_ms_per_sim_s")
            ax.plot(pf["cost_ms_per_sim_s"], pf["error"], "k-", lw=1, label="Pareto front")
            ax.axhline(TOLERANCE[scene], color="0.4", ls="--", label=f"tolerance {TOLERANCE[scene]}")
            ax.axvline(1000.0, color="tab:red", ls=":", label="real time (1 s of wall per simulated s)")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("cost [ms of wall time per simulated second]")
            ax.set_ylabel(f"error: {METRIC[scene]}")
            counts = {k: int((status == k).sum()) for k in ("quiet", "loaded", "load not recorded")}
            ax.set_title(
                f"Speed vs accuracy: {scene} ({g.iloc[0]['machine']})\ncosts: "
                + ", ".join(f"{v} {k}" for k, v in counts.items() if v),
                fontsize=9,
            )
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
            paths.append(_save(fig, out / f"fig_speed_accuracy_{scene}.png"))
    return paths


def _compression(r) -> float:
    """Mean |rho/rho0 - 1| of a case (the hydrostatic metric's extra, or the cube's error)."""
    m = r["metrics"] if isinstance(r["metrics"], dict) else {}
    return m.get("rho_dev_mean", r["error"] if r["scene"] == "thesis-cube" else np.nan)


def stiffness_table(df: pd.DataFrame) -> pd.DataFrame:
    """The stiffness sweep: per scene and k at the fixed dt, compression and stability
    beside the predicted bound (is dt within min(CFL, viscous, force) at this k?)."""
    st = df[df["sweep"] == "stiffness"]
    rows = []
    for _, r in st.sort_values(["scene", "k"]).iterrows():
        rows.append(
            {
                "scene": r["scene"],
                "k [m^2/s^2]": r["k"],
                "c [m/s]": math.sqrt(r["k"]),
                "dt [s]": r["dt"],
                "predicted dt bound [s]": r["predicted_dt"],
                "predicted stable": bool(r["dt"] <= r["predicted_dt"]),
                "measured": r["status"],
                "mean abs(rho/rho0 - 1)": _compression(r) if r["status"] == "ok" else np.nan,
                "detector": r["reason"] if r["status"] != "ok" else "",
            }
        )
    return pd.DataFrame(rows)


def plot_stiffness(df: pd.DataFrame, out: Path) -> list[Path]:
    """Compression against k at the thesis's fixed dt: stiffer is more accurate until the
    run fails; the region the time-step bounds predict unstable is shaded."""
    import matplotlib.pyplot as plt

    from .plots import STYLE, _save

    tab = stiffness_table(df)
    if tab.empty:
        return []
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots()
        for (scene, g), color in zip(tab.groupby("scene"), ("tab:blue", "tab:orange")):
            ok = g[g["measured"] == "ok"]
            ax.plot(ok["k [m^2/s^2]"], ok["mean abs(rho/rho0 - 1)"], "o-", color=color, label=f"{scene}: stable")
            bad = g[g["measured"] != "ok"]
            ymax = np.nanmax(tab["mean abs(rho/rho0 - 1)"]) if ok.size else 1.0
            ax.scatter(
                bad["k [m^2/s^2]"],
                np.full(len(bad), ymax * 2),
                marker="x",
                s=70,
                color=color,
                label=f"{scene}: unstable (detector fired)",
            )
            pred_bad = g[~g["predicted stable"]]["k [m^2/s^2]"]
            if len(pred_bad):
                ax.axvspan(pred_bad.min(), g["k [m^2/s^2]"].max() * 1.5, color=color, alpha=0.08)
                ax.axvline(
                    pred_bad.min(), color=color, ls=":", lw=1, label=f"{scene}: dt above the predicted bound from here"
                )
        ax.axhline(0.01, color="0.3", ls="--", label="1 % compression")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("stiffness k [m^2/s^2] (c = sqrt(k))")
        ax.set_ylabel("mean abs(rho/rho0 - 1)")
        r0 = df[df["sweep"] == "stiffness"].iloc[0]
        ax.set_title(f"Stiffness at the fixed dt = {r0['dt']:g} s ({r0['machine']}, {r0['driver']})")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return [_save(fig, out / "fig_stiffness.png")]


SERIES_AXES = ("p_n", "p_spacing_factor", "p_resolution", "p_dx")


def _series(df, scene):
    """The accuracy cases of a scene's convergence series (numba-parallel, only N, h/dx
    or the resolution swept): in its default configuration (no other parameter given)
    and, for the still tank, on the ladder's foot (``ladder.HYDRO_FOOT``, which the
    sweep pins its other tank cases to, with the thesis's k and dt where the tank is
    deeper than the scene's default stiffness allows for); column ``series``: "default"
    or "foot"."""
    from sph_core.study.ladder import HYDRO_FOOT
    from sph_core.study.sweep import FOOT_STIFFNESS as pinned

    acc = df[(df["sweep"] == "accuracy") & (df["scene"] == scene) & (df["driver"] == "numba-parallel")]
    others = [c for c in acc.columns if c.startswith("p_") and c not in SERIES_AXES]
    default = acc[others].isna().all(axis=1) if others else pd.Series(True, index=acc.index)
    foot = pd.Series(False, index=acc.index)
    if scene == "hydrostatic" and others:
        foot = pd.Series(True, index=acc.index)
        for c in others:
            want = HYDRO_FOOT.get(c[2:])
            if want is not None:
                foot &= acc[c] == want
            elif c[2:] in pinned:
                foot &= acc[c].isna() | (acc[c] == pinned[c[2:]])
            else:
                foot &= acc[c].isna()
    keep = default | foot
    return acc[keep].assign(series=np.where(default[keep], "default", "foot"))


def _dam_break_series(df):
    """The finished default dam-break runs (h/dx = 2) over resolution."""
    acc = _series(df, "dam-break")
    return acc[(acc["spacing_factor"] == 0.5) & acc["p_resolution"].notna() & (acc["status"] == "ok")]


def dam_break_convergence(df: pd.DataFrame) -> pd.DataFrame:
    """Front RMS against the experiment, and against the finest run (the discretisation
    error left), for the default dam break at each resolution."""
    from sph_core.study import validation

    acc = _dam_break_series(df)
    if acc.empty:
        return pd.DataFrame()
    acc = acc.sort_values("p_resolution")
    finest = acc.iloc[-1]
    Tf, Zf = np.array(finest["metrics"]["front"]).T
    ref = validation.martin_moyce()
    ref = ref[ref["T"] <= 3.0]["T"].to_numpy()
    rows = []
    for _, r in acc.iterrows():
        T, Z = np.array(r["metrics"]["front"]).T
        diff = np.interp(ref, T, Z) - np.interp(ref, Tf, Zf)
        rows.append(
            {
                "resolution": int(r["p_resolution"]),
                "N": int(r["n"]),
                "front RMS vs experiment": r["error"],
                f"RMS vs resolution {int(finest['p_resolution'])}": float(np.sqrt(np.mean(diff**2))),
                "cost ms/sim s": r["cost_ms_per_sim_s"],
            }
        )
    return pd.DataFrame(rows)


def hydrostatic_convergence(df: pd.DataFrame) -> pd.DataFrame:
    """Pressure errors of the still tank (per-particle, profile, its bias and gradient
    error) against h/dx and N, on the ladder's foot and in the default model, beside
    the lattice's prediction of the gradient error, 1/S - 1
    (physics.lattice_gradient_sum)."""
    acc = _series(df, "hydrostatic").dropna(subset=["n", "spacing_factor"])
    rows = []
    for _, r in acc.sort_values(["n", "spacing_factor"], ascending=[True, False]).iterrows():
        m = r["metrics"] if isinstance(r["metrics"], dict) else {}
        rows.append(
            {
                "model": r["series"],
                "N": int(r["n"]),
                "h/dx": 1 / r["spacing_factor"],
                "status": r["status"],
                "per-particle error": m.get("particle_error"),
                "profile error": m.get("profile_error"),
                "bias": m.get("pressure_bias"),
                "gradient error": m.get("gradient_error"),
                "predicted gradient error 1/S - 1": m.get("predicted_gradient_error"),
                "mean abs(rho/rho0 - 1)": m.get("rho_dev_mean"),
                "H [m]": m.get("height_m"),
                "cost ms/sim s": r["cost_ms_per_sim_s"],
                "detector": r["reason"] if r["status"] != "ok" else "",
            }
        )
    return pd.DataFrame(rows)


def plot_convergence(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from sph_core.study import validation

    from .plots import STYLE, _save

    paths = []
    acc = _dam_break_series(df)
    if not acc.empty:
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            for _, r in acc.sort_values("p_resolution").iterrows():
                T, Z = np.array(r["metrics"]["front"]).T
                ax.plot(T, Z, label=f"resolution {int(r['p_resolution'])} (N = {r['n']})")
            ref = validation.martin_moyce()
            ax.plot(ref["T"], ref["Z"], "ks", label="Martin & Moyce (1952), Table 2")
            ax.set_xlim(0, 3.3)
            ax.set_xlabel("T = t sqrt(2 g / a)")
            ax.set_ylabel("surge front Z = x / a")
            ax.set_title(f"Dam break: front against the experiment ({acc.iloc[0]['machine']})")
            ax.legend(fontsize=8)
            paths.append(_save(fig, out / "fig_dam_break_fronts.png"))
    tab = hydrostatic_convergence(df)
    if not tab.empty:
        tab = tab[(tab["model"] == "foot") & (tab["N"] == 8000) & (tab["status"] == "ok")]
    if len(tab) > 1:
        with plt.rc_context(STYLE):
            fig, ax = plt.subplots()
            ax.plot(tab["h/dx"], tab["profile error"], "o-", label="profile: pressure RMS / rho0 g H")
            ax.plot(tab["h/dx"], tab["gradient error"].abs(), "s-", label="|gradient error| (measured)")
            ax.plot(tab["h/dx"], tab["predicted gradient error 1/S - 1"], "k--", label="1/S - 1 (lattice prediction)")
            ax.axhline(TOLERANCES[1][2], color="0.4", ls=":", label=f"profile tolerance {TOLERANCES[1][2]:.0%}")
            ax.set_yscale("log")
            ax.set_xlabel("h / dx (kernel radius over particle spacing)")
            ax.set_ylabel("error")
            ax.set_title("Still tank, the ladder's foot (N = 8000): errors against h/dx")
            ax.legend(fontsize=8)
            paths.append(_save(fig, out / "fig_hydrostatic_convergence.png"))
    return paths


def ladder_table(df: pd.DataFrame) -> pd.DataFrame:
    """The ladder sweep, rung by rung: every tolerance metric of the scene, whether it is
    met, the cost, and the reason where a rung failed."""
    lad = df[df["sweep"] == "ladder"]
    rows = []
    for _, r in lad.iterrows():
        row = {
            "scene": r["scene"],
            "rung": r.get("label") or config_label(r),
            "N": r["n"],
            "status": r["status"],
            "cost ms/sim s": r["cost_ms_per_sim_s"],
        }
        for scene, key, tol, _what in TOLERANCES:
            if scene == r["scene"]:
                value = metric_value(r, key) if r["status"] == "ok" else np.nan
                row[f"{key} (<= {tol:g})"] = value
                row[f"{key} met"] = bool(value <= tol) if np.isfinite(value) else False
        if r["status"] != "ok":
            row["reason"] = r["reason"]
        rows.append(row)
    if not rows:
        return pd.DataFrame()
    return pd.DataFrame(rows).sort_values(["scene", "cost ms/sim s"]).reset_index(drop=True)


RUNG_NUMBERS = {"median_ms": "median ms/step", "ratio_to_thesis": "ratio to thesis", "neighbours_mean": "neighbours"}


def rung_costs(path, problems: list | None = None) -> pd.DataFrame:
    """The price of each rung (``make rung-costs``): ms per step at the file's N and the
    ratio to the thesis model, from one run; empty where the file is absent.  A file that
    cannot be read, and a rung whose numbers are not finite numbers >= 0, are named in
    ``problems`` and left out (the file: the whole price table)."""
    path = Path(path)
    problems = [] if problems is None else problems
    if not os.path.exists(path):
        return pd.DataFrame()
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        rungs = doc["rungs"]
        if not isinstance(rungs, list):
            raise TypeError(f"rungs is a {type(rungs).__name__}, not a list")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        why = f"missing key {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        problems.append(f"{path}: corrupt rung costs file ({why}); the price of each rung is left out")
        return pd.DataFrame()
    rows = []
    for i, r in enumerate(rungs):
        name = r.get("rung") if isinstance(r, dict) else None
        if not isinstance(name, str):
            problems.append(f"{path}: rung {i} has no name; left out of the price table")
            continue
        bad = [
            f"{key} {r.get(key)!r}"
            for key in RUNG_NUMBERS
            if isinstance(r.get(key), bool)
            or not isinstance(r.get(key), (int, float))
            or not (math.isfinite(r[key]) and r[key] >= 0)
        ]
        if bad:
            problems.append(
                f"{path}: rung {name!r}: {', '.join(bad)} not a finite number >= 0; left out of the price table"
            )
            continue
        info = r.get("driver_info")
        rows.append(
            {
                "rung": name,
                **{col: r[key] for key, col in RUNG_NUMBERS.items()},
                "arch": info.get("arch") if isinstance(info, dict) else None,
            }
        )
    return pd.DataFrame(rows)


SPHERIC = "spheric-test2"


def _spheric_runs(df: pd.DataFrame, peers: pd.DataFrame | None = None) -> pd.DataFrame:
    """The finished SPHERIC Test 2 cases of the study sweeps that saved their series, and
    of the peer study's (``peers``: its rows, judged by the same probes) after them."""
    parts = []
    for frame, sweeps in ((df, STUDY_SWEEPS), (peers, ("peers",))):
        if frame is None or frame.empty or "scene" not in frame:
            continue
        g = frame[(frame["scene"] == SPHERIC) & (frame["status"] == "ok") & frame["sweep"].isin(sweeps)]
        keep = [isinstance(m, dict) and bool((m.get("series") or {}).get("t")) for m in g["metrics"]]
        parts.append(g[keep])
    return pd.concat(parts) if parts else df.iloc[0:0]


PEER_MARK = " (peer: its own model)"  # what a peer's case label adds to its name


def _case_label(r) -> str:
    """A case's ladder label, or its configuration in words where it has none (NaN); a
    peer's name (its model is its own, not the scene's)."""
    if r.get("sweep") == "peers":
        return f"{r['driver']}{PEER_MARK}"
    label = r.get("label")
    return label if isinstance(label, str) and label else config_label(r)


def peer_rows(tab: pd.DataFrame) -> pd.Series:
    """Which rows of :func:`spheric_table` are the peer study's."""
    return tab["case"].str.endswith(PEER_MARK)


def peer_name(case: str) -> str:
    """A peer row's case label without :data:`PEER_MARK`."""
    return case.removesuffix(PEER_MARK)


def spheric_failed(study: pd.DataFrame | None) -> pd.DataFrame:
    """The peer study's Test 2 runs that did not finish (diverged or crashed)."""
    if study is None or study.empty or "scene" not in study:
        return pd.DataFrame(columns=["driver", "status", "reason", "p_dx"])
    return study[(study["scene"] == SPHERIC) & (study["status"] != "ok")]


def spheric_elsewhere(df: pd.DataFrame | None, tab: pd.DataFrame, case: str, dx: float) -> list[str]:
    """Our Test 2 ``case`` at its other spacings, coarsest first: its worst ratio where
    :func:`spheric_table` (``tab``) judged it, how it ended where it did not finish (a
    sweep record of ``df`` with that label, diverged or crashed, once per spacing)."""
    seen: dict = {}
    mine = tab[(tab["case"] == case) & (tab["dx [m]"] != dx) & ~peer_rows(tab)]
    for _, r in mine.iterrows():
        w = _num(r["worst ratio"])
        seen[float(r["dx [m]"])] = f"worst ratio {w:.3g}, {r['met']} met" if w == w else "not judged"
    if df is not None and not df.empty and {"scene", "status", "sweep"} <= set(df.columns):
        bad = df[(df["scene"] == SPHERIC) & (df["status"] != "ok") & df["sweep"].isin(STUDY_SWEEPS)]
        for _, r in bad.iterrows():
            d = _num(r.get("p_dx"))
            if d == d and d != dx and _case_label(r) == case and d not in seen:
                why = _text(r.get("reason")) or _text(r.get("error_message"))
                seen[d] = f"{r['status']}" + (f" ({why})" if why else "")
    return [f"at dx = {d:g} m {what}" for d, what in sorted(seen.items(), reverse=True)]


def _num(v) -> float:
    """A cell as a float: NaN for a missing or non-numeric value."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _runs(r) -> int:
    """How many runs a row stands for (an ensemble's members): 1 where it does not say."""
    k = _num(r.get("runs"))
    return int(k) if k == k else 1


P1_RISE_PA = 1000.0  # Pa: P1's rise, the first time its offset-free series reaches this


def p1_rise(t, p) -> float:
    """When a P1 series (s, Pa, sensor offset still in) first reaches :data:`P1_RISE_PA`
    once its offset is removed (s; NaN if never)."""
    from sph_core.sim import spheric

    return spheric.arrival_time(t, spheric.remove_offset(t, p), P1_RISE_PA)


def impact_window_table(df: pd.DataFrame) -> pd.DataFrame:
    """SPHERIC Test 2's impact across dx, in the scene's default model: the ladder's
    default rung at each of its resolutions (an ensemble's medians) and the large sweep's
    impact window (:data:`sph_core.study.sweep.IMPACT_WINDOW`, 0 to 0.65 s), each with the
    front's arrival errors at the run's gauge threshold, P1's rise (first at
    :data:`P1_RISE_PA`, from the saved series: to its sampling step), its filtered peak
    and its time error, its impulse over the impact window, and the run's cost (wall s
    per simulated s)."""
    from sph_core.sim import spheric
    from sph_core.study import ladder
    from sph_core.study.sweep import IMPACT_WINDOW

    if df.empty or "scene" not in df:
        return pd.DataFrame()
    ok = df[(df["scene"] == SPHERIC) & (df["status"] == "ok")]
    runs = ok[
        ((ok["sweep"] == "ladder") & (ok["label"] == ladder.SPHERIC_DEFAULT_RUNG))
        | ((ok["sweep"] == "large") & (ok["label"] == IMPACT_WINDOW["label"]))
    ]
    exp = spheric.experiment_pressures()
    exp_rise = p1_rise(exp["t"], exp["P1"])
    rows = []
    for _, r in runs.sort_values("p_dx", ascending=False).iterrows():
        m = r["metrics"] if isinstance(r["metrics"], dict) else {}
        gauges, p1 = m.get("gauges") or {}, (m.get("probes") or {}).get("P1") or {}
        series = m.get("series") or {}
        rise = math.nan
        if series.get("t") and series.get("fluid@P1"):
            p = np.nan_to_num(np.asarray(series["fluid@P1"], dtype=float), nan=0.0)
            try:
                rise = p1_rise(np.asarray(series["t"], dtype=float), p) - exp_rise
            except ValueError:
                pass
        rows.append(
            {
                "dx [m]": r.get("p_dx"),
                "run": "impact window" if r["sweep"] == "large" else "ladder",
                "runs": _runs(r),
                "fluid particles": int(r["n"]),
                "simulated [s]": r.get("t_sim"),
                "arrival threshold [m]": m.get("arrival_threshold_m"),
                **{
                    f"arrival x={x:g} [s]": (gauges.get(f"{x:g}") or {}).get("arrival_s")
                    for x in spheric.ARRIVAL_GAUGES
                },
                "P1 rise [s]": rise,
                "P1 peak ratio": p1.get("peak_ratio"),
                "P1 peak time [s]": p1.get("peak_time_s"),
                "P1 impulse ratio": p1.get("impulse_ratio"),
                "wall s per simulated s": _num(r.get("cost_ms_per_sim_s")) / 1e3,
            }
        )
    return pd.DataFrame(rows)


def spheric_table(df: pd.DataFrame, peers: pd.DataFrame | None = None) -> pd.DataFrame:
    """SPHERIC Test 2, case by case (ours and, with ``peers``, the peer study's): each of
    its ten metrics over its tolerance (<= 1: met), the metrics themselves (height RMS per
    gauge, arrival errors at the run's gauge threshold, P1's filtered peak ratio, time
    error, plateau and impulse ratios), for an ensemble its medians, its runs and the
    metrics its runs do not resolve (their range wider than the tolerance), the particles
    and the cost (wall ms per simulated second, and :func:`spheric_speed`)."""
    rows = []
    for _, r in _spheric_runs(df, peers).iterrows():
        m = r["metrics"]
        p1 = (m.get("probes") or {}).get("P1") or {}
        walls = f"{int(r.get('n_wall') or 0):,}"
        if r.get("sweep") == "peers":  # SPlisHSPlasH's walls are volume maps; PySPH's, its own particles
            walls = f"{walls} (theirs)" if r.get("n_wall") else "theirs"
        ens = m.get("ensemble") or {}
        row = {
            "case": _case_label(r),
            "dx [m]": r.get("p_dx"),
            "runs": _runs(r),
            "fluid + wall particles": f"{int(r['n']):,} + {walls}",
            "met": f"{m.get('met_count')} of {m.get('tolerance_count')}",
            "worst ratio": m.get("worst_ratio"),
            "not resolved at this dx": "; ".join(
                t for t in (", ".join(ens.get("unresolved") or []), _text(r.get("ensemble_note"))) if t
            ),
            "not computed": ", ".join(k for k, v in (m.get("tolerance_ratios") or {}).items() if v != v),
            "arrival threshold [m]": m.get("arrival_threshold_m"),
        }
        for x, g in (m.get("gauges") or {}).items():
            row[f"height RMS x={x} [m]"] = g.get("height_rms_m")
            if "arrival_s" in g:
                row[f"arrival x={x} [s]"] = g.get("arrival_s")
        row.update(
            {
                "P1 peak ratio": p1.get("peak_ratio"),
                "P1 peak time [s]": p1.get("peak_time_s"),
                "P1 plateau ratio": p1.get("plateau_ratio"),
                "P1 impulse ratio": p1.get("impulse_ratio"),
                "cost ms/sim s": r["cost_ms_per_sim_s"],
                "load": _load_status(r),
                **spheric_speed(r),
            }
        )
        rows.append(row)
    if not rows:
        return pd.DataFrame()
    return pd.DataFrame(rows).sort_values("cost ms/sim s").reset_index(drop=True)


def spheric_misses(df: pd.DataFrame, peers: pd.DataFrame | None = None) -> dict:
    """Which Test 2 tolerances every code misses and which only ours do: per judged metric
    (:func:`sph_core.sim.spheric.judged_keys`) ``shared`` where our best judged case (the
    lowest worst ratio; an ensemble judged on its medians) and every peer's judged run
    miss it, ``ours`` where ours misses it and some peer meets it, ``theirs`` where ours
    meets it and some peer misses it.  Each key's list is ordered as the judge's; empty
    lists where there is no judged case of ours or no judged peer run."""
    from sph_core.sim import spheric

    out = {"shared": [], "ours": [], "theirs": [], "ours_case": None, "peers": []}
    runs = _spheric_runs(df, peers)
    if runs.empty:
        return out
    worst = pd.to_numeric(pd.Series([m.get("worst_ratio") for m in runs["metrics"]], index=runs.index))
    judged = runs[worst.notna()]
    is_peer = judged["sweep"] == "peers"
    ours, theirs = judged[~is_peer], judged[is_peer]
    if ours.empty or theirs.empty:
        return out
    best = ours.loc[worst[ours.index].idxmin()]
    out["ours_case"] = f"{_case_label(best)} at dx {best.get('p_dx'):g}"
    out["peers"] = [f"{r['driver']} at dx {r.get('p_dx'):g}" for _, r in theirs.iterrows()]
    for key in spheric.judged_keys():
        if key not in best["metrics"]["met"] or any(key not in m["met"] for m in theirs["metrics"]):
            continue  # a record of an older judge, without this metric: not told apart
        mine = bool(best["metrics"]["met"][key])
        others = [bool(m["met"][key]) for m in theirs["metrics"]]
        if not mine and not any(others):
            out["shared"].append(key)
        elif not mine:
            out["ours"].append(key)
        elif not all(others):
            out["theirs"].append(key)
    return out


def _load_status(r) -> str:
    """How busy the machine was while a case ran (:func:`sph_core.machine.loadcheck.status`:
    "quiet", "loaded", or "load not recorded" for records made before it was)."""
    from sph_core.machine import loadcheck

    load = r.get("load")
    return loadcheck.status(load if isinstance(load, dict) else None)


def spheric_speed(r) -> dict:
    """A Test 2 run's speed: its threads, wall ms per step (every particle stepped, walls
    included), wall seconds per simulated second (1: real time) and fluid particle-steps
    per second, from the record's cost, simulated time and steps."""
    steps, t_sim, cost = r.get("steps"), r.get("t_sim"), r.get("cost_ms_per_sim_s")
    ms = cost * t_sim / steps if all(isinstance(v, (int, float)) and v > 0 for v in (steps, t_sim, cost)) else math.nan
    threads = r.get("threads")
    return {
        "threads": int(threads) if isinstance(threads, (int, float)) and threads == threads else None,
        "ms/step": ms,
        "wall s per sim s": cost / 1e3 if isinstance(cost, (int, float)) else math.nan,
        "fluid particle-steps/s": r["n"] / (ms / 1e3) if ms == ms and ms > 0 else math.nan,
    }


# the Test 2 series figure: the runs that met or nearly met the tolerances, i.e. within
# this factor of the lowest worst ratio, at most SERIES_MOST of them (the rest are in the table)
SERIES_NEAR = 3.0
SERIES_MOST = 6


def near_runs(runs: pd.DataFrame, near: float = SERIES_NEAR, most: int = SERIES_MOST) -> pd.DataFrame:
    """Of judged Test 2 runs, those whose worst ratio is within ``near`` times the lowest,
    lowest first, at most ``most``; every run where none was judged (too short to judge)."""
    worst = pd.to_numeric(pd.Series([m.get("worst_ratio") for m in runs["metrics"]], index=runs.index))
    if worst.notna().sum() == 0:
        return runs
    keep = worst[worst <= near * worst.min()].sort_values().index[:most]
    return runs.loc[keep]


def plot_spheric_series(df: pd.DataFrame, out: Path, peers: pd.DataFrame | None = None) -> list[Path]:
    """The four water heights and the four front pressures of the Test 2 runs that met or
    nearly met the tolerances (:func:`near_runs`; the peers' of ``peers`` dashed; an
    ensemble by its median member) against the experiment (Kleefsman et al. 2005) and,
    at each gauge the ideal dam break reaches before any reflection can
    (:func:`sph_core.sim.spheric.ritter_valid_until`), Ritter's depth; each pressure series
    offset-free and through the metric's 5 ms centred moving average, the experiment's too."""
    import matplotlib.pyplot as plt

    from sph_core.sim import spheric

    from .plots import STYLE, _save

    runs = _spheric_runs(df, peers)
    if runs.empty:
        return []
    runs = near_runs(runs)
    heights, pressures = spheric.experiment_heights(), spheric.experiment_pressures()
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 4, figsize=(16, 7), sharex=True)
        for j, x in enumerate(spheric.GAUGES_X):
            ax = axes[0, j]
            ax.plot(heights["t"], heights[x], "k-", lw=1.2, label="experiment")
            until = spheric.ritter_valid_until(x)
            if until > 0:  # the ideal dam break where no reflection can have reached the gauge
                tr = np.linspace(1e-3, until, 200)
                ax.plot(tr, spheric.ritter_depth(x, tr), ":", color="0.35", lw=1.4, label="ideal dam break (Ritter)")
            ax.set_title(f"height at x = {x} m")
            ax.set_ylabel("m")
        tf, pe = {}, {}
        for j, name in enumerate(spheric.PROBES):
            te, ye = spheric.moving_average(pressures["t"], spheric.remove_offset(pressures["t"], pressures[name]))
            tf[name], pe[name] = te, ye
            axes[1, j].plot(te, ye / 1e3, "k-", lw=1.2, label="experiment")
            axes[1, j].set_title(f"{name} (fluid probe, 5 ms average)")
            axes[1, j].set_ylabel("kPa")
            axes[1, j].set_xlabel("t [s]")
        for _, r in runs.iterrows():
            s = r["metrics"]["series"]
            worst = r["metrics"].get("worst_ratio")
            label = f"{_case_label(r)[:40]}, dx {r.get('p_dx'):g}" + (f" ({worst:.3g})" if worst is not None else "")
            style = "--" if r.get("sweep") == "peers" else "-"
            t = np.asarray(s["t"])
            for j, x in enumerate(spheric.GAUGES_X):
                axes[0, j].plot(t, s[spheric.column("height", x)], style, lw=0.9, label=label)
            for j, name in enumerate(spheric.PROBES):
                y = np.asarray(s[spheric.column("fluid", name)])
                before = t <= spheric.OFFSET_WINDOW_S[1]
                axes[1, j].plot(t, (y - (y[before].mean() if before.any() else 0.0)) / 1e3, style, lw=0.9)
        for ax in axes.ravel():
            ax.set_xlim(0, 2.5)
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(
            f"SPHERIC Test 2 against the MARIN experiment ({runs.iloc[0]['machine']}): the runs within "
            f"{SERIES_NEAR:g}x of the lowest worst ratio (in brackets)"
        )
        fig.tight_layout()
        return [_save(fig, out / "fig_spheric_series.png")]


def plot_spheric_snapshots(df: pd.DataFrame, out: Path) -> list[Path]:
    """Side views of the fluid at the Probes' snapshot times (0.4, 0.6 and 1.0 s) coloured
    by pressure, the tank and the box outlined, for the Test 2 case with the lowest worst
    ratio (the first finished one where none was judged whole)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from sph_core.sim import spheric

    from .plots import STYLE, _save

    runs = _spheric_runs(df)
    runs = runs[[bool(m.get("snapshots")) for m in runs["metrics"]]]
    if runs.empty:
        return []
    worst = pd.to_numeric(pd.Series([m.get("worst_ratio") for m in runs["metrics"]], index=runs.index))
    best = runs.loc[worst.idxmin()] if worst.notna().any() else runs.iloc[0]
    views = best["metrics"]["snapshots"]
    (bx0, _, _), (bx1, _, bz1) = spheric.BOX
    length, _, height = spheric.TANK
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(views), 1, figsize=(11, 2.6 * len(views)), squeeze=False)
        top = max(max((v for row in view["p"] for v in row if v is not None), default=0.0) for view in views)
        for ax, view in zip(axes[:, 0], views):
            p = np.array([[np.nan if v is None else v for v in row] for row in view["p"]], dtype=float)
            mesh = ax.pcolormesh(view["x_edges"], view["y_edges"], p.T / 1e3, vmin=0, vmax=max(top, 1.0) / 1e3)
            ax.add_patch(Rectangle((0, 0), length, height, fill=False, color="k", lw=1))
            ax.add_patch(Rectangle((bx0, 0), bx1 - bx0, bz1, color="0.4"))
            ax.set_aspect("equal")
            ax.set_xlim(-0.02, length + 0.02)
            ax.set_ylim(-0.02, 0.7)
            ax.set_title(f"t = {view['t']:.3f} s", fontsize=9)
            ax.set_ylabel("y [m]")
            fig.colorbar(mesh, ax=ax, label="mean p [kPa]", fraction=0.03)
        axes[-1, 0].set_xlabel("x along the tank [m] (mean pressure across the width)")
        label = _case_label(best)
        fig.suptitle(f"SPHERIC Test 2, side view: {label} (dx = {best.get('p_dx')} m)", fontsize=10)
        fig.tight_layout()
        return [_save(fig, out / "fig_spheric_snapshots.png")]
