"""``python -m analysis.report``: asv results -> ``reports/`` (README.md, PNG figures, CSV tables).

Generated from stored results only; it never simulates.  Full-protocol runs
(500 steps, first 50 dropped) make the tables; shortened runs are named in the
report and, for a machine without any full-protocol run, shown under a
warning that they are not comparable with the thesis.  Runs of the GPU drivers
on a CPU (Taichi's CPU backend, a software Vulkan device) are labelled so and
never enter a GPU speedup.  Runs taken under load (``sph_core.machine.loadcheck``'s rule on
the load their records hold) are named under "Problems found" and left out of every
table and of the summary that opens the page (``analysis.summary``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
from pathlib import Path

import pandas as pd

from sph_core import safeio
from sph_core.bench.floor import SCENES as FLOOR_SCENES
from sph_core.machine import loadcheck
from sph_core.machine.devices import is_software_label

from . import accuracy, peers, plots, published, summary, tables
from .load import load_results, record_hardware, spheric_benchmarks

TITLE = "# sphbench report"


class ReportError(Exception):
    """The report cannot be made at all (bad --results or --out): one line, exit 2."""


def _guard(problems: list, what: str, fn, *args, default=None):
    """``fn(*args)``; a part of the report that fails on the data it is given is named
    under "Problems found" and left out, and the rest is still written.  Failures to
    write (OSError) still stop the report: it is then not swapped in."""
    try:
        return fn(*args)
    except (OSError, MemoryError):
        raise
    except Exception as exc:  # noqa: BLE001 - any data the report cannot use
        text = " ".join(str(exc).split())
        problems.append(f"report: {what} failed on these results ({type(exc).__name__}: {text}); left out")
        return default


MISSING = "–"  # the cell of a value a row does not have (never "nan" or "None")


def _sweep_table(title: str, table, csv, sweep: str, intro: str, note: str, figures=()) -> list[str]:
    """A report section of one sweep's table: ``title``, then ``intro``, the table (written
    to ``csv`` too; its missing cells explained by ``note``) and ``figures``; where the
    table is empty, that the ``sweep`` sweep has no records and how to make them."""
    lines = [f"### {title}", ""]
    if table.empty:
        return lines + [f"No {sweep} sweep records: run `make sweep`.", ""]
    table.to_csv(csv, index=False)
    lines += [intro, "", _md(table, ".3g", note=note), ""]
    return lines + ([f"![{f.stem}]({f.name})" for f in figures] + [""] if len(figures) else [])


def _md(df: pd.DataFrame, floatfmt=".2f", note: str | None = None) -> str:
    """A markdown table: a missing value (NaN, None) is a dash, with ``note`` (why the
    cells are empty) in a line below the table; a plain 0, 1, ... index is left out."""
    if df is None or df.empty:
        return "_(no data)_"
    esc = lambda v: v.replace("|", "\\|") if isinstance(v, str) else v  # noqa: E731
    df = df.rename(columns=lambda c: esc(str(c)))
    df = df.apply(lambda col: col.map(esc) if not pd.api.types.is_numeric_dtype(col) else col)
    missing = df.isna()
    if missing.to_numpy().any():  # None, not NaN, is what tabulate prints as missingval
        df = df.astype(object).where(~missing, None)
    plain = isinstance(df.index, pd.RangeIndex) and df.index.name is None
    text = df.to_markdown(floatfmt=floatfmt, missingval=MISSING, index=not plain)
    if missing.to_numpy().any():
        text += f"\n\n_{MISSING}: {note or 'no value for that row (not applicable, or not measured)'}._"
    return text


NOT_RUN = "no run of that driver at that N in these runs (not run, skipped, failed, or taken under load)"


def _csv(out: Path, name: str, extra: str = "") -> str:
    """A link to a CSV the report wrote beside README.md (the full table), "" where it
    wrote none; ``extra``: what the CSV has that the table shown lacks."""
    return f"Full table{extra}: [`{name}`]({name})." if (out / name).exists() else ""


def _compact(table: pd.DataFrame) -> pd.DataFrame:
    """'mean [min, max]' per driver: the thesis's layout, readable in markdown."""
    out = pd.DataFrame(index=table.index)
    for col in table.columns:
        if col.endswith(" mean ms"):
            name = col[: -len(" mean ms")]
            mean, lo, hi = table[col], table[f"{name} min ms"], table[f"{name} max ms"]
            out[f"{name} ms"] = [
                f"{m:.2f} [{a:.2f}, {b:.2f}]" if pd.notna(m) else None for m, a, b in zip(mean, lo, hi)
            ]
    return out


def _arch_note(sel: pd.DataFrame) -> str:
    gpu = sel[sel["kind"] == "gpu"]
    if gpu.empty:
        return ""
    oncpu = tables.gpu_code_on_cpu_rows(gpu)
    if oncpu.empty:
        return ""
    labels = sorted(set(oncpu["arch"].dropna()))
    archs = ", ".join(f"`{a}`" for a in labels)
    if all(a.startswith(("taichi/x64", "taichi/arm64")) for a in labels):
        what = "Taichi's CPU backend"
    elif all(is_software_label(a) for a in labels):
        what = "a software Vulkan device, i.e. the CPU,"
    else:
        what = "the CPU (Taichi's CPU backend or a device that is not a GPU)"
    if not gpu["is_gpu"].any():
        return (
            f"\n**No GPU ran here.** The GPU drivers ran on {what} ({archs}) of the machine in "
            "the title: these are CPU timings of the GPU code path, not GPU results, and no "
            "GPU speedup is computed from them.\n"
        )
    return f"\nSome GPU-driver runs ran on {what} ({archs}): they are labelled so and kept out of the GPU speedups.\n"


def accuracy_section(
    sweeps: Path | None,
    out: Path,
    problems: list,
    peer_study: pd.DataFrame | None = None,
    results: Path | None = None,
) -> list[str]:
    """The accuracy and stability study, from the sweep records (``python -m sph_core.study.sweep``);
    ``peer_study``: the peers' points for the speed-accuracy charts; ``results``: the asv
    results, for Test 2's protocol runs."""
    lines = ["## Accuracy and stability", ""]
    if sweeps is None:
        return lines + ["No sweep folder given (`--sweeps`): no accuracy section.", ""]
    df, bad = accuracy.load_sweeps(sweeps)
    problems.extend(bad)
    if df.empty:
        return lines + [
            f'No usable sweep records in `{sweeps}`: run `make sweep` (see "Problems found" below for what was there).',
            "",
        ]
    return lines + _guard(
        problems,
        "the accuracy section",
        _accuracy_body,
        df,
        sweeps,
        out,
        problems,
        peer_study,
        results,
        default=['_(left out: see "Problems found")_', ""],
    )


