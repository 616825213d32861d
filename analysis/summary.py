"""The summary at the top of the report: the thesis's question answered per machine on
one screen, from the same runs as the tables (:func:`analysis.tables.headline`).

Per machine at 75,000 particles: the fastest CPU driver and its configuration, the
fastest GPU driver and the arch it really ran on (or "no GPU ran here": the GPU code on
Taichi's CPU backend or a software Vulkan device is a CPU run), the speedup, each beside
the thesis's (Moraitou 2026: 16.55x) and Hrytsyshyn et al.'s (2023: ~69x, 690 ms / 10 ms)
figures; the commit and date of the runs, and a warning where the timed code
(``sph_core/``, ``benchmarks/``) has changed since that commit.  Then the accuracy
verdict of each validation scene's default model, the peers line and what is missing;
every line links to the section with the detail.  :func:`summary` is a function of the
loaded frames; the one outside input, the git check, is passed in (``changes``).
"""

from __future__ import annotations

import re
import subprocess
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from . import accuracy, published, tables

N_HEADLINE = 75000
TIMED_CODE = ("sph_core", "benchmarks")  # what the benchmarks time
REPO = Path(__file__).resolve().parents[1]
REFRESH = "make bench"
PROBLEMS_HEADING = "Problems found in the results"
PEERS_HEADING = "Peers on the same scene and machine"
PEER_WORDS = {"splishsplash-wcsph": "SPlisHSPlasH WCSPH", "splishsplash-dfsph": "SPlisHSPlasH DFSPH"}
# short names of the tolerance metrics (analysis.accuracy.TOLERANCES)
METRIC_WORDS = {
    "particle_error": "per-particle pressure error",
    "profile_error": "pressure profile error",
    "front_shifted_rms": "front RMS against the experiment",
    "rho_dev_mean": "mean density deviation",
    "worst_ratio": "worst metric over its tolerance",
}


def slug(heading: str) -> str:
    """The anchor GitHub gives a markdown heading (lower case, punctuation dropped,
    spaces to hyphens): ``Results on vm (commit 31045843)`` -> ``results-on-vm-commit-31045843``."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def link(text: str, heading: str) -> str:
    return f"[{text}](#{slug(heading)})"


def machine_title(machine: str, commit: str) -> str:
    """The heading of a machine's section in the report (the summary links to it)."""
    return f"Results on {machine} (commit {commit[:8]})"


def code_changes(commit: str, repo=None, paths=TIMED_CODE) -> tuple[str | None, str | None]:
    """``git diff --stat <commit> -- sph_core benchmarks`` in ``repo`` (default: this
    checkout): (its summary line, None) where the timed code differs from that commit's,
    ("", None) where it does not, (None, why) where git or the commit is not available."""
    repo = Path(repo) if repo is not None else REPO
    try:
        known = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}"],
            capture_output=True,
            text=True,
            timeout=30,
        )
        if known.returncode != 0:
            return None, f"commit {commit[:8]} is not in the history of {repo}"
        diff = subprocess.run(
            ["git", "-C", str(repo), "diff", "--stat", commit, "--", *paths], capture_output=True, text=True, timeout=60
        )
    except FileNotFoundError:
        return None, "git is not available"
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"git failed ({type(exc).__name__})"
    if diff.returncode != 0:
        first = (diff.stderr.strip().splitlines() or ["no message"])[0]
        return None, f"`git diff` failed: {first}"
    lines = diff.stdout.strip().splitlines()
    return (lines[-1].strip() if lines else ""), None


def _ms(x) -> str:
    return f"{x:.3g}" if x < 10 else f"{x:.1f}" if x < 1000 else f"{x:,.0f}"


def _pub(x) -> str:
    """A published figure as printed (863.67 ms, 16.55x, 69x)."""
    return f"{round(float(x), 2):g}"


def _times(ours: float, theirs: float) -> str:
    """ours against a published time: "26.8x faster" or "2.1x slower"."""
    r = theirs / ours
    return f"{r:.3g}x faster" if r >= 1 else f"{1 / r:.3g}x slower"


