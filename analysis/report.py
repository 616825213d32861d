"""``python -m analysis.report``: asv results -> ``reports/`` (README.md, PNG figures, CSV tables).

Generated from stored results only; it never simulates.  Full-protocol runs
(500 steps, first 50 dropped) make the tables; shortened runs are named in the
report and, for a machine without any full-protocol run, shown under a
warning that they are not comparable with the thesis.  Runs of the GPU drivers
on a CPU (Taichi's CPU backend, a software Vulkan device) are labelled so and
never enter a GPU speedup.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from sph_core.devices import is_software_label

from . import accuracy, plots, published, tables
from .load import load_results


def _md(df: pd.DataFrame, floatfmt=".2f") -> str:
    if df is None or df.empty:
        return "_(no data)_"
    esc = lambda v: v.replace("|", "\\|") if isinstance(v, str) else v  # noqa: E731
    df = df.rename(columns=lambda c: esc(str(c)))
    df = df.apply(lambda col: col.map(esc) if not pd.api.types.is_numeric_dtype(col) else col)
    return df.to_markdown(floatfmt=floatfmt)


def _compact(table: pd.DataFrame) -> pd.DataFrame:
    """'mean [min, max]' per driver: the thesis's layout, readable in markdown."""
    out = pd.DataFrame(index=table.index)
    for col in table.columns:
        if col.endswith(" mean ms"):
            name = col[: -len(" mean ms")]
            mean, lo, hi = table[col], table[f"{name} min ms"], table[f"{name} max ms"]
            out[f"{name} ms"] = [f"{m:.2f} [{a:.2f}, {b:.2f}]" if pd.notna(m) else "-"
                                 for m, a, b in zip(mean, lo, hi)]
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
        return (f"\n**No GPU ran here.** The GPU drivers ran on {what} ({archs}) of the machine in "
                "the title: these are CPU timings of the GPU code path, not GPU results, and no "
                "GPU speedup is computed from them.\n")
    return (f"\nSome GPU-driver runs ran on {what} ({archs}): they are labelled so and kept out "
            "of the GPU speedups.\n")


def accuracy_section(sweeps: Path, out: Path, problems: list) -> list[str]:
    """The accuracy and stability study, from the sweep records (``python -m sph_core.sweep``)."""
    df, bad = accuracy.load_sweeps(sweeps)
    problems.extend(bad)
    lines = ["## Accuracy and stability", ""]
    if df.empty:
        return lines + [f"No sweep records in `{sweeps}` yet: run `make sweep`.", ""]
    machine = ", ".join(sorted(set(df["machine"].dropna())))
    lines += [f"From {len(df)} sweep cases in `{sweeps}` (machine {machine}, CPU {df['cpu'].iloc[0]}, "
              f"driver {', '.join(sorted(set(df['driver'])))}). Each case is one run with its own "
              "record (scene, driver, hardware, status). Unstable = a detector fired: non-finite "
              "values, a particle outside the box, speed above 5 max(c, sqrt(2 g H_box)), "
              "max rho/rho0 > 3, mean rho/rho0 > 1.5, more than 20 % of particles within 0.25 "
              "spacing of a neighbour, (still water) kinetic energy growing 10x after settling "
              "and above 1 % of the column's potential energy, or (zero gravity, no wall "
              "contact) a change of the total momentum.", ""]
    st = accuracy.stability_table(df)
    figs = accuracy.plot_stability(df, out) + accuracy.plot_speed_accuracy(df, out)
    stiff_figs = accuracy.plot_stiffness(df, out)
    conv_figs = accuracy.plot_convergence(df, out)
    st.to_csv(out / "stability.csv", index=False)
    lines += ["### Stability boundary: found against predicted", "",
              "Predicted: the smallest of the CFL (0.25 h'/(c + v_max)), viscous (0.125 h'^2/nu) "
              "and force (0.25 sqrt(h'/a_max), a_max = g) bounds of Monaghan (1992) and Morris et al. "
              "(1997), with Müller's support radius h mapped to their smoothing length h' = h/2.", "",
              _md(st, ".3g"), ""]
    stiff = accuracy.stiffness_table(df)
    if not stiff.empty:
        stiff.to_csv(out / "stiffness.csv", index=False)
        lines += ["### Stiffness at the thesis's fixed time step", "",
                  "With p = k (rho - rho0) the sound speed is c = sqrt(k): compression falls as "
                  "g H / k (still water) or (v/c)^2 (flow), so 1 % needs k ~ 100 g H or 100 v^2, "
                  "while the CFL bound at a fixed dt caps c. Measured at dt = 0.005 s:", "",
                  _md(stiff, ".3g"), ""]
        lines += [f"![{f.stem}]({f.name})" for f in stiff_figs] + [""]
    db = accuracy.dam_break_convergence(df)
    hs = accuracy.hydrostatic_convergence(df)
    if not db.empty or not hs.empty:
        lines += ["### Convergence", "",
                  "Dam break (default configuration: h/dx = 2, clamped EOS, mirror walls, adaptive "
                  "dt, f32): the error against the experiment beside the distance to the finest "
                  "run, i.e. the discretisation error that resolution still removes.", "",
                  _md(db, ".3g"), "",
                  "Still tank: the pressure errors against h/dx and N. The symmetric SPH pressure "
                  "term sees a fraction S of a linear pressure field's gradient on the lattice "
                  "(`physics.lattice_gradient_sum`), so still water settles with a gradient "
                  "rho0 g / S: a gradient error 1/S - 1 that more particles (N) do not change and "
                  "a wider kernel (h/dx) does.", "", _md(hs, ".3g"), ""]
        lines += [f"![{f.stem}]({f.name})" for f in conv_figs] + [""]
    ch = accuracy.cheapest(df)
    ch.to_csv(out / "cheapest.csv", index=False)
    lines += ["### The cheapest configuration that meets each tolerance", "",
              "Over every accuracy and ladder case of the scene; the tolerances: "
              + "; ".join(f"{scene} {what} <= {tol:g}"
                          for scene, _key, tol, what in accuracy.TOLERANCES) + ".", "",
              _md(ch, ".3g"), ""]
    lad = accuracy.ladder_table(df)
    if not lad.empty:
        lad.to_csv(out / "ladder.csv", index=False)
        lines += ["### The model ladder", "",
                  "Each rung a complete model (`sph_core/rungs.py`, `make sweep` runs them as the "
                  "`ladder` sweep), cheapest first per scene, with every metric the scene's "
                  "tolerances judge. Costs are wall ms per simulated second, stepping only.", "",
                  _md(lad, ".3g"), ""]
    rc = accuracy.rung_costs(Path(sweeps).parent / "rung_costs.json")
    if not rc.empty:
        rc.to_csv(out / "rung_costs.csv", index=False)
        lines += ["### The price of each rung", "",
                  "`make rung-costs`: numba-parallel, linear hash, f32, the thesis cube at "
                  "h = 2 spacings, each option alone on the thesis model (and each validation "
                  "scene's default model), one run, the thesis model first and last.", "",
                  _md(rc, ".3g"), ""]
    acc = df[df["sweep"].isin(accuracy.STUDY_SWEEPS)].copy()
    if not acc.empty:
        acc["config"] = [accuracy.config_label(r) for _, r in acc.iterrows()]
        acc["pareto"] = accuracy.pareto(acc.where(acc["status"] == "ok"))
        cols = ["scene", "config", "eos", "status", "error", "cost_ms_per_sim_s", "steps", "dt_mean",
                "pareto", "reason"]
        acc[cols].to_csv(out / "speed_accuracy.csv", index=False)
        lines += ["### Speed against accuracy (every case)", "",
                  _md(acc[cols].sort_values(["scene", "cost_ms_per_sim_s"]).reset_index(drop=True), ".3g"), ""]
    lines += [f"![{f.stem}]({f.name})" for f in figs] + [""]
    return lines