def _accuracy_body(df, sweeps, out, problems, peer_study=None, results=None) -> list[str]:
    lines = []
    machine = ", ".join(sorted(set(map(str, df["machine"].dropna()))))
    cpu = next(iter(df["cpu"].dropna()), "not recorded")
    lines += [
        f"From {len(df)} sweep cases in `{sweeps}` (machine {machine or 'not recorded'}, CPU {cpu}, "
        f"driver {', '.join(sorted(set(df['driver'])))}). Each case is one run with its own "
        "record (scene, driver, hardware, status). Unstable = a detector fired: non-finite "
        "values, a particle outside the box, speed above 5 max(c, sqrt(2 g H_box)), "
        "max rho/rho0 > 3, mean rho/rho0 > 1.5, more than 20 % of particles within 0.25 "
        "spacing of a neighbour, (still water) kinetic energy growing 10x after settling "
        "and above 1 % of the column's potential energy, or (zero gravity, no wall "
        "contact) a change of the total momentum.",
        "",
    ]
    figs = _guard(problems, "the stability maps", accuracy.plot_stability, df, out, default=[]) + _guard(
        problems, "the speed-accuracy charts", accuracy.plot_speed_accuracy, df, out, peer_study, default=[]
    )
    stiff_figs = _guard(problems, "the stiffness chart", accuracy.plot_stiffness, df, out, default=[])
    conv_figs = _guard(problems, "the convergence charts", accuracy.plot_convergence, df, out, default=[])
    st = _guard(problems, "the stability table", accuracy.stability_table, df, default=pd.DataFrame())
    lines += _sweep_table(
        "Stability boundary: found against predicted",
        st.fillna({"detector that fired": "", "adaptive: status, mean dt": ""}) if not st.empty else st,
        out / "stability.csv",
        "stability",
        "Predicted: the smallest of the CFL (0.25 h'/(c + v_max)), viscous (0.125 h'^2/nu) "
        "and force (0.25 sqrt(h'/a_max), a_max = g) bounds of Monaghan (1992) and Morris et al. "
        "(1997), with Müller's support radius h mapped to their smoothing length h' = h/2.",
        "none of the time steps swept there was stable (largest stable dt) or unstable (smallest unstable dt)",
    )
    stiff = _guard(problems, "the stiffness table", accuracy.stiffness_table, df, default=pd.DataFrame())
    lines += _sweep_table(
        "Stiffness at the thesis's fixed time step",
        stiff,
        out / "stiffness.csv",
        "stiffness",
        "With p = k (rho - rho0) the sound speed is c = sqrt(k): compression falls as "
        "g H / k (still water) or (v/c)^2 (flow), so 1 % needs k ~ 100 g H or 100 v^2, "
        "while the CFL bound at a fixed dt caps c. Measured at dt = 0.005 s:",
        "the run diverged, so there is no compression to measure (the detector says why)",
        figures=stiff_figs,
    )
    db = _guard(problems, "the dam-break convergence table", accuracy.dam_break_convergence, df, default=pd.DataFrame())
    hs = _guard(
        problems, "the hydrostatic convergence table", accuracy.hydrostatic_convergence, df, default=pd.DataFrame()
    )
    lines += ["### Convergence", ""]
    for name, table in (("dam_break_convergence", db), ("hydrostatic_convergence", hs)):
        if not table.empty:
            table.to_csv(out / f"{name}.csv", index=False)
    if db.empty and hs.empty:
        lines += ["No accuracy sweep records of the default dam break or still tank: run `make sweep`.", ""]
    else:
        lines += [
            "Dam break (default configuration: h/dx = 2, clamped EOS, mirror walls, adaptive "
            "dt, f32): the error against the experiment beside the distance to the finest "
            "run, i.e. the discretisation error that resolution still removes.",
            "",
            _md(db, ".3g"),
            "",
            "Still tank: the pressure errors against h/dx and N, on the ladder's foot "
            "(summation density, Müller kernel, mirror walls, gravity ramp) and in the "
            "scene's default model. The symmetric SPH pressure term sees a fraction S of a "
            "linear pressure field's gradient on the lattice "
            "(`physics.lattice_gradient_sum`), so still water settles with a gradient "
            "rho0 g / S: a gradient error 1/S - 1 that more particles (N) do not change and "
            "a wider kernel (h/dx) does. At a fixed h more particles make a deeper tank: on "
            "the foot (the thesis's k = 10^4 and dt = 5 ms at every N) the compression g H / k "
            "grows with N; the default model's k follows the depth (`scenes.HYDROSTATIC_LAYERS`: "
            "proportional to the layers beyond 10, dt as 1 / sqrt(k)), so its g H / k stays "
            "that of N = 1,000.",
            "",
            _md(
                hs[[c for c in HS_COLUMNS if c in hs]].fillna({"detector": ""}) if not hs.empty else hs,
                ".3g",
                note="the run diverged, so it has no error (the detector says why)",
            ),
            "",
            _csv(out, "hydrostatic_convergence.csv", " (with bias, compression and tank height)"),
            "",
        ]
        lines += [f"![{f.stem}]({f.name})" for f in conv_figs] + [""]
    ch = _guard(problems, "the cheapest-configuration table", accuracy.cheapest, df, default=pd.DataFrame())
    if not ch.empty:
        ch.to_csv(out / "cheapest.csv", index=False)
    lines += [
        "### The cheapest configuration that meets each tolerance",
        "",
        "Over every accuracy and ladder case of the scene; the tolerances: "
        + "; ".join(
            f"{scene} {summary.METRIC_WORDS.get(key, key)} ({what}) <= {tol:g}"
            for scene, key, tol, what in accuracy.TOLERANCES
        )
        + ".",
        "",
        _md(
            _cheapest_inline(ch),
            ".3g",
            note="the tolerance is met, so there is no closest case, or none is, so there is no cheapest",
        ),
        "",
        _csv(out, "cheapest.csv", " (with the runner-up of each)"),
        "",
    ]
    lines += _guard(
        problems, "the SPHERIC Test 2 section", _spheric, df, out, problems, peer_study, results, default=[]
    )
    lines += _guard(problems, "the ladder table", _ladder, df, out, sweeps, problems, default=[])
    lines += _guard(problems, "the speed-accuracy table", _speed_accuracy, df, out, default=[])
    lines += [f"![{f.stem}]({f.name})" for f in figs] + [""]
    return lines


# the still-tank convergence table's columns in the report (every column: its CSV)
HS_COLUMNS = (
    "model",
    "N",
    "h/dx",
    "status",
    "per-particle error",
    "profile error",
    "gradient error",
    "predicted gradient error 1/S - 1",
    "cost ms/sim s",
    "detector",
)


def _cheapest_inline(ch: pd.DataFrame) -> pd.DataFrame:
    """The cheapest-configuration table less its runner-up columns (in its CSV), each
    metric by its short name."""
    if ch.empty:
        return ch
    words = {what: summary.METRIC_WORDS.get(key, key) for _s, key, _t, what in accuracy.TOLERANCES}
    out = ch.assign(metric=ch["metric"].map(lambda w: words.get(w, w)))
    return out[[c for c in out.columns if not c.startswith("runner-up")]]


def _ladder_inline(lad: pd.DataFrame) -> pd.DataFrame:
    """The ladder table with one "meets every tolerance" column for its per-metric ones."""
    met = [c for c in lad.columns if c.endswith(" met")]
    out = lad.drop(columns=met)
    out.insert(
        list(out.columns).index("cost ms/sim s") + 1,
        "meets every tolerance",
        ["yes" if all(bool(r[c]) for c in met if pd.notna(r[c])) else "no" for _, r in lad.iterrows()],
    )
    return out.fillna({"reason": ""}) if "reason" in out else out