def _published(n: int) -> dict:
    """source -> (cpu ms, gpu ms) at N: the thesis's Tables 1-2 (every N it ran) and the
    headline figures (Hrytsyshyn et al.: 75,000 only)."""
    pub = published.published_figures()
    out = {}
    for source, sub in pub[pub["particles"] == n].groupby("source"):
        s = sub.set_index("implementation")["ms_per_step"]
        out[source] = (float(s["cpu"]), float(s["gpu"]))
    t = published.thesis_tables()
    t = t[t["particles"] == n].set_index("implementation")["mean_ms"]
    if {"cpu", "gpu"} <= set(t.index):
        out["moraitou2026"] = (float(t["cpu"]), float(t["gpu"]))
    return out


def _config(r) -> str:
    """A run's configuration in a few words: hash (unless the driver name says it),
    precision, threads."""
    bits = []
    if isinstance(r.get("hash"), str) and "hash" not in str(r["driver"]):
        bits.append(f"{r['hash']} hash")
    if isinstance(r.get("precision"), str):
        bits.append(r["precision"])
    if pd.notna(r.get("threads")) and r.get("threads"):
        bits.append(f"{int(r['threads'])} thread{'s' if int(r['threads']) != 1 else ''}")
    return f" ({', '.join(bits)})" if bits else ""


def _on_cpu_words(rows: pd.DataFrame) -> str:
    archs = sorted(set(rows["arch"].dropna().astype(str)))
    if archs and all(a.startswith(("taichi/x64", "taichi/arm64")) for a in archs):
        what = "Taichi's CPU backend"
    elif archs and all("software" in a or "not recorded" in a for a in archs):
        what = (
            "a software Vulkan device (the CPU)"
            if all("software" in a for a in archs)
            else "a Vulkan device that was not recorded (not counted as a GPU)"
        )
    else:
        what = "the CPU"
    return f"{what} ({', '.join(f'`{a}`' for a in archs) or 'arch not recorded'})"