def build(results: Path, out: Path, sweeps: Path | None = None) -> list[str]:
    """Write the report; returns the problems found in the results (also in the report)."""
    loaded = load_results(results)
    frame, problems = loaded.frame, loaded.problems
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# sphbench report", "",
             f"Generated by `make report` from the asv results in `{results}` (stored results only; "
             "nothing was simulated for this page).", ""]
    if frame.empty:
        raise SystemExit(f"analysis.report: no benchmark results under {results}"
                         + (": " + "; ".join(problems) if problems else ""))
    full = tables.ok_rows(frame, full=True)
    anyok = tables.ok_rows(frame, full=False)
    # per machine: its full-protocol runs; a machine with none shows its shortened runs
    short_machines = sorted(set(anyok["machine"]) - set(full["machine"])) if not anyok.empty else []
    chosen = tables.latest(pd.concat([full, anyok[anyok["machine"].isin(short_machines)]]))
    if full.empty and not chosen.empty:
        lines += ["> **SHORTENED PROTOCOL ONLY.** No full-protocol run (500 steps, first 50 dropped) is in "
                  "the results, so the tables below come from a shortened run "
                  f"(steps {sorted(set(chosen['steps']))}, warmup {sorted(set(chosen['warmup']))}). "
                  "They are not comparable with the thesis. Run `make bench` for the full protocol.", ""]
    for machine, sel in chosen.groupby("machine"):
        shortened = machine in short_machines
        commit = sel["commit"].iloc[0][:8]
        hw = loaded.machines.get(machine, {})
        where = (f"machine `{machine}` ({hw.get('cpu_model') or hw.get('cpu')}, {hw.get('num_cpu')} cores; "
                 f"GPU: {hw.get('gpu', 'not recorded')}), commit `{commit}`, "
                 f"{'float32' if set(sel['precision']) == {'f32'} else '/'.join(sorted(set(sel['precision'].dropna())))}, "
                 f"hash {'/'.join(sorted(set(sel['hash'].dropna())))}")
        tag = f"{machine}-{commit}"
        lines += [f"## Results on {machine} (commit {commit})", "", f"Every number in this section: {where}.",
                  _arch_note(sel)]
        if shortened and not full.empty:
            lines += [f"> **SHORTENED PROTOCOL ONLY on {machine}** (steps {sorted(set(sel['steps']))}, "
                      f"warmup {sorted(set(sel['warmup']))}): not comparable with the thesis or with the "
                      "full-protocol machines; `make bench` there gives the full protocol.", ""]
        t1, t2 = tables.table_cpu(sel), tables.table_gpu(sel)
        sp, cmp_ = tables.speedup(sel), tables.comparison(sel)
        st, sc = tables.statistics(sel), tables.scaling(sel)
        for name, df in (("table1_cpu", t1), ("table2_gpu", t2), ("speedup", sp), ("comparison_75k", cmp_),
                         ("statistics", st), ("scaling", sc)):
            df.to_csv(out / f"{name}-{tag}.csv")
        title = f"{machine} @ {commit}" + (" (SHORTENED protocol)" if shortened else "")
        steps, warmup = int(sel["steps"].iloc[0]), int(sel["warmup"].iloc[0])
        over = f"steps {warmup + 1}-{steps}"
        figs = [
            plots.bars(sel, ["cpu"], f"Table 1 drivers (CPU), linear scale - {title}", out / f"fig_cpu-{tag}.png"),
            plots.bars(sel, ["gpu"], f"Table 2 drivers (GPU code), linear scale - {title}", out / f"fig_gpu-{tag}.png"),
            plots.bars(sel, ["cpu", "gpu"], f"All drivers, log scale - {title}", out / f"fig_all_log-{tag}.png",
                       log=True),
        ]
        if not sp.empty:
            figs.append(plots.speedup(sp, f"Speedup CPU/GPU - {title}", out / f"fig_speedup-{tag}.png"))
        lines += [f"### Table 1: CPU drivers, ms per step: mean [min, max] over {over}", "",
                  _md(_compact(t1)), "",
                  f"### Table 2: GPU drivers, ms per step: mean [min, max] over {over}", "",
                  _md(_compact(t2)), "",
                  "### Speedup (CPU mean / GPU mean)", "", _md(sp), "",
                  "### At 75,000 particles, against the published figures", "", _md(cmp_), "",
                  "The 2023 paper documents neither its hardware nor its kernels, and the thesis ran on an "
                  "integrated Intel UHD GPU with a laptop i3-1215U; our hardware is recorded below. Ratios "
                  "below 1 mean we are faster. " + published.citation("published_figures.csv"), "",
                  "### Per-step statistics, stage breakdown and accuracy tracks", "",
                  _md(st.drop(columns=["machine", "commit"]) if not st.empty else st), "",
                  "### Scaling: mean_ms = a N^b fitted for N >= 10,000", "", _md(sc, ".3f"), ""]
        lines += [f"![{f.stem}]({f.name})" for f in figs] + [""]

    lines += ["## Hardware and software, as recorded", "", _md(tables.hardware(frame, loaded.machines)), ""]
    commits = tables.across_commits(frame)
    lines += ["## Across commits (full protocol only)", ""]
    if commits.empty or commits["commit8"].nunique() < 2:
        lines += ["Only one commit has full-protocol results so far; the history grows with each `make bench`.", ""]
    if not commits.empty:
        commits.to_csv(out / "across_commits.csv")
        f = plots.commits(commits, "Mean time per step at 75,000 and 1,000 particles per commit",
                          out / "fig_commits.png")
        lines += [_md(commits.assign(date=commits["date"].dt.strftime("%Y-%m-%d %H:%M"))), "",
                  f"![commits]({f.name})", ""]
    lines += ["## Across machines", ""]
    if full.empty or full["machine"].nunique() < 2:
        lines += ["Results from one machine only. Reviewers: run `make report` on your hardware and send us "
                  "`.asv/results/<machine>/`; with several machines here this section compares them.", ""]
    else:
        am = tables.across_machines(tables.latest(full))
        am.to_csv(out / "across_machines.csv")
        lines += [_md(am), ""]
    if sweeps is not None and Path(sweeps).is_dir():
        lines += accuracy_section(Path(sweeps), out, problems)
    lines += ["## Problems found in the results", ""]
    lines += [f"- {p}" for p in problems] or ["- none"]
    lines += ["", "Thesis figures: " + published.citation("thesis_tables.csv"), ""]
    (out / "README.md").write_text("\n".join(lines))
    return problems


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="analysis.report", description=__doc__.splitlines()[0])
    p.add_argument("--results", default=".asv/results", type=Path)
    p.add_argument("--out", default="reports", type=Path)
    p.add_argument("--sweeps", default="results/sweeps", type=Path,
                   help="accuracy/stability sweep records (python -m sph_core.sweep)")
    args = p.parse_args(argv)
    try:
        problems = build(args.results, args.out, args.sweeps)
    except SystemExit as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"wrote {args.out / 'README.md'}" + (f" ({len(problems)} problem(s) noted)" if problems else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