def _spheric(df, out, problems, peer_study=None, results=None) -> list[str]:
    """SPHERIC Test 2: every finished case's ten metrics against their tolerances (the
    peers' too; an ensemble's medians, its metric-by-metric spread in its own table), its
    heights and pressures against the experiment and the ideal dam break, and its speed
    beside the published GPU anchors."""
    from sph_core.sim import spheric

    tab = accuracy.spheric_table(df, peer_study)
    if tab.empty:
        return []
    tab.to_csv(out / "spheric_test2.csv", index=False)
    ens = accuracy.ensemble_table(df[df["scene"] == accuracy.SPHERIC]) if "scene" in df else pd.DataFrame()
    ensemble_lines = []
    if not ens.empty:
        ens.to_csv(out / "spheric_test2_ensembles.csv", index=False)
        unresolved = ens[~ens["resolved"]]
        ensemble_lines = [
            "The ensembles, metric by metric: each case's K runs differ only by their initial positions "
            f"(jittered by {_jitter_words()}), so their spread is the flow's sensitivity, not the model's "
            "error. A metric is judged on its median; where its runs spread wider than its tolerance it is "
            f"not resolved at that dx ({len(unresolved)} of {len(ens)} case-metrics here).",
            "",
            _md(ens, ".3g"),
            "",
            _csv(out, "spheric_test2_ensembles.csv"),
            "",
        ]
    thresholds = tab.dropna(subset=["arrival threshold [m]"]).drop_duplicates("dx [m]")
    at = ", ".join(f"{100 * r['arrival threshold [m]']:.2g} cm at dx {r['dx [m]']:g}" for _, r in thresholds.iterrows())
    figs = _guard(problems, "the SPHERIC Test 2 series", accuracy.plot_spheric_series, df, out, peer_study, default=[])
    figs += _guard(problems, "the SPHERIC Test 2 side views", accuracy.plot_spheric_snapshots, df, out, default=[])
    return [
        "### SPHERIC Test 2: the MARIN dam break against the experiment",
        "",
        "Kleefsman et al. (2005): the column collapses onto a box; four gauges and the box's "
        "front probes against the measured series (`docs/accuracy.md`). The tolerances: height "
        "RMS <= 0.03 m at x = 0.992 and 2.638, <= 0.05 m at 0.496 and 1.488; arrivals within "
        "0.03 s; P1's 5 ms-filtered peak within 25 % and 0.02 s, its 0.6-1.0 s plateau within "
        f"20 %, its impulse over {spheric.IMPULSE_S[0]:g}-{spheric.IMPULSE_S[1]:g} s within 20 %. "
        "An arrival is judged on both series at one height the run's gauge can read: 1 cm or the "
        "gauge's floor (the thinnest still layer it reads within 20 %), the larger"
        + (f" ({at})" if at else "")
        + ". Walls and box are particles, DBC (integrated density) or Adami's (pressure "
        "extrapolated from the fluid), as each row's model says; they count in the cost "
        "(every particle is stepped). Worst ratio = the worst metric over its tolerance (<= 1: all met); "
        "a case of several runs (an ensemble) is judged on its medians.",
        "",
        _md(tab, ".3g", note="the metric could not be computed"),
        "",
        _csv(out, "spheric_test2.csv"),
        "",
        *ensemble_lines,
        *_guard(problems, "the Test 2 impact window across dx", _impact_window, df, out, default=[]),
        *_guard(problems, "the peers' own Test 2 geometry", _peer_geometry, peer_study, default=[]),
        *_guard(problems, "the SPHERIC Test 2 misses", _spheric_misses, tab, default=[]),
        *_guard(problems, "the SPHERIC Test 2 speed table", _spheric_speed, tab, peer_study, results, default=[]),
        *[f"![{f.stem}]({f.name})" for f in figs],
        "",
    ]


def _impact_window(df: pd.DataFrame, out: Path) -> list[str]:
    """Test 2's impact across dx in the scene's default model (:func:`accuracy.impact_window_table`)."""
    tab = accuracy.impact_window_table(df)
    if tab.empty:
        return []
    tab.to_csv(out / "spheric_test2_impact.csv", index=False)
    return [
        "The impact across dx, in the scene's default model: the ladder's default rung at each of its "
        "resolutions (an ensemble's medians) and the impact window, 0 to 0.65 s, at the finest dx "
        "(`make sweep-large`'s `impact window, default`, where it has run). Arrival and time errors are the "
        "run's minus the experiment's (late is positive); P1's rise is the first time its offset-free "
        f"series reaches {accuracy.P1_RISE_PA / 1e3:g} kPa (the experiment's at "
        f"{_p1_rise_experiment():.3f} s), read from the saved series; the ratios are to the experiment's.",
        "",
        _md(tab, ".3g", note="the run did not reach it, or its probe never read"),
        "",
        _csv(out, "spheric_test2_impact.csv"),
        "",
    ]


def _p1_rise_experiment() -> float:
    from sph_core.sim import spheric

    exp = spheric.experiment_pressures()
    return accuracy.p1_rise(exp["t"], exp["P1"])


def _peer_geometry(peer_study: pd.DataFrame | None) -> list[str]:
    """For each peer that ran its own Test 2 (its ``peer_geometry``): where its geometry
    parts from the experiment's, in numbers."""
    if peer_study is None or peer_study.empty or "peer_geometry" not in peer_study:
        return []
    lines = []
    rows = peer_study[(peer_study["scene"] == accuracy.SPHERIC) & peer_study["peer_geometry"].map(bool)]
    for _, r in rows.drop_duplicates(["driver", "p_dx"]).iterrows():
        g = r["peer_geometry"]
        lines.append(
            f"{r['driver']} at dx {r['p_dx']:g} m runs its own case, so our probes read its geometry: its box "
            f"face toward the water at x = {g['box_face_x']:.4f} m, {100 * abs(g['box_face_offset_m']):.2f} cm "
            f"{'upstream' if g['box_face_offset_m'] < 0 else 'downstream'} of the experiment's (our P1-P4 "
            f"stand on its face), its box {g['box_width_m']:.3f} m wide (the experiment's "
            f"{g['experiment_box_width_m']:.3f}); its water {g['fluid_volume_m3']:.4f} m^3 against "
            f"{g['experiment_volume_m3']:.4f} ({100 * (g['fluid_volume_m3'] / g['experiment_volume_m3'] - 1):+.1f} %), "
            f"its front at x = {g['fluid_front_x']:.3f} m (1.992), {g['fluid_depth_m']:.3f} m deep (0.55) and "
            f"{g['fluid_width_m']:.3f} m across (1.0), as the cells of dx around its particles; its kernel's "
            f"support radius {g['support_radius_m']:.3f} m (our gauges read it with ours)."
        )
    return [*lines, ""] if lines else []


def _jitter_words() -> str:
    from sph_core.study import ladder

    return f"{ladder.SPHERIC_JITTER:g} of the spacing, seeds 1..K"


def _spheric_misses(tab: pd.DataFrame) -> list[str]:
    """What the Test 2 runs above miss, across all of them: the arrival errors (signed:
    late is positive) at each judged gauge, P1's filtered peak ratio and its plateau."""
    from sph_core.sim import spheric

    tol = spheric.TOLERANCES
    parts, shared, judged = [], True, 0
    for x in spheric.ARRIVAL_GAUGES:
        a = pd.to_numeric(tab.get(f"arrival x={x:g} [s]", pd.Series(dtype=float)), errors="coerce").dropna()
        if len(a):
            side = "late" if (a > 0).all() else "early" if (a < 0).all() else "late or early"
            met = int((a.abs() <= tol["arrival_s"]).sum())
            shared &= side != "late or early" and met == 0
            judged += 1
            parts.append(
                f"at x = {x:g} m every one of the {len(a)} runs arrives {side}, by {1e3 * a.abs().min():.0f}-"
                f"{1e3 * a.abs().max():.0f} ms ({met} within {1e3 * tol['arrival_s']:.0f} ms)"
            )
    peak = pd.to_numeric(tab.get("P1 peak ratio", pd.Series(dtype=float)), errors="coerce").dropna()
    if len(peak):
        parts.append(
            f"P1's filtered peak is {peak.min():.2f}-{peak.max():.2f}x the experiment's "
            f"({int(((peak - 1).abs() <= tol['peak_ratio']['P1']).sum())} of {len(peak)} within "
            f"{100 * tol['peak_ratio']['P1']:.0f} %)"
        )
    plateau = pd.to_numeric(tab.get("P1 plateau ratio", pd.Series(dtype=float)), errors="coerce").dropna()
    if len(plateau):
        met = int(((plateau - 1).abs() <= tol["plateau_ratio"]["P1"]).sum())
        parts.append(f"its plateau is within {100 * tol['plateau_ratio']['P1']:.0f} % in {met} of {len(plateau)}")
    if not parts:
        return []
    why = (
        " An arrival error of one sign in every model, wall treatment and resolution, none within "
        "the tolerance, is not one that a rung of the ladder fixes."
        if shared and judged
        else ""
    )
    return ["What the runs miss, across every row above: " + "; ".join(parts) + "." + why, ""]