def _machine_lines(
    machine: str, sel: pd.DataFrame, hw: dict, shortened: bool, n: int, pub: dict, changes: Callable
) -> tuple[list[str], bool]:
    """The summary lines of one machine, and whether a GPU ran there at N."""
    commit = str(sel["commit"].iloc[0])
    date = sel["date"].max()
    when = f", dated {date:%Y-%m-%d %H:%M}" if pd.notna(date) else ""
    cpu = hw.get("cpu_model") or hw.get("cpu") or "CPU not recorded"
    cores = f", {hw['num_cpu']} cores" if hw.get("num_cpu") else ""
    status = sorted(set(sel["load_status"])) if "load_status" in sel else ["load not recorded"]
    load = (
        "load not recorded (older code)"
        if status == ["load not recorded"]
        else "quiet"
        if status == ["quiet"]
        else "load: " + ", ".join(status)
    )
    steps = "/".join(str(int(x)) for x in sorted(set(sel["steps"].dropna())))
    run = (
        f"newest run: commit `{commit[:8]}`{when}, **shortened protocol only** ({steps} steps): not "
        f"comparable with the thesis (`{REFRESH}` there gives the full protocol)"
        if shortened
        else f"newest full-protocol run: commit `{commit[:8]}`{when}"
    )
    lines = [f"- **{machine}** ({cpu}{cores}): {run}; {load} ({link('its section', machine_title(machine, commit))})."]
    stat, why = changes(commit)
    paths = ", ".join(f"`{p}/`" for p in TIMED_CODE)
    if why is not None:
        lines.append(f"  - Whether the timed code ({paths}) changed since `{commit[:8]}` could not be checked: {why}.")
    elif stat:
        lines.append(
            f"  - **The timed code changed since `{commit[:8]}`** ({paths}: {stat}): these "
            f"figures are of older code; `{REFRESH}` refreshes them."
        )
    g = sel[sel["n"] == n]
    if g.empty:
        lines.append(f"  - Not measured at N = {n:,} (largest N here: {int(sel['n'].max()):,}).")
        return lines, False
    thesis, hr = pub.get("moraitou2026"), pub.get("hrytsyshyn2023")

    def beside(ms, i):
        out = [
            f"{_times(ms, ref[i])} than {name} ({_pub(ref[i])} ms)"
            for name, ref in (("the thesis", thesis), ("Hrytsyshyn et al.", hr))
            if ref
        ]
        return "; ".join(out)

    cpu_rows, gpu, oncpu = g[g["kind"] == "cpu"], tables.gpu_rows(g), tables.gpu_code_on_cpu_rows(g)
    c = cpu_rows.loc[cpu_rows["mean_ms"].idxmin()] if len(cpu_rows) else None
    if c is not None:
        lines.append(
            f"  - Fastest CPU: {c['driver']}{_config(c)}, {_ms(c['mean_ms'])} ms per step: {beside(c['mean_ms'], 0)}."
        )
    else:
        lines.append(f"  - No CPU driver ran at N = {n:,}.")
    q = gpu.loc[gpu["mean_ms"].idxmin()] if len(gpu) else None
    if q is not None:
        device = f", device {q['device']}" if isinstance(q.get("device"), str) and q["device"] else ""
        lines.append(
            f"  - Fastest GPU: {q['driver']} on `{q['arch']}`{device}, {_ms(q['mean_ms'])} ms "
            f"per step: {beside(q['mean_ms'], 1)}."
        )
    elif len(oncpu):
        o = oncpu.loc[oncpu["mean_ms"].idxmin()]
        lines.append(
            f"  - **No GPU ran here.** The GPU drivers ran on {_on_cpu_words(oncpu)}: "
            f"{o['driver']} {_ms(o['mean_ms'])} ms per step is a CPU timing of the GPU code, "
            "not a GPU result."
        )
    else:
        lines.append("  - **No GPU ran here** (no GPU driver ran).")
    refs = ", ".join(
        f"{name} {_pub(cpu_ms / gpu_ms)}x"
        for name, ref in (("the thesis", thesis), ("Hrytsyshyn et al.", hr))
        if ref
        for cpu_ms, gpu_ms in [ref]
    )
    if c is not None and q is not None:
        pair = f"{c['mean_ms'] / q['mean_ms']:.3g}x ({c['driver']} / {q['driver']})"
        serial = cpu_rows[cpu_rows["driver"] == "numba-serial"]
        hostsort = gpu[gpu["driver"] == "taichi-hostsort"]
        faithful = (
            f"; thesis-faithful numba-serial / taichi-hostsort "
            f"{serial['mean_ms'].min() / hostsort['mean_ms'].min():.3g}x"
            if len(serial) and len(hostsort)
            else ""
        )
        lines.append(f"  - Speedup, fastest CPU / fastest GPU: {pair}{faithful}; beside {refs}.")
    else:
        lines.append(f"  - Speedup: none, as no GPU ran (beside {refs}).")
    return lines, q is not None


def _model_words(r) -> str:
    """A default model in the words of the tables (the case label less driver and N)."""
    parts = accuracy.config_label(r).split(", ")
    return ", ".join(p for p in parts[1:] if not p.startswith("N="))


def default_runs(sweeps: pd.DataFrame, scene: str) -> pd.DataFrame:
    """The accuracy series of ``scene`` in its own default model (only N, or the dam
    break's resolution, given)."""
    runs = accuracy._series(sweeps, scene)
    return runs[(runs["series"] == "default") & runs["p_spacing_factor"].isna()]