def _spheric_protocol(results: Path | None) -> list[str]:
    """The asv benchmark SphericTest2 (every driver, dx = 0.04 and 0.02, the first steps of
    the collapse): per machine its newest commit's runs, each labelled with the arch it ran on."""
    df, _ = spheric_benchmarks(results) if results is not None else (pd.DataFrame(), [])
    if df.empty:
        return [
            "No asv `SphericTest2` results (`make bench` or `make bench-spheric` runs it: every driver at "
            "dx = 0.04 and 0.02 m).",
            "",
        ]
    lines = []
    for machine, g in df.groupby("machine"):
        newest = g.sort_values("date", na_position="first")["commit"].iloc[-1]
        g = g[g["commit"] == newest].sort_values(["dx", "mean_ms"])
        shown = pd.DataFrame(
            {
                "driver": [tables.label(d, a) for d, a in zip(g["driver"], g["arch"])],
                "threads": g["threads"],
                "dx [m]": g["dx"],
                "fluid + wall": [f"{int(f):,} + {int(w):,}" for f, w in zip(g["n_fluid"], g["n_wall"])],
                "ms/step": g["mean_ms"],
                "wall s per sim s": g["wall_s_per_sim_s"],
                "fluid particle-steps/s": g["fluid_particle_steps_per_s"],
                "load": g["load_status"],
            }
        ).reset_index(drop=True)
        lines += [
            f"The protocol on Test 2 (asv `SphericTest2`, machine `{machine}`, commit `{newest}`): the "
            "first steps of the collapse from rest, every particle stepped, mean ms per step; wall s per "
            "simulated second over the simulated time those steps cover (early, calm steps: the later "
            "flow takes smaller ones).",
            "",
            _md(shown, ".3g", note="diverged or not run"),
            "",
        ]
    return lines


def _threads(k) -> str:
    return "threads not recorded" if k is None or k != k else f"{int(k)} thread{'s' if int(k) != 1 else ''}"


def _spheric_speed(tab: pd.DataFrame, peer_study: pd.DataFrame | None = None, results: Path | None = None) -> list[str]:
    """Test 2's speed: at each dx our run with the least wall time per simulated second
    and the peers' runs (from the table above; a peer run that diverged, from the peer
    study), and DualSPHysics' published GPU runs as anchors, labelled as theirs."""
    anchors = published.spheric_anchors()
    peer = accuracy.peer_rows(tab)
    lines = [
        "#### SPHERIC Test 2: speed",
        "",
        "Wall time per step (every particle stepped, walls included) and per simulated second "
        "(1 would be real time), from the runs above, as their sweeps ran them: each case's load is in "
        "its record and the tables above say quiet or loaded (a local sweep now runs one case at a "
        "time on every core); the peers alone on the machine with every core.",
        "",
    ]
    failed = accuracy.spheric_failed(peer_study)
    for dx, g in tab.groupby("dx [m]"):
        ours, theirs = g[~peer.loc[g.index]], g[peer.loc[g.index]]
        if ours.empty:
            continue
        best = ours.loc[ours["wall s per sim s"].idxmin()]
        text = (
            f"At dx = {dx:g} m our fastest run per simulated second ({best['case']}, "
            f"{best['fluid + wall particles']} particles, {_threads(best['threads'])}) takes "
            f"{best['ms/step']:.3g} ms per step, {best['wall s per sim s']:.3g} wall s per simulated second"
        )
        peers_here = [
            f"{accuracy.peer_name(r['case'])} ({_threads(r['threads'])}) {r['ms/step']:.3g} ms per step, "
            f"{r['wall s per sim s']:.3g} s per simulated second"
            for _, r in theirs.iterrows()
        ]
        if "p_dx" in failed:
            peers_here += [
                f"{r['driver']} {r['status']} ({r['reason']})" for _, r in failed[failed["p_dx"] == dx].iterrows()
            ]
        lines += [text + ("; the peers: " + "; ".join(peers_here) if peers_here else "") + ".", ""]
    shown = anchors.rename(
        columns={
            "code": "theirs: code",
            "gpu": "GPU",
            "dx_m": "dx [m]",
            "ms_per_step": "ms/step",
            "s_per_sim_s": "wall s per sim s",
        }
    )[["theirs: code", "GPU", "dx [m]", "fluid", "wall", "steps", "ms/step", "wall s per sim s"]]
    lines += _spheric_protocol(results)
    lines += [
        "Published anchors, **theirs, not measured by this suite** (DualSPHysics' own timers on "
        "their GPU, their model and their 2 m tank, 4 simulated seconds; "
        "`analysis/data/spheric_test2_anchors.csv` cites the logs):",
        "",
        _md(shown, ".4g"),
        "",
    ]
    return lines


def _ladder(df, out, sweeps, problems) -> list[str]:
    lines = []
    lad = accuracy.ladder_table(df)
    if not lad.empty:
        lad.to_csv(out / "ladder.csv", index=False)
        lines += [
            "### The model ladder",
            "",
            "Each rung a complete model (`sph_core/study/ladder.py`, `make sweep` runs them as the "
            "`ladder` sweep), cheapest first per scene, with every metric the scene's "
            "tolerances judge. Costs are wall ms per simulated second, stepping only.",
            "",
            _md(_ladder_inline(lad), ".3g", note="a metric of the other scene, or the rung did not finish"),
            "",
            _csv(out, "ladder.csv", " (with each metric met or not)"),
            "",
        ]
    rc = accuracy.rung_costs(Path(sweeps).parent / "rung_costs.json", problems)
    if not rc.empty:
        rc.to_csv(out / "rung_costs.csv", index=False)
        lines += [
            "### The price of each rung",
            "",
            "`make rung-costs`: numba-parallel, linear hash, f32, the thesis cube at "
            "h = 2 spacings, each option alone on the thesis model (and each validation "
            "scene's default model, at its own h/dx), one run, the thesis model first and "
            "last.",
            "",
            _md(rc, ".3g"),
            "",
        ]
    return lines


def _speed_accuracy(df, out) -> list[str]:
    acc = df[df["sweep"].isin(accuracy.STUDY_SWEEPS)].copy()
    lines = ["### Speed against accuracy (every case)", ""]
    if acc.empty:
        return lines + ["No accuracy sweep records: run `make sweep`.", ""]
    acc["config"] = [accuracy.config_label(r) for _, r in acc.iterrows()]
    acc["pareto"] = accuracy.pareto(acc.where(acc["status"] == "ok"))
    cols = ["scene", "config", "eos", "status", "error", "cost_ms_per_sim_s", "steps", "dt_mean", "pareto", "reason"]
    acc[cols].to_csv(out / "speed_accuracy.csv", index=False)
    shown = ["scene", "config", "status", "error", "cost_ms_per_sim_s", "pareto", "reason"]
    table = acc[shown].sort_values(["scene", "cost_ms_per_sim_s"]).reset_index(drop=True)
    return lines + [
        _md(
            table.fillna({"reason": ""}),
            ".3g",
            note="the case did not finish, so it has no error (the reason is beside it)",
        ),
        "",
        _csv(out, "speed_accuracy.csv", " (with the EOS, steps and mean dt of each case)"),
        "",
    ]


def _inside(path: Path, folder: Path) -> bool:
    path, folder = path.resolve(), folder.resolve()
    return path == folder or folder in path.parents


PEER_TARGET = 3.0  # our best CPU driver's speed over SPlisHSPlasH WCSPH's, per step (the target)


def peers_section(results: Path, sweeps: Path | None, study: pd.DataFrame, out: Path, problems: list) -> list[str]:
    """The peers: the Peers benchmark's table and the peer study against our cases."""
    lines = [
        "## Peers on the same scene and machine",
        "",
        "The codes a user would pick instead, run by the suite (`make bench-peers`, "
        "`make peers-study`; optional extra `peers`): SPlisHSPlasH "
        "(`pysplishsplash`, C++/OpenMP) WCSPH and DFSPH. Timing: the thesis cube at "
        "h = 2 spacings (their support radius is 4 r = 2 spacings, so N and the neighbour "
        "count match), fixed dt 2.5 ms (at 5 ms the thesis model diverges there), against "
        "our best CPU driver (numba-parallel, linear "
        "hash) in the same asv run. A peer's time is its own `SimStep` timer, the mean over "
        "every step (it gives no per-step samples and has no JIT to warm up); ours the "
        "protocol's mean after the warm-up. What the scene translation could not match is "
        "listed in each peer record (`unmatched`): the kernel (cubic spline), the particle "
        "mass (0.8 rho0 (2r)^3), the walls (boundary particles, each face 0.6 spacing "
        "further out), the gravity ramp, and for DFSPH the EOS.",
        "",
    ]
    bench, bad = peers.load_benchmarks(results)
    problems.extend(bad)
    table = _guard(problems, "the peers table", peers.peers_table, bench, default=pd.DataFrame())
    if table.empty:
        lines += [
            "No Peers benchmark results: `make bench-peers` (installs the extra and runs `benchmarks/bench_peers.py`).",
            "",
        ]
    else:
        table.to_csv(out / "peers.csv", index=False)
        lines += [
            _md(
                table,
                ".3g",
                note="no timing (the run diverged, failed or was skipped), or no run of ours at that N to divide by",
            ),
            "",
        ]
        w = table[(table["code"] == "splishsplash-wcsph") & table["time / ours"].notna()]
        if len(w):

            def at(rows):
                return (
                    ", ".join(
                        f"{r['N']:,} on {_threads(r['threads'])} ({r['time / ours']:.2f}x)" for _, r in rows.iterrows()
                    )
                    or "none"
                )

            verdicts = [
                f"on {machine}: met at N = {at(g[g['time / ours'] >= PEER_TARGET])}; "
                f"missed at N = {at(g[g['time / ours'] < PEER_TARGET])}"
                for machine, g in w.groupby("machine", sort=False)
            ]
            lines += [
                f"Target (our best CPU driver at least {PEER_TARGET:g}x faster per step than SPlisHSPlasH "
                "WCSPH at the same N and neighbours, one thread each and every core each), per machine "
                f"(its newest run at each thread count): {'; '.join(verdicts)}.",
                "",
            ]
    lines += _guard(problems, "the peers' Test 2 timing", _peers_spheric, results, out, problems, default=[])
    lines += ["### Peers on the validation scenes, judged by our metrics", ""]
    if study.empty:
        lines += ["No peer study records: `make peers-study`.", ""]
        return lines
    # a part of its own: sweeps with nothing to compare never cost the Peers table above
    return lines + _guard(
        problems,
        "the peer study table",
        _peer_study,
        sweeps,
        study,
        out,
        problems,
        default=['_(left out: see "Problems found")_', ""],
    )


def _peers_spheric(results, out, problems) -> list[str]:
    """The PeersSphericTest2 benchmark's table (``make bench-peers``): the first steps of Test 2,
    every code at its own time step, priced per simulated second beside ours."""
    runs, bad = peers.load_spheric_benchmarks(results)
    problems.extend(bad)
    table = peers.spheric_table(runs)
    lines = ["### Peers on SPHERIC Test 2, timed", ""]
    if table.empty:
        return lines + ["No PeersSphericTest2 results: `make bench-peers` runs it.", ""]
    table.to_csv(out / "peers_spheric_test2.csv", index=False)
    return lines + [
        "The first 50 ms of the collapse (`benchmarks/bench_peers.py` PeersSphericTest2, per machine its "
        "newest run): each code at its own time step and on its own geometry's particles (PySPH: its own "
        "case), so the comparable cost is the wall time per simulated second; ms per step is the code's own "
        "step timer (ours: the protocol's mean after its warm-up). `load`: the machine's load around the run "
        "(`sph_core.machine.loadcheck`); a run whose check counted its own child process as other load says "
        "so.",
        "",
        _md(table, ".3g", note="no timing (the run diverged, failed or was skipped), or no run of ours to divide by"),
        "",
        _csv(out, "peers_spheric_test2.csv"),
        "",
    ]


def _peer_study(sweeps, study, out, problems) -> list[str]:
    lines = []
    sw, _ = accuracy.load_sweeps(sweeps, study=False) if sweeps is not None else (pd.DataFrame(), [])
    cmp_ = _guard(problems, "the peers-vs-ours table", peers.against_ours, sw, study, default=pd.DataFrame())
    threads = sorted({str(int(t)) for t in study["threads"].dropna()}) if "threads" in study else []
    lines += [
        f"{len(study)} peer runs (`results/peers`, threads as recorded per run"
        f"{': ' + ', '.join(threads) if threads else ''}); the starred points on the "
        "speed-vs-accuracy charts above. Cost = the peer's own step timer per simulated "
        "second; error = the same metric as our cases. Each row: the peer point and the "
        "cheapest of our cases that is at least as accurate.",
        "",
    ]
    if not cmp_.empty:
        cmp_.to_csv(out / "peers_vs_ours.csv", index=False)
        col = "peer cost / ours"  # absent where no case of ours is comparable
        judged = cmp_.dropna(subset=[col]) if col in cmp_ else pd.DataFrame({col: pd.Series(dtype=float)})
        ahead = judged[judged["peer cost / ours"] > 1]
        behind = judged[judged["peer cost / ours"] <= 1]
        ours_threads = sorted({str(int(t)) for t in sw["threads"].dropna()}) if "threads" in sw else []
        lines += [
            f"Of {len(cmp_)} peer points, {len(judged)} can be compared (an error by our metric, and "
            f"a case of ours at least as accurate): ours is cheaper at {len(ahead)} "
            f"({', '.join(f'{x:.2g}x' for x in ahead['peer cost / ours'])}) and behind at "
            f"{len(behind)} (ours {', '.join(f'{1 / x:.2g}x' for x in behind['peer cost / ours'])} "
            "the peer's cost). The costs come from different runs on the same machine: ours "
            f"from the sweeps (threads {', '.join(ours_threads) or 'not recorded'}), the peers' "
            f"from the peer study (threads {', '.join(threads) or 'not recorded'}), each with "
            "the load of its own session.",
            "",
            _md(
                cmp_,
                ".3g",
                note="the peer run did not finish or has no error by our metric, or "
                "none of our cases is as accurate: nothing to compare",
            ),
            "",
        ]
    return lines