def _same_model(sweeps: pd.DataFrame, scene: str, default: pd.DataFrame) -> pd.DataFrame:
    """The judged sweeps' other numba-parallel runs of ``scene`` in its default model (the
    model the records describe, in the tables' words, equal to that of the ``default``
    runs: a ladder rung that is the default, say) at an N the ``default`` runs lack."""
    words = _model_words(default.iloc[0])
    rest = sweeps[
        sweeps["sweep"].isin(accuracy.STUDY_SWEEPS)
        & (sweeps["scene"] == scene)
        & (sweeps["driver"] == "numba-parallel")
        & ~sweeps["n"].isin(default["n"])
    ]
    same = [_model_words(r) == words for _, r in rest.iterrows()]
    return rest[same].drop_duplicates(subset="n")


def accuracy_lines(sweeps: pd.DataFrame) -> list[str]:
    """Per validation scene, its default model's verdict: each tolerance met or missed at
    which N (its accuracy series, and any other judged run of the same model at another N,
    such as SPHERIC Test 2's ladder rung at the scene's default dx), and the cost (ms of
    wall time per simulated second) of its cheapest run."""
    if sweeps is None or sweeps.empty:
        return []
    out = []
    for scene in dict.fromkeys(s for s, *_ in accuracy.TOLERANCES):
        runs = default_runs(sweeps, scene)
        if runs.empty:
            continue
        runs = pd.concat([runs, _same_model(sweeps, scene, runs)]).sort_values("n")
        ok = runs[runs["status"] == "ok"]
        verdicts = []
        for s, key, tol, _what in accuracy.TOLERANCES:
            if s != scene or ok.empty:
                continue
            values = [(int(r["n"]), accuracy.metric_value(r, key)) for _, r in ok.iterrows()]
            met = [f"{v:,}" for v, x in values if x <= tol]
            missed = [f"{v:,} ({x:.3g})" for v, x in values if not x <= tol]
            words = f"{METRIC_WORDS.get(key, key)} <= {tol:g}: " + "; ".join(
                w
                for w in (
                    f"met at N = {', '.join(met)}" if met else "",
                    f"missed at N = {', '.join(missed)}" if missed else "",
                )
                if w
            )
            verdicts.append(words)
        failed = runs[runs["status"] != "ok"]
        if len(failed):
            verdicts.append(
                "failed ("
                + ", ".join(f"{r['status']}" for _, r in failed.iterrows())
                + f") at N = {', '.join(f'{int(v):,}' for v in failed['n'].dropna())}"
            )
        cost = ""
        if len(ok):  # the cheapest run that meets every tolerance of the scene, else the cheapest
            tols = [(key, tol) for s, key, tol, _ in accuracy.TOLERANCES if s == scene]
            good = ok[[all(accuracy.metric_value(r, k) <= t for k, t in tols) for _, r in ok.iterrows()]]
            cheap = (good if len(good) else ok).sort_values("cost_ms_per_sim_s").iloc[0]
            cost = (
                f"; cost {cheap['cost_ms_per_sim_s']:.3g} ms of wall time per simulated second "
                f"at N = {int(cheap['n']):,}" + (" (its cheapest run meeting every tolerance)" if len(good) else "")
            )
        model = _model_words(runs.iloc[0])
        out.append(f"  - {scene} (default model: {model}): {'; '.join(verdicts) or 'no finished run'}{cost}.")
    if not out:
        return []
    return [
        f"- Accuracy, each validation scene in its default model ({link('convergence', 'Convergence')}, "
        f"{link('every tolerance', 'The cheapest configuration that meets each tolerance')}):"
    ] + out