def build(results: Path, out: Path, sweeps: Path | None = None, peer_dir: Path | None = None) -> list[str]:
    """Write the report; returns the problems found in the results (also in the report).

    Checked before any work: ``results`` is a folder with asv results files, and ``out``
    is new, empty or an earlier report (never a folder of other files, nor one holding
    the inputs).  The report is written into a hidden temporary folder beside ``out``
    and swapped in whole, so a failed or interrupted run leaves the previous report as
    it was.  Raises :class:`ReportError` (one line) when no report can be made.
    """
    results, out = Path(results), Path(out)
    problem = safeio.folder_problem(results)
    if problem == "does not exist":
        raise ReportError(f"no benchmark results under {safeio.show(results)}: no results folder")
    if problem:
        raise ReportError(f"--results {safeio.show(results)}: {problem}")
    try:
        target = Path(safeio.check_output_folder(str(out), "README.md", marker_start=TITLE))
    except safeio.CheckFailed as exc:
        raise ReportError(str(exc)) from None
    foreign = _foreign(target)
    if foreign:
        shown = ", ".join(safeio.show(n) for n in foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise ReportError(
            f"--out {safeio.show(out)} holds {len(foreign)} file(s) the report did not write ({shown}): "
            "replacing the folder would delete them; move them out or give another folder"
        )
    for what, folder in (("--results", results), ("--sweeps", sweeps), ("--peers", peer_dir)):
        if folder is not None and os.path.exists(folder) and _inside(Path(folder), target):
            raise ReportError(f"--out {out} would replace {what} {folder}: choose another folder")
    files = [p for p in results.glob("*/*.json") if p.name != "machine.json"]
    if not files:
        raise ReportError(
            f"no benchmark results under {results} (no asv results files in its "
            "machine folders): run `make bench` or `make bench-quick`"
        )
    try:
        with safeio.atomic_folder(str(target)) as tmp:  # created first: fails before any work
            problems = _write(load_results(results), results, Path(tmp), sweeps, peer_dir)
            for name in KEPT:
                if (target / name).is_file() and not (Path(tmp) / name).exists():
                    shutil.copy2(target / name, Path(tmp) / name)
    except safeio.CheckFailed as exc:
        raise ReportError(f"--out {out}: {exc}") from None
    return problems


MANIFEST = ".report-files.json"  # the names of the files the report wrote, beside them
# files another command writes into the report's folder (analysis/dashboard.py's screenshot
# of asv's dashboard): not the report's, never foreign, carried into each new report as they are
KEPT = ("dashboard.png",)


def _foreign(folder: Path) -> list[str]:
    """The entries of an earlier report in ``folder`` that the report did not write (its
    manifest's names; for a report written before the manifest, its kinds of file:
    README.md, the figures and the tables), which replacing the folder would delete."""
    if not folder.is_dir():
        return []
    try:
        wrote = set(json.loads((folder / MANIFEST).read_text(encoding="utf-8")))
        ours = lambda p: p.name in wrote  # noqa: E731
    except (OSError, ValueError, TypeError):
        ours = lambda p: p.name == "README.md" or p.suffix in (".png", ".csv")  # noqa: E731
    return sorted(
        p.name for p in folder.iterdir() if p.name != MANIFEST and not (p.is_file() and (ours(p) or p.name in KEPT))
    )


def _machine_section(loaded, machine, sel, shortened, out, problems) -> list[str]:
    commit = sel["commit"].iloc[0][:8]
    # the hardware these runs recorded (a machine name can have held more than one machine)
    hw = {**loaded.machines.get(machine, {}), **next((h for h in map(record_hardware, sel["hardware"]) if h), {})}
    where = (
        f"machine `{machine}` ({hw.get('cpu_model') or hw.get('cpu')}, {hw.get('num_cpu')} cores; "
        f"GPU: {hw.get('gpu', 'not recorded')}), commit `{commit}`, "
        f"{'float32' if set(sel['precision']) == {'f32'} else '/'.join(sorted(set(sel['precision'].dropna())))}, "
        f"hash {'/'.join(sorted(set(sel['hash'].dropna())))}"
    )
    tag = f"{machine}-{commit}"
    lines = [
        f"## {summary.machine_title(machine, commit)}",
        "",
        f"Every number in this section: {where}.",
        _arch_note(sel),
    ]
    runs = loaded.frame
    under = (
        runs[
            (runs["machine"] == machine)
            & runs["commit"].str.startswith(commit)
            & runs["status"].eq("ok")
            & runs["load_status"].eq("loaded")
        ]
        if "load_status" in runs
        else runs.iloc[:0]
    )
    if len(under):
        lines += [
            "**Taken under load, so left out of this section:** "
            + ", ".join(f"{d} N={n}" for d, n in sorted(zip(under["driver"], under["n"])))
            + ' (the reasons under "Problems found"; the rule: '
            + f"{loadcheck.RULE}).",
            "",
        ]
    empty = pd.DataFrame()

    def table(name, fn, *args):
        df = _guard(problems, f"{name} for {tag}", fn, *args, default=empty)
        if not df.empty:
            df.to_csv(out / f"{name}-{tag}.csv")
        return df

    t1, t2 = table("table1_cpu", tables.table_cpu, sel), table("table2_gpu", tables.table_gpu, sel)
    sp, cmp_ = table("speedup", tables.speedup, sel), table("comparison_75k", tables.comparison, sel)
    st, sc = table("statistics", tables.statistics, sel), table("scaling", tables.scaling, sel)
    title = f"{machine} @ {commit}" + (" (SHORTENED protocol)" if shortened else "")
    steps, warmup = sel["steps"].iloc[0], sel["warmup"].iloc[0]
    over = f"steps {int(warmup) + 1}-{int(steps)}" if pd.notna(steps) and pd.notna(warmup) else "the kept steps"
    figs = [
        _guard(
            problems,
            f"fig_cpu-{tag}",
            plots.bars,
            sel,
            ["cpu"],
            f"Table 1 drivers (CPU), linear scale - {title}",
            out / f"fig_cpu-{tag}.png",
        ),
        _guard(
            problems,
            f"fig_gpu-{tag}",
            plots.bars,
            sel,
            ["gpu"],
            f"Table 2 drivers (GPU code), linear scale - {title}",
            out / f"fig_gpu-{tag}.png",
        ),
        _guard(
            problems,
            f"fig_all_log-{tag}",
            plots.bars,
            sel,
            ["cpu", "gpu"],
            f"All drivers, log scale - {title}",
            out / f"fig_all_log-{tag}.png",
            True,
        ),
    ]
    if not sp.empty:
        figs.append(
            _guard(
                problems,
                f"fig_speedup-{tag}",
                plots.speedup,
                sp,
                f"Speedup CPU/GPU - {title}",
                out / f"fig_speedup-{tag}.png",
            )
        )
    lines += [
        f"### Table 1: CPU drivers, ms per step: mean [min, max] over {over}",
        "",
        _md(_compact(t1), note=NOT_RUN),
        "",
        _csv(out, f"table1_cpu-{tag}.csv"),
        "",
        f"### Table 2: GPU drivers, ms per step: mean [min, max] over {over}",
        "",
        _md(_compact(t2), note=NOT_RUN),
        "",
        _csv(out, f"table2_gpu-{tag}.csv"),
        "",
        "### Speedup (CPU mean / GPU mean)",
        "",
        _md(sp, note="no run of that pair at that N (a pair needs both drivers; a GPU pair needs a run on a GPU)"),
        "",
        "### At 75,000 particles, against the published figures",
        "",
        _md(
            cmp_.drop(columns=["GPU arch"], errors="ignore"),
            note="no GPU pair in that row (the fastest CPU run alone), or a published row: the "
            "reference the ratios divide by",
        ),
        "",
        "The 2023 paper documents neither its hardware nor its kernels, and the thesis ran on an "
        "integrated Intel UHD GPU with a laptop i3-1215U; our hardware is recorded below. Ratios "
        "below 1 mean we are faster. "
        + published.citation("published_figures.csv")
        + " "
        + _csv(out, f"comparison_75k-{tag}.csv", " (with the GPU arch column)"),
        "",
        "### Per-step statistics, stage breakdown and accuracy tracks",
        "",
        f"Over {over}; precision, hash, steps, min and max are in the title and Table 1.",
        "",
        _md(st[[c for c in STAT_COLUMNS if c in st]] if not st.empty else st, note="not recorded for that run"),
        "",
        _csv(out, f"statistics-{tag}.csv", " (with precision, hash, steps, min, max, NaN count)"),
        "",
        "### Scaling: mean_ms = a N^b fitted for N >= 10,000",
        "",
        _md(sc, ".3f"),
        "",
    ]
    lines += [f"![{f.stem}]({f.name})" for f in figs if f is not None] + [""]
    lines += _guard(
        problems, f"the thread scaling for {tag}", _thread_scaling, loaded, machine, commit, tag, out, default=[]
    )
    return lines + _guard(problems, f"the floor for {tag}", _floor, loaded, machine, commit, default=[])


FLOOR_TARGET = 2.0  # the optimised driver's step within this multiple of its floor (h = 2 spacings)
# analysis.load.floor_rows's methods, as the Floor table names them
FLOOR_METHODS = {"alternating": "alternating, same states", "separate": "separate"}


def _floor_order(scene: str) -> int:
    """A Floor scene's place in the report's table: sph_core.bench.floor.SCENES's order."""
    return list(FLOOR_SCENES).index(scene) if scene in FLOOR_SCENES else len(FLOOR_SCENES)


def _floor(loaded, machine, commit) -> list[str]:
    """A machine's ``Floor`` benchmark (:func:`analysis.load.floor_rows`): per scene, the
    floor's ms per step, its pair interactions per second and the step's mean over it, and
    whether the Peers scene's row meets ``FLOOR_TARGET``, from the tables' commit (else the
    newest that ran it, named), or a line saying there is none."""
    lines = ["### Distance to the floor: numba-parallel in its best configuration", ""]
    f = loaded.floor
    f = f[f["machine"] == machine] if not f.empty else f
    if f.empty or f[["floor_ms", "step_over_floor"]].isna().all().all():
        return lines + ["No `Floor` results yet: `make bench` runs them.", ""]
    at = commit if (f["commit"] == commit).any() else f.sort_values("date", na_position="first")["commit"].iloc[-1]
    # the tables' run and every later run of the benchmark alone (`asv run --bench Floor`),
    # since one run is one sample of a noisy machine (and older runs timed a floor and its
    # step minutes apart)
    g = f[f["date"] >= f.loc[f["commit"] == at, "date"].min()]
    g = g.assign(order=g["scene"].map(_floor_order)).sort_values(["date", "n", "order"])
    runs = list(dict.fromkeys(g["commit"]))
    newest = runs[-1]
    where = f"commit `{at}`" + (f" (not `{commit}`, the commit of the tables above)" if at != commit else "")
    if len(runs) > 1:
        where += ", and after it " + ", ".join(f"`{c}`" for c in runs[1:])
    table = pd.DataFrame(
        {
            "commit": g["commit"].to_numpy(),
            "particles": g["n"].to_numpy(),
            "scene": g["scene"].map(lambda k: FLOOR_SCENES.get(k, k)).to_numpy(),
            "step and floor": g["method"].map(FLOOR_METHODS).to_numpy(),
            "load": g["load_status"].to_numpy(),
            "floor ms": g["floor_ms"].to_numpy(),
            "step ms": g["step_ms"].to_numpy(),
            "pair interactions per s (millions)": g["pairs_per_s"].to_numpy() / 1e6,
            "step / floor": g["step_over_floor"].to_numpy(),
        }
    ).set_index("commit")
    peers = g[(g["scene"] == "peers") & (g["commit"] == newest) & g["step_over_floor"].notna()]
    newest_note = f" (the newest run, `{newest}`)" if len(runs) > 1 else ""
    if peers.empty:
        verdict = (
            "not measured in this run (`sphbench bench --driver numba-parallel --spacing-factor 0.5 "
            "--floor` measures it, per stage)"
        )
    elif peers["load_status"].eq("loaded").any():
        why = "; ".join(w for w in peers["load_why"] if w)
        verdict = f"not judged: the run{newest_note} was taken under load ({why})"
    else:
        worst = float(peers["step_over_floor"].max())
        verdict = f"{'met' if worst <= FLOOR_TARGET else 'missed'}, {worst:.2f}x{newest_note}"
        if peers["method"].eq("separate").any():
            verdict += ", with the step and the floor timed in separate runs"
    return lines + [
        f"The `Floor` benchmark ({where}): the floor is one density pass "
        "and one force pass of the same compiled formulas over a neighbour list built beforehand "
        "(`sph_core.bench.floor`: no search, no sort), on the protocol's best configuration and on "
        "the Peers benchmark's scene. Since the benchmark times them alternately, the step's mean "
        "(a Verlet list's rebuilds included) and the floor come from one run: a floor sample after "
        "every 10 kept steps, on the state those steps reached, and the load recorded around it. "
        'In older runs ("separate") the floor was taken on the initial state and the step came '
        "from the same asv run's protocol or Peers record, minutes apart. The suite's target for "
        f"this driver, within {FLOOR_TARGET:g}x of its floor at h = 2 spacings: {verdict}.",
        "",
        _md(table, ".3g", note="not recorded"),
        "",
    ]


def _thread_scaling(loaded, machine, commit, tag, out) -> list[str]:
    """A machine's thread-scaling table and figure (the Threads benchmark's runs,
    :func:`tables.thread_runs`), or a line saying there are none yet."""
    lines = ["### Thread scaling: numba-parallel in its best configuration (linear hash)", ""]
    runs = tables.thread_runs(loaded.threads, machine)
    table = tables.thread_scaling(runs)
    if table.empty:
        return lines + ["No thread-scaling results yet: `make bench` runs them (the `Threads` benchmark).", ""]
    n, at = int(runs["n"].iloc[0]), runs["commit"].iloc[0][:8]
    where = f"N = {n:,}, commit `{at}`" + (f" (not `{commit}`, the commit of the tables above)" if at != commit else "")
    if not runs["full_protocol"].all():
        where += f", SHORTENED protocol (steps {sorted(set(runs['steps']))}, warmup {sorted(set(runs['warmup']))})"
    table.to_csv(out / f"thread_scaling-{tag}.csv")
    title = f"{runs['driver'].iloc[-1]}, N = {n:,}: thread scaling - {machine} @ {at}"
    fig = plots.thread_scaling(table, title, out / f"fig_threads-{tag}.png")
    return lines + [
        f"The `Threads` benchmark ({where}): the mean ms per step over the kept steps at each thread "
        "count (`numba.set_num_threads`; the count each run recorded), the speedup over 1 thread (mean "
        "at 1 / mean at k) and the parallel efficiency (speedup / k). Counts above this machine's "
        "logical cores are not run.",
        "",
        _md(table, note="no 1-thread run to divide by"),
        "",
        _csv(out, f"thread_scaling-{tag}.csv"),
        "",
        f"![{fig.stem}]({fig.name})",
        "",
    ]


# the statistics table's columns in the report (every column: its CSV)
STAT_COLUMNS = (
    "driver",
    "particles",
    "mean ms",
    "mean 95% CI low",
    "mean 95% CI high",
    "median ms",
    "std ms",
    "grid ms",
    "density ms",
    "forces ms",
    "integrate ms",
    "neighbours",
    "max |rho/rho0-1|",
)


def _summary(loaded, results: Path, sweeps, peer_dir=None) -> list[str]:
    """The summary (analysis.summary) from the results, the sweeps, the Peers benchmark and
    the peer study; their problems are named by their own sections."""
    sw = (
        accuracy.load_sweeps(sweeps, study=False)[0] if sweeps is not None and os.path.isdir(sweeps) else pd.DataFrame()
    )
    bench, _ = peers.load_benchmarks(results)
    study = peers.load_study(peer_dir)[0] if peer_dir is not None and os.path.isdir(peer_dir) else None
    return summary.summary(loaded.frame, loaded.machines, sw, bench, peer_study=study)


def _write(loaded, results: Path, out: Path, sweeps, peer_dir=None) -> list[str]:
    frame, problems = loaded.frame, list(loaded.problems)
    lines = [
        TITLE,
        "",
        f"Generated by `make report` from the asv results in `{results}` (stored results only; "
        "nothing was simulated for this page).",
        "",
    ]
    # per machine: its newest full-protocol runs not taken under load; a machine with
    # none shows its shortened runs (tables.headline: the summary shows the same runs)
    full = tables.quiet(tables.ok_rows(frame, full=True))
    chosen, short_machines = tables.headline(frame)
    lines += _guard(problems, "the summary", _summary, loaded, results, sweeps, peer_dir, default=[])
    if chosen.empty:
        lines += [
            "> **NO USABLE BENCHMARK RUNS.** None of the runs in the results can be reported "
            '(see "Problems found in the results" below for each file and run, and why).',
            "",
        ]
    elif full.empty:
        lines += [
            "> **SHORTENED PROTOCOL ONLY.** No full-protocol run (500 steps, first 50 dropped) is in "
            "the results, so the tables below come from a shortened run "
            f"(steps {sorted(set(chosen['steps']))}, warmup {sorted(set(chosen['warmup']))}). "
            "They are not comparable with the thesis. Run `make bench` for the full protocol.",
            "",
        ]
    for machine, sel in chosen.groupby("machine") if not chosen.empty else []:
        shortened = machine in short_machines
        lines += _guard(
            problems,
            f"the section of machine {machine}",
            _machine_section,
            loaded,
            machine,
            sel,
            shortened,
            out,
            problems,
            default=[],
        )
        if shortened and not full.empty:
            lines += [
                f"> **SHORTENED PROTOCOL ONLY on {machine}** (steps {sorted(set(sel['steps']))}, "
                f"warmup {sorted(set(sel['warmup']))}): not comparable with the thesis or with the "
                "full-protocol machines; `make bench` there gives the full protocol.",
                "",
            ]

    hw = _guard(problems, "the hardware table", tables.hardware, frame, loaded.machines, default=pd.DataFrame())
    lines += ["## Hardware and software, as recorded", "", _md(hw), ""]
    commits = _guard(
        problems, "the across-commits table", tables.across_commits, tables.quiet(frame), default=pd.DataFrame()
    )
    lines += ["## Across commits (full protocol only)", ""]
    if commits.empty or commits["commit8"].nunique() < 2:
        lines += [
            "Only one commit has full-protocol results so far; the history grows with each `make bench`."
            if not commits.empty
            else "No full-protocol results yet: run `make bench`.",
            "",
        ]
    if not commits.empty:
        commits.to_csv(out / "across_commits.csv")
        f = _guard(
            problems,
            "fig_commits",
            plots.commits,
            commits,
            "Mean time per step at 75,000 and 1,000 particles per commit",
            out / "fig_commits.png",
        )
        lines += [_md(commits.assign(date=commits["date"].dt.strftime("%Y-%m-%d %H:%M"))), ""]
        lines += [f"![commits]({f.name})", ""] if f is not None else []
    lines += ["## Across machines", ""]
    if full.empty or full["machine"].nunique() < 2:
        lines += [
            "Results from one machine only. Reviewers: run `make report` on your hardware and send us "
            "`.asv/results/<machine>/`; with several machines here this section compares them.",
            "",
        ]
    else:
        am = _guard(
            problems, "the across-machines table", tables.across_machines, tables.latest(full), default=pd.DataFrame()
        )
        if not am.empty:
            am.to_csv(out / "across_machines.csv")
        lines += [_md(am), ""]
    study, bad = peers.load_study(peer_dir) if peer_dir is not None else (pd.DataFrame(), [])
    problems.extend(bad)
    lines += accuracy_section(Path(sweeps) if sweeps is not None else None, out, problems, study, results)
    lines += _guard(
        problems,
        "the peers section",
        peers_section,
        results,
        Path(sweeps) if sweeps is not None else None,
        study,
        out,
        problems,
        default=[],
    )
    lines += ["## Problems found in the results", ""]
    lines += [f"- {p}" for p in problems] or ["- none"]
    lines += ["", "Thesis figures: " + published.citation("thesis_tables.csv"), ""]
    # a path holding bytes that are not UTF-8 is written escaped, never fails the page
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8", errors="backslashreplace")
    (out / MANIFEST).write_text(json.dumps(sorted(p.name for p in out.iterdir())), encoding="utf-8")
    return problems


def _kept(out: Path) -> str:
    """What a failed run leaves: the previous report, where ``out`` holds one (its README.md
    begins with :data:`TITLE`), else nothing (an empty or new folder stays as it was)."""
    readme = Path(out) / "README.md"
    try:
        ours = readme.is_file() and readme.read_text(encoding="utf-8", errors="replace").startswith(TITLE)
    except OSError:
        ours = False
    return f"the previous report in {safeio.show(out)} is kept" if ours else "nothing written"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="analysis.report", description=__doc__.splitlines()[0])
    p.add_argument("--results", default=".asv/results", type=Path)
    p.add_argument("--out", default="reports", type=Path)
    p.add_argument(
        "--sweeps",
        default="results/sweeps",
        type=Path,
        help="accuracy/stability sweep records (python -m sph_core.study.sweep)",
    )
    p.add_argument(
        "--peers", default="results/peers", type=Path, help="peer study records (python -m sph_core.peers.study)"
    )
    args = p.parse_args(argv)
    safeio.printable_streams()
    try:
        with safeio.sigterm_raises():
            problems = build(args.results, args.out, args.sweeps, args.peers)
    except ReportError as exc:
        print(f"analysis.report: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"analysis.report: {safeio.describe(exc, exc.filename or args.out)}; {_kept(args.out)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"analysis.report: interrupted; {_kept(args.out)}", file=sys.stderr)
        return 130
    except safeio.Terminated:
        print(f"analysis.report: terminated; {_kept(args.out)}", file=sys.stderr)
        return 128 + signal.SIGTERM
    print(f"wrote {args.out / 'README.md'}" + (f" ({len(problems)} problem(s) noted)" if problems else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