def spheric_line(sweeps: pd.DataFrame | None, study: pd.DataFrame | None = None) -> list[str]:
    """SPHERIC Test 2 in one line: how many cases (an ensemble counts once, judged on its
    medians) meet every tolerance, our closest (the lowest worst ratio), each peer's
    verdict (its worst ratio, or how it failed), and the misses every code shares apart
    from those that are ours alone (:func:`analysis.accuracy.spheric_misses`)."""
    tab = accuracy.spheric_table(sweeps if sweeps is not None else pd.DataFrame(), study)
    if tab.empty:
        return []
    link_ = link("Test 2", "SPHERIC Test 2: the MARIN dam break against the experiment")
    peer = accuracy.peer_rows(tab)
    judged = tab[tab["worst ratio"].notna()]
    passed = judged[judged["worst ratio"] <= 1]
    ours = judged[~peer.loc[judged.index]]
    count = int(tab["met"].iloc[0].split(" of ")[-1]) if tab["met"].iloc[0].split(" of ")[-1].isdigit() else None
    every = f"all {count} tolerances" if count else "every tolerance"
    parts = [f"{len(passed)} of {len(tab)} finished cases meet {every}"]
    if not ours.empty:
        b = ours.loc[ours["worst ratio"].idxmin()]
        runs = int(b.get("runs") or 1)
        judged_on = f"medians of {runs} runs, " if runs > 1 else ""
        unresolved = b.get("not resolved at this dx") or ""
        parts.append(
            f"ours closest: {b['case']} at dx = {b['dx [m]']:g} m ({judged_on}worst ratio {b['worst ratio']:.3g}, "
            f"{b['met']} met, {b['wall s per sim s']:.3g} wall s per simulated second"
            + (f"; not resolved at this dx: {unresolved}" if unresolved else "")
            + ")"
        )
        elsewhere = accuracy.spheric_elsewhere(sweeps, tab, b["case"], b["dx [m]"])
        if elsewhere:
            parts[-1] += f", the same model {', '.join(elsewhere)}"
    for _, r in tab[peer].iterrows():
        worst = r["worst ratio"]
        missing = r.get("not computed") or ""
        if worst is None or worst != worst:
            verdict = f"not judged whole ({missing} could not be computed)" if missing else "not judged"
        else:
            verdict = f"worst ratio {worst:.3g}"
        parts.append(f"{accuracy.peer_name(r['case'])} at dx = {r['dx [m]']:g} m: {verdict}, {r['met']} met")
    for _, r in accuracy.spheric_failed(study).iterrows():
        parts.append(f"{r['driver']}: {r['status']} ({r['reason']})")
    misses = accuracy.spheric_misses(sweeps if sweeps is not None else pd.DataFrame(), study)
    if misses["ours_case"]:
        shared = ", ".join(misses["shared"]) or "none"
        alone = ", ".join(misses["ours"]) or "none"
        parts.append(f"missed by every code (ours and each peer): {shared}; missed by ours alone: {alone}")
    return [f"- SPHERIC Test 2 ({link_}): " + "; ".join(parts) + "."]


def peers_line(bench: pd.DataFrame, n: int = N_HEADLINE) -> list[str]:
    """Our best CPU driver against SPlisHSPlasH at the same N and neighbours (the Peers
    benchmark), per machine at N (else at the largest N both ran)."""
    if bench is None or bench.empty:
        return []
    from . import peers

    t = peers.peers_table(bench)
    out = []
    # one run per thread count (peers_table), fewest threads first
    for (machine, _), g in t.sort_values(["machine", "threads"]).groupby(["machine", "commit"], sort=False):
        ours = g[(g["code"] == peers.OURS) & g["ms per step"].notna()]
        theirs = g[g["code"].str.startswith("splishsplash") & g["ms per step"].notna()]
        common = sorted(set(ours["N"]) & set(theirs["N"]))
        if not common:
            continue
        at = n if n in common else common[-1]
        o = ours[ours["N"] == at].iloc[0]
        them = ", ".join(
            f"{PEER_WORDS.get(r['code'], r['code'])} {_ms(r['ms per step'])} ms ({r['time / ours']:.3g}x ours)"
            for _, r in theirs[theirs["N"] == at].sort_values("code", ascending=False).iterrows()
        )
        k = o["threads"]
        each = "threads not recorded" if k != k else f"{int(k)} thread{'s' if int(k) != 1 else ''} each"
        out.append(
            f"- Peers ({link('detail', PEERS_HEADING)}): on {machine} at N = {at:,} (the thesis cube at "
            f"h = 2 spacings, ~{o['neighbours']:.0f} neighbours, {each}), ours (numba-parallel, linear hash) "
            f"{_ms(o['ms per step'])} ms per step; {them}."
        )
    return out


def summary(
    frame: pd.DataFrame,
    machines: dict | None = None,
    sweeps: pd.DataFrame | None = None,
    peers_bench: pd.DataFrame | None = None,
    changes: Callable | None = None,
    n: int = N_HEADLINE,
    peer_study: pd.DataFrame | None = None,
) -> list[str]:
    """The summary's markdown lines (a heading, then at most ~30 lines, no table).

    ``frame``: :func:`analysis.load.load_results`' frame; ``machines``: its machine records;
    ``sweeps``: :func:`analysis.accuracy.load_sweeps`' frame; ``peers_bench``:
    :func:`analysis.peers.load_benchmarks`' frame; ``peer_study``: the peer study's rows
    (:func:`analysis.peers.load_study`); ``changes(commit)``: ``(git diff --stat
    summary line or "", None)`` or ``(None, why it cannot tell)``, by default
    :func:`code_changes` on this checkout; ``n``: the particle count of the answer."""
    changes = changes or code_changes
    machines = machines or {}
    pub = _published(n)
    thesis, hr = pub.get("moraitou2026"), pub.get("hrytsyshyn2023")
    refs = "; ".join(
        f"{name}: CPU {_pub(c)} ms, GPU {_pub(g)} ms, {_pub(c / g)}x"
        for name, ref in (("the thesis (Moraitou 2026)", thesis), ("Hrytsyshyn et al. 2023", hr))
        if ref
        for c, g in [ref]
    )
    lines = [
        "## Summary",
        "",
        f"The thesis's question, per machine at N = {n:,}: mean ms per step over steps 51-500 of the "
        f"protocol, from the runs the tables below show. Published figures: {refs or 'none at this N'}.",
        "",
    ]
    chosen, short = tables.headline(frame) if not frame.empty else (frame, [])
    missing, any_gpu, no_best = [], False, []
    # the machine with the newest run first: the first screen opens with the current code's figures
    dates = chosen.groupby("machine")["date"].max() if not chosen.empty else pd.Series(dtype=object)
    newest = dates.sort_values(ascending=False, kind="stable").index  # ties: by name
    for machine in newest:
        sel = chosen[chosen["machine"] == machine]
        ml, gpu = _machine_lines(machine, sel, machines.get(machine, {}), machine in short, n, pub, changes)
        lines += ml
        any_gpu |= gpu
        if not (sel["config"] == "best").any():
            no_best.append(machine)
    if no_best:
        missing.append(
            f"the best configuration (`BestConfig`, linear hash) has no result in the runs of "
            f"{', '.join(no_best)}, so the fastest CPU figure there is not the best configuration's"
        )
    shown = set(chosen["machine"]) if not chosen.empty else set()
    for machine in sorted(set(machines) - shown):
        missing.append(f"{machine}: no run to report (none finished, or every run was taken under load)")
    if not any_gpu:
        missing.insert(0, f"no GPU machine has run the protocol at N = {n:,} yet")
    if not frame.empty and "load_status" in frame:
        loaded = frame[frame["status"].eq("ok") & frame["load_status"].eq("loaded")]
        if len(loaded):
            missing.append(f"{len(loaded)} run(s) taken under load are kept out of the tables and this summary")
    acc = accuracy_lines(sweeps)
    lines += acc or ["- Accuracy: no sweep records of the validation scenes' default models (`make sweep`)."]
    lines += spheric_line(sweeps, peer_study)
    lines += peers_line(peers_bench, n) or ["- Peers: no Peers benchmark results (`make bench-peers`)."]
    if missing:
        lines.append(f"- Missing ({link('problems found', PROBLEMS_HEADING)}): " + "; ".join(missing) + ".")
    return lines + [""]
