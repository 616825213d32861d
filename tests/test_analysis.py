"""The analysis package on results from a real asv run (tests/fixtures/make_results.sh)."""

import ast
import itertools
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import plots, published, report, tables
from analysis.load import load_results

from helpers import write_asv_results

FIXTURE = Path(__file__).parent / "fixtures" / "results"


def raw_samples():
    """Per-step samples (ms) straight from the asv result files, without the loader."""
    out = {}
    for path in FIXTURE.glob("*/*.json"):
        if path.name == "machine.json":
            continue
        data = json.loads(path.read_text())
        row = dict(zip(data["result_columns"], data["results"]["bench_protocol.Protocol.track_step_time"]))
        combos = itertools.product(*[[ast.literal_eval(v) for v in p] for p in row["params"]])
        for (driver, n), s in zip(combos, row["samples"]):
            out[(data["commit_hash"], driver, n)] = np.array(s) * 1e3
    return out


@pytest.fixture(scope="module")
def loaded():
    return load_results(FIXTURE)


def test_loader_reads_every_run_and_flags_the_shortened_one(loaded):
    f = loaded.frame
    raw = raw_samples()
    assert len(f) == len(raw)
    full = f[f["full_protocol"]]
    assert set(full["driver"]) == {"numba-serial", "numba-parallel", "taichi-hostsort", "taichi"}
    assert set(full["steps"]) == {500} and set(full["warmup"]) == {50}
    assert all(len(s) == 450 for s in full["samples_ms"])
    short = f[~f["full_protocol"]]
    assert len(short) == 1 and short["steps"].iloc[0] == 40
    assert any("shortened protocol" in p for p in loaded.problems)
    # a Taichi run here is recorded with the arch it used, never as a GPU
    taichi = full[full["driver"].str.startswith("taichi")]
    assert set(taichi["arch"]) == {"taichi/x64"} and not taichi["is_gpu"].any()


def test_tables_hold_the_measured_values(loaded):
    sel = tables.latest(tables.ok_rows(loaded.frame))
    raw = raw_samples()
    commit = sel["commit"].iloc[0]
    t1 = tables.table_cpu(sel)
    s = raw[(commit, "numba-serial", 1000)]
    assert t1.loc[1000, "numba-serial mean ms"] == pytest.approx(s.mean())
    assert t1.loc[1000, "numba-serial min ms"] == pytest.approx(s.min())
    assert t1.loc[1000, "numba-serial max ms"] == pytest.approx(s.max())
    thesis = published.thesis_tables()
    assert t1.loc[75000, "thesis CPU mean ms"] == pytest.approx(
        thesis.query("implementation == 'cpu' and particles == 75000")["mean_ms"].iloc[0]
    )
    assert list(t1.index) == [1000, 5000, 10000, 25000, 50000, 75000]
    t2 = tables.table_gpu(sel)
    assert "taichi-hostsort [taichi/x64, CPU backend] mean ms" in t2.columns
    sp = tables.speedup(sel)
    expected = s.mean() / raw[(commit, "taichi-hostsort", 1000)].mean()
    # taichi/x64 is not a GPU: its ratio is a labelled column of its own, not the GPU pair
    assert sp.loc[1000, "numba-serial / taichi-hostsort [taichi/x64, CPU backend]"] == pytest.approx(expected)
    assert "faithful: numba-serial / taichi-hostsort" not in sp
    assert "best: fastest CPU / fastest GPU" not in sp
    assert sp.loc[1000, "thesis speedup"] == pytest.approx(0.80)


SOFTWARE = "taichi/vulkan (software: llvmpipe (LLVM 15.0.6, 256 bits))"


def _as(sel, arch, is_gpu):
    """The fixture's rows with the Taichi runs recorded on another arch."""
    out = sel.copy()
    taichi = out["kind"] == "gpu"
    out.loc[taichi, "arch"] = arch
    out.loc[taichi, "is_gpu"] = is_gpu
    return out


def test_a_best_configuration_is_labelled_by_what_its_run_recorded():
    from analysis.load import _best_name

    skin = {"hash": "linear", "skin": 0.25}
    assert _best_name("numba-parallel", skin, {"h": 0.5}, "prime") == "numba-parallel (linear hash, Verlet skin 0.5 h)"
    # a run from before the Verlet list was in the best configuration: no skin recorded
    assert _best_name("numba-parallel", {}, {"h": 1.0}, "linear") == "numba-parallel (linear hash)"
    assert _best_name("taichi", {"hash": "linear", "skin": 0.0}, None, "linear") == "taichi (linear hash)"


def test_software_vulkan_runs_are_labelled_and_never_a_gpu_pair(loaded, tmp_path):
    sel = tables.latest(tables.ok_rows(loaded.frame))
    raw = raw_samples()
    commit = sel["commit"].iloc[0]
    serial = raw[(commit, "numba-serial", 1000)].mean()
    hostsort = raw[(commit, "taichi-hostsort", 1000)].mean()
    soft = _as(sel, SOFTWARE, False)
    sp = tables.speedup(soft)
    col = f"numba-serial / taichi-hostsort [{SOFTWARE}, not a GPU]"
    assert sp.loc[1000, col] == pytest.approx(serial / hostsort)
    assert not any(c.startswith(("faithful", "best")) for c in sp.columns)
    t2 = tables.table_gpu(soft)
    assert f"taichi [{SOFTWARE}, not a GPU] mean ms" in t2.columns
    # the same runs on a real GPU do form the GPU pair
    sp = tables.speedup(_as(sel, "taichi/vulkan", True))
    assert sp.loc[1000, "faithful: numba-serial / taichi-hostsort"] == pytest.approx(serial / hostsort)
    assert sp.loc[1000, "faithful GPU arch"] == "taichi/vulkan"
    # and the comparison's GPU pairs hold real GPU runs only (the fixture has N = 1000)
    cmp_soft = tables.comparison(soft, n=1000)
    assert not any(i.startswith("ours, faithful") or i.startswith("ours, best") for i in cmp_soft.index)
    oncpu = [i for i in cmp_soft.index if i.startswith("ours, GPU code on a CPU")]
    assert oncpu and all("not a GPU" in i for i in oncpu)
    assert cmp_soft.loc[oncpu[0], "CPU ms"] == pytest.approx(serial)
    fig = plots.bars(soft, ["gpu"], "t", tmp_path / "f.png")
    assert fig.exists()
    assert tables.label("taichi", SOFTWARE) == f"taichi [{SOFTWARE}, not a GPU]"


def test_an_old_vulkan_record_without_its_device_is_not_a_gpu():
    from analysis.load import _arch

    assert _arch("taichi", {"arch": "taichi/vulkan", "is_gpu": True}) == ("taichi/vulkan (device not recorded)", False)
    assert _arch("taichi", {"arch": "taichi/vulkan", "is_gpu": True, "device_type": "discrete"}) == (
        "taichi/vulkan",
        True,
    )
    assert _arch("taichi", {"arch": SOFTWARE, "is_gpu": False, "device_type": "cpu"}) == (SOFTWARE, False)


def test_report_writes_readme_tables_and_figures(tmp_path):
    problems = report.build(FIXTURE, tmp_path)
    text = (tmp_path / "README.md").read_text()
    assert "Table 1" in text and "Table 2" in text and "No GPU ran here" in text
    assert "taichi/x64, CPU backend" in text
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) >= 4 and all((tmp_path / p).stat().st_size > 10_000 for p in pngs)
    assert (tmp_path / next(p.name for p in tmp_path.glob("table1_cpu-*.csv"))).exists()
    assert any("shortened" in p for p in problems)


def test_bad_results_are_reported_not_fatal(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(FIXTURE, results)
    mdir = next(p.parent for p in results.glob("*/machine.json"))
    (mdir / "deadbeef-broken.json").write_text("{not json")
    (mdir / "cafef00d-old.json").write_text(json.dumps({"version": 1, "results": {}}))
    loaded = load_results(results)
    assert any("deadbeef-broken.json" in p and "corrupt" in p for p in loaded.problems)
    assert any("cafef00d-old.json" in p and "version 1" in p for p in loaded.problems)
    report.build(results, tmp_path / "out")
    assert (mdir / "deadbeef-broken.json").exists()  # never deleted


def test_missing_results_give_a_clear_message(tmp_path, capsys):
    assert report.main(["--results", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no benchmark results" in err and "no results folder" in err


def test_accuracy_section_from_a_real_quick_sweep(tmp_path, quick_study):
    from analysis import accuracy

    sweeps, _ = quick_study  # every sweep of the study the report is about, --quick
    df, problems = accuracy.load_sweeps(sweeps)
    assert problems == [] and len(df) == 2 + 4 + 3 + 4
    st = accuracy.stability_table(df)
    row = st[st["scene"] == "hydrostatic"].iloc[0]
    assert row["largest stable dt"] == 0.005 and row["smallest unstable dt"] == 0.02
    assert row["predicted dt (min of CFL, viscous, force)"] == pytest.approx(0.25 * 0.5 / 100.0)
    ch = accuracy.cheapest(df)
    assert list(ch["scene"]) == ["hydrostatic", "hydrostatic", "dam-break", "thesis-cube"]
    assert ch["cases"].min() >= 1
    lad = accuracy.ladder_table(df)
    assert set(lad["scene"]) == {"hydrostatic", "dam-break", "spheric-test2"} and len(lad) == 4
    # the quick Test 2 rung (dx = 0.08, 0.05 s) is tabled with its metrics, too short to judge
    t2 = accuracy.spheric_table(df)
    assert len(t2) == 1 and t2["worst ratio"].isna().all() and t2.loc[0, "met"].endswith("of 10")
    rec = df[df["scene"] == "spheric-test2"].iloc[0]
    assert t2.loc[0, "ms/step"] == pytest.approx(rec["cost_ms_per_sim_s"] * rec["t_sim"] / rec["steps"])
    assert t2.loc[0, "fluid particle-steps/s"] == pytest.approx(rec["n"] * 1e3 / t2.loc[0, "ms/step"])
    # a peer's Test 2 run (here the same record relabelled) is a row of its own, its walls theirs
    peer = df[df["scene"] == "spheric-test2"].assign(sweep="peers", driver="splishsplash-wcsph", n_wall=0)
    both = accuracy.spheric_table(df, peer)
    assert len(both) == 2 and both["case"].str.contains("splishsplash-wcsph (peer", regex=False).sum() == 1
    assert both["fluid + wall particles"].str.endswith("+ theirs").sum() == 1
    from analysis import summary

    (line,) = summary.spheric_line(df, peer)  # the first screen's Test 2 verdict
    assert "0 of 2 finished cases meet all 10 tolerances" in line and "splishsplash-wcsph at dx = 0.08 m" in line
    assert "ours closest" not in line  # too short to judge: no worst ratio of ours
    # the quick study's still tank (the ladder's foot, pinned by the sweep) is a
    # convergence row, with both still-tank metrics
    hs = accuracy.hydrostatic_convergence(df)
    assert list(hs["model"]) == ["foot"] and list(hs["N"]) == [1000]
    assert hs["per-particle error"].notna().all() and hs["profile error"].notna().all()
    stiff = accuracy.stiffness_table(df)
    assert set(stiff["scene"]) == {"hydrostatic", "thesis-cube"}
    assert not stiff["predicted stable"].any()  # k >= 1e3 at dt = 0.005 s: beyond the bound
    report.build(FIXTURE, tmp_path / "out", sweeps)
    text = (tmp_path / "out" / "README.md").read_text()
    assert "Stability boundary" in text and "Stiffness at the thesis" in text
    assert "The model ladder" in text and "cheapest configuration that meets each tolerance" in text
    assert "SPHERIC Test 2: the MARIN dam break against the experiment" in text
    assert "SPHERIC Test 2: speed" in text and "theirs, not measured by this suite" in text
    assert "NVIDIA H100 NVL" in text  # the published anchors, with their GPU
    for fig in ("fig_stability_hydrostatic", "fig_stiffness", "fig_dam_break_fronts", "fig_spheric_series"):
        assert (tmp_path / "out" / f"{fig}.png").exists()


def test_the_first_screen_judges_a_default_model_at_every_n_a_sweep_ran_it(quick_study):
    from analysis import accuracy, summary

    df, _ = accuracy.load_sweeps(quick_study[0])
    scene, key, tol = next((s, k, t) for s, k, t, _ in accuracy.TOLERANCES if len(summary.default_runs(df, s)))
    default = df.loc[summary.default_runs(df, scene).index[:1]]  # the record's own columns
    n0 = int(default["n"].iloc[0])

    def run(n, value, **changes):
        return default.assign(sweep="ladder", n=n, status="ok", metrics=[{key: value}], **changes)

    # the same model run by the ladder at another N is judged with the default series;
    # another model at a third N, or the same model at an N the series has, is not
    twin = run(8 * n0, 3.25 * tol)
    other = run(27 * n0, 0.5 * tol, precision="f64" if default["precision"].iloc[0] != "f64" else "f32")
    again = run(n0, 0.25 * tol)
    lines = summary.accuracy_lines(pd.concat([df, twin, other, again], ignore_index=True))
    (line,) = [x for x in lines if x.lstrip().startswith(f"- {scene} ")]
    assert f"{8 * n0:,} ({3.25 * tol:.3g})" in line and f"{n0:,}" in line
    assert f"{27 * n0:,}" not in line and f"({0.25 * tol:.3g})" not in line
    (before,) = [x for x in summary.accuracy_lines(df) if x.lstrip().startswith(f"- {scene} ")]
    assert f"{8 * n0:,}" not in before


def test_spheric_speed_from_a_records_cost():
    from analysis import accuracy

    row = {"steps": 400, "t_sim": 0.1, "cost_ms_per_sim_s": 2.0e5, "n": 10_000, "threads": 2.0}
    speed = accuracy.spheric_speed(row)
    # 0.1 simulated s at 2e5 ms per simulated s = 20 s wall over 400 steps
    assert speed["ms/step"] == pytest.approx(50.0) and speed["wall s per sim s"] == pytest.approx(200.0)
    assert speed["fluid particle-steps/s"] == pytest.approx(2.0e5) and speed["threads"] == 2
    blank = accuracy.spheric_speed({**row, "steps": 0, "threads": float("nan")})
    assert math.isnan(blank["ms/step"]) and blank["threads"] is None


def test_the_test2_figure_keeps_the_runs_that_nearly_met_the_tolerances():
    from analysis import accuracy

    worst = [1.9, 40.0, 5.0, None, 6.0, 2.5, 3.0, 4.0, 5.5]
    runs = pd.DataFrame({"metrics": [{"worst_ratio": w} for w in worst]})
    near = accuracy.near_runs(runs, near=3.0, most=6)
    # within 3 x 1.9 = 5.7, lowest first, six at most: 6.0, 40 and the unjudged run left out
    assert [m["worst_ratio"] for m in near["metrics"]] == [1.9, 2.5, 3.0, 4.0, 5.0, 5.5]
    unjudged = pd.DataFrame({"metrics": [{"worst_ratio": None}] * 2})
    assert len(accuracy.near_runs(unjudged)) == 2  # nothing judged: every run is shown


def test_what_the_test2_runs_miss_is_read_from_the_table():
    tab = pd.DataFrame(
        {
            "arrival x=1.488 [s]": [0.058, 0.064],
            "arrival x=0.992 [s]": [0.040, 0.054],
            "P1 peak ratio": [1.1, 3.5],
            "P1 plateau ratio": [1.15, 1.3],
        }
    )
    (text, _) = report._spheric_misses(tab)
    assert "at x = 1.488 m every one of the 2 runs arrives late, by 58-64 ms (0 within 30 ms)" in text
    assert "1.10-3.50x the experiment's (1 of 2 within 25 %)" in text and "within 20 % in 1 of 2" in text
    assert "not one that a rung of the ladder fixes" in text
    tab.loc[0, "arrival x=0.992 [s]"] = -0.01  # one run early and within the tolerance: no such claim
    (text, _) = report._spheric_misses(tab)
    assert "late or early" in text and "a rung of the ladder" not in text


def test_test2_protocol_runs_are_tabled_with_the_arch_they_ran_on(tmp_path):
    from analysis.load import spheric_benchmarks

    mdir = tmp_path / "m1"
    (mdir / "sphbench-records").mkdir(parents=True)
    (mdir / "machine.json").write_text(json.dumps({"machine": "m1", "version": 1}))
    for commit, date in (("aaaaaaaa11", 1.7e12), ("bbbbbbbb22", 1.75e12)):
        (mdir / f"{commit[:8]}-env.json").write_text(json.dumps({"commit_hash": commit, "date": date}))
        for driver, arch, ms in (("numba-parallel", "cpu", 20.0), ("taichi", "taichi/x64", 60.0)):
            rec = {
                "driver": driver,
                "n": 10850,
                "commit": commit,
                "env_name": "env",
                "config": "spheric-test2",
                "steps": 200,
                "mean_ms": ms if commit.startswith("b") else 9 * ms,
                "diverged": False,
                "scene": {"h": 0.08, "spacing_factor": 0.5},
                "driver_info": {"arch": arch, "threads": 2, "n_fluid": 10850, "n_wall": 16090},
                "wall_s_per_sim_s": ms / 1e3 / 2e-4,
                "fluid_particle_steps_per_s": 10850 / (ms / 1e3),
                "load": None,
            }
            name = f"{commit[:8]}-env-{driver}-spheric-test2-dx0.04-10850.record"
            (mdir / "sphbench-records" / name).write_text(json.dumps(rec))
    df, problems = spheric_benchmarks(tmp_path)
    assert not problems and len(df) == 4 and set(df["dx"]) == {0.04}
    text = "\n".join(report._spheric_protocol(tmp_path))
    # the newest commit's runs only, each with the arch it used
    assert "commit `bbbbbbbb`" in text and "aaaaaaaa" not in text
    assert "taichi [taichi/x64, CPU backend]" in text and "10,850 + 16,090" in text
    newest = df[df["commit"] == "bbbbbbbb"].set_index("driver")
    assert newest.loc["taichi", "mean_ms"] == 60.0 and newest.loc["numba-parallel", "wall_s_per_sim_s"] == 100.0
    assert "No asv `SphericTest2` results" in "\n".join(report._spheric_protocol(tmp_path / "none"))
    # a results file of `make bench-spheric` alone is not taken for a broken protocol file
    only = {"bench_protocol.SphericTest2.track_wall_particles": [[16090], [["'taichi'"], ["0.04"]]]}
    write_asv_results(mdir / "cccccccc-env.json", "cccccccc33", 1.76e12, only, env_name="env")
    assert not any("cccccccc" in p for p in load_results(tmp_path).problems)


def test_the_published_spheric_anchors_are_theirs_with_consistent_figures():
    a = published.spheric_anchors()
    assert list(a["dx_m"]) == [0.02, 0.01] and (a["gpu"] == "NVIDIA H100 NVL").all()
    np.testing.assert_allclose(a["ms_per_step"], 1e3 * a["runtime_s"] / a["steps"], rtol=1e-4)
    np.testing.assert_allclose(a["s_per_sim_s"], a["runtime_s"] / a["sim_s"], rtol=1e-4)
    assert "tomashalada/sph-benchmarks" in published.citation("spheric_test2_anchors.csv")


def test_a_machine_with_only_shortened_runs_gets_its_own_warned_section(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(FIXTURE, results)
    src = next(p.parent for p in results.glob("*/machine.json"))
    short = results / "quick-machine"
    short.mkdir()
    machine = json.loads((src / "machine.json").read_text())
    (short / "machine.json").write_text(json.dumps({**machine, "machine": "quick-machine"}))
    for path in src.glob("*.json"):  # only the shortened (40-step) run moves over
        if path.name != "machine.json":
            data = json.loads(path.read_text())
            steps = dict(zip(data["result_columns"], data["results"]["bench_protocol.Protocol.track_protocol_steps"]))
            if steps["result"] and steps["result"][0] == 40:
                shutil.copy(path, short / path.name)
    assert len(list(short.glob("*.json"))) == 2
    report.build(results, tmp_path / "out")
    text = (tmp_path / "out" / "README.md").read_text()
    assert "## Results on fixture-machine" in text and "## Results on quick-machine" in text
    assert "SHORTENED PROTOCOL ONLY on quick-machine" in text
    assert "SHORTENED PROTOCOL ONLY on fixture-machine" not in text


def _with_best_config(tmp_path, factor=0.5):
    """The fixture with a BestConfig copy of its numba-parallel runs, every sample
    ``factor`` times the thesis-faithful one (records marked config "best")."""
    root = tmp_path / "results"
    shutil.copytree(FIXTURE, root)
    for path in root.glob("*/*.json"):
        if path.name == "machine.json":
            continue
        data = json.loads(path.read_text())
        cols = data["result_columns"]
        for key in [k for k in data["results"] if k.startswith("bench_protocol.Protocol.")]:
            row = dict(zip(cols, data["results"][key]))
            drivers = [ast.literal_eval(v) for v in row["params"][0]]
            keep = [i for i, d in enumerate(drivers) if d == "numba-parallel"]
            if not keep:
                continue
            n_ns = len(row["params"][1])
            idx = [i * n_ns + j for i in keep for j in range(n_ns)]
            new = dict(row, params=[[row["params"][0][i] for i in keep], row["params"][1]])
            for col in (
                "result",
                "samples",
                "stats_ci_99_a",
                "stats_ci_99_b",
                "stats_q_25",
                "stats_q_75",
                "stats_number",
                "stats_repeat",
            ):
                if isinstance(new.get(col), list):
                    new[col] = [new[col][i] for i in idx]
            if key.endswith("track_step_time"):
                new["samples"] = [[s * factor for s in ss] if ss else ss for ss in new["samples"]]
            data["results"][key.replace(".Protocol.", ".BestConfig.")] = [new.get(c) for c in cols]
        path.write_text(json.dumps(data))
    for rec_path in root.glob("*/sphbench-records/*-numba-parallel-*.record"):
        rec = json.loads(rec_path.read_text())
        rec["config"] = "best"
        rec["driver_info"] = dict(rec.get("driver_info") or {}, hash="linear")
        rec_path.with_name(rec_path.name.replace("numba-parallel", "numba-parallel-linear")).write_text(json.dumps(rec))
    return root


def test_best_configuration_rows_are_labelled_and_used_for_the_best_pair(tmp_path):
    loaded = load_results(_with_best_config(tmp_path))
    f = loaded.frame
    best = f[f["config"] == "best"]
    assert len(best) and set(best["driver"]) == {"numba-parallel (linear hash)"}
    assert set(best["hash"].dropna()) == {"linear"} and set(best["kind"]) == {"cpu"}
    thesis = f[(f["config"] == "thesis") & (f["driver"] == "numba-parallel")]
    for _, b in best.iterrows():  # its own samples, not the thesis-faithful run's
        t = thesis[(thesis["commit"] == b["commit"]) & (thesis["n"] == b["n"])].iloc[0]
        if b["status"] == "ok":
            assert b["mean_ms"] == pytest.approx(0.5 * t["mean_ms"])
    sel = tables.latest(tables.ok_rows(f))
    t1 = tables.table_cpu(sel)
    assert "numba-parallel (linear hash) mean ms" in t1 and "numba-parallel mean ms" in t1
    assert (best["status"] == "ok").any()
    cpu_best = sel[sel["kind"] == "cpu"]["mean_ms"].min()
    assert cpu_best == pytest.approx(sel[sel["driver"] == "numba-parallel (linear hash)"]["mean_ms"].min())


def _peers_run(mdir, commit, date, threads, ms, codes, ns):
    """One Peers benchmark run (asv file + our records) of ``commit`` at ``threads``."""
    combos = list(itertools.product(codes, ns))
    params = [[repr(c) for c in codes], [str(n) for n in ns]]
    results = {
        f"bench_peers.Peers.track_{k}": [[f(c, n) for c, n in combos], params]
        for k, f in (
            ("ms_per_step", lambda c, n: ms[(c, n)]),
            ("neighbours_mean", lambda c, n: 28.0),
            ("threads", lambda c, n: threads),
            ("steps", lambda c, n: 500),
        )
    }
    write_asv_results(mdir / f"{commit[:8]}-existing.json", commit, date, results)
    for c, n in combos:
        rec = {
            "code": c,
            "driver": c,
            "n": n,
            "commit": commit,
            "env_name": None,
            "diverged": ms[(c, n)] is None,
            "divergence": "3 particle(s) left the box" if ms[(c, n)] is None else None,
            "peer": {"version": "2.19.0"} if "splish" in c else None,
        }
        (mdir / "sphbench-records" / f"{commit[:8]}-env-peers-{c}-{n}.record").write_text(json.dumps(rec))


def test_peers_table_from_a_peers_benchmark_file(tmp_path):
    from analysis import peers, summary

    mdir = tmp_path / "results" / "m1"
    (mdir / "sphbench-records").mkdir(parents=True)
    (mdir / "machine.json").write_text(json.dumps({"machine": "m1", "version": 1}))
    commit = "abcdef0123456789"
    codes, ns = ["numba-parallel-linear", "splishsplash-wcsph", "splishsplash-dfsph"], [1000, 8000]
    ms = {
        ("numba-parallel-linear", 1000): 2.0,
        ("numba-parallel-linear", 8000): 10.0,
        ("splishsplash-wcsph", 1000): 3.0,
        ("splishsplash-wcsph", 8000): 25.0,
        ("splishsplash-dfsph", 1000): None,
        ("splishsplash-dfsph", 8000): 40.0,
    }
    _peers_run(mdir, commit, 1.7e12, 2, ms, codes, ns)
    df, problems = peers.load_benchmarks(tmp_path / "results")
    assert not problems and len(df) == 6
    t = peers.peers_table(df).set_index(["N", "code"])
    assert t.loc[(8000, "splishsplash-wcsph"), "time / ours"] == pytest.approx(2.5)
    assert t.loc[(1000, "numba-parallel-linear"), "time / ours"] == pytest.approx(1.0)
    assert t.loc[(1000, "splishsplash-dfsph"), "status"].startswith("diverged")
    # a newer run on one thread each is shown beside the two-thread run, an older
    # two-thread run is not: the newest run per thread count
    _peers_run(mdir, "1111111122222222", 1.75e12, 1, {k: v and 2 * v for k, v in ms.items()}, codes, ns)
    _peers_run(mdir, "3333333344444444", 1.6e12, 2, {k: v and 9 * v for k, v in ms.items()}, codes, ns)
    df, problems = peers.load_benchmarks(tmp_path / "results")
    t = peers.peers_table(df)
    assert not problems and set(t["commit"].str[:8]) == {"abcdef01", "11111111"} and len(t) == 12
    one = t[(t["commit"].str.startswith("1111")) & (t["N"] == 8000)].set_index("code")
    assert one.loc["splishsplash-wcsph", "time / ours"] == pytest.approx(2.5)
    assert one.loc["numba-parallel-linear", "ms per step"] == pytest.approx(20.0)
    lines = summary.peers_line(df, n=8000)
    assert len(lines) == 2 and "1 thread each" in lines[0] + lines[1] and "2 threads each" in lines[0] + lines[1]
    # and the main loader does not take the peers file for a broken protocol file
    assert not any("track_step_time" in p for p in load_results(tmp_path / "results").problems)


def test_peers_spheric_table_from_a_peers_benchmark_file(tmp_path):
    """PeersSphericTest2's results and records (a peer's keyed by its fluid particles, ours the
    SphericTest2 record it reuses) read without problems; cost per simulated s over ours."""
    from analysis import peers

    mdir = tmp_path / "results" / "m1"
    (mdir / "sphbench-records").mkdir(parents=True)
    (mdir / "machine.json").write_text(json.dumps({"machine": "m1", "version": 1}))
    commit = "abcdef0123456789"
    codes = ["numba-parallel-linear", "splishsplash-wcsph", "pysph-wcsph"]
    wall = {"numba-parallel-linear": 12.0, "splishsplash-wcsph": 33.0, "pysph-wcsph": None}
    params = [[repr(c) for c in codes], ["0.04"]]
    results = {
        f"bench_peers.PeersSphericTest2.track_{k}": [[f(c) for c in codes], params]
        for k, f in (
            ("ms_per_step", lambda c: wall[c] and wall[c] / 4),
            ("wall_s_per_sim_s", lambda c: wall[c]),
            ("fluid_particle_steps_per_s", lambda c: wall[c] and 1e6 / wall[c]),
            ("threads", lambda c: 2),
        )
    }
    write_asv_results(mdir / f"{commit[:8]}-existing.json", commit, 1.7e12, results)
    quiet = {"before": {"others": 0.0, "steal": 0.0}, "during": {"others": 0.01, "steal": 0.0, "wall_s": 5.0}}
    recs = {
        "numba-parallel-spheric-test2-dx0.04-10850": {
            "driver": "numba-parallel",
            "config": "spheric-test2",
            "n": 10850,
            "steps": 200,
            "scene": {"h": 0.052, "spacing_factor": 0.04 / 0.052},
            "driver_info": {"n_fluid": 9000},
            "load": quiet,
        },
        "peers-t2-splishsplash-wcsph-dx0.04-0": {
            "code": "splishsplash-wcsph",
            "driver": "splishsplash-wcsph",
            "dx": 0.04,
            "n_fluid": 9100,
            "steps": 130,
            "peer": {"version": "2.13.0"},
            "load": {**quiet, "own": "this process and its children"},
        },
        "peers-t2-pysph-wcsph-dx0.04-0": {  # an older check: the peer's own process counted as others'
            "code": "pysph-wcsph",
            "driver": "pysph-wcsph",
            "dx": 0.04,
            "n_fluid": 9360,
            "steps": 0,
            "diverged": True,
            "divergence": "NaN",
            "peer": {"version": "1.0b2"},
            "load": {**quiet, "during": {"others": 0.95, "steal": 0.0, "wall_s": 5.0}},
        },
    }
    for name, rec in recs.items():
        rec.update(commit=commit, env_name=None)
        (mdir / "sphbench-records" / f"{commit[:8]}-env-{name}.record").write_text(json.dumps(rec))
    df, problems = peers.load_spheric_benchmarks(tmp_path / "results")
    assert not problems and len(df) == 3
    t = peers.spheric_table(df).set_index("code")
    assert t.loc["splishsplash-wcsph", "wall per sim s / ours"] == pytest.approx(33.0 / 12.0)
    assert t.loc["numba-parallel-linear", "fluid particles"] == 9000  # from the SphericTest2 record
    assert t.loc["splishsplash-wcsph", "fluid particles"] == 9100 and t.loc["splishsplash-wcsph", "version"] == "2.13.0"
    assert t.loc["numba-parallel-linear", "load"] == "quiet" and t.loc["splishsplash-wcsph", "load"] == "quiet"
    assert t.loc["pysph-wcsph", "load"].startswith("not comparable")
    assert t.loc["pysph-wcsph", "status"] == "diverged: NaN" and np.isnan(t.loc["pysph-wcsph", "wall per sim s / ours"])
    # the protocol's loader names none of these records unreadable
    assert not any("sphbench-records" in p for p in load_results(tmp_path / "results").problems)


def test_spheric_elsewhere_names_the_closest_models_other_spacings():
    """The first screen's closest Test 2 model says how it did at its other spacings:
    judged there (worst ratio), or failed (a diverged record of the same label)."""
    from analysis import accuracy

    tab = pd.DataFrame(
        {
            "case": ["Adami no-slip", "Adami no-slip", "DBC", "splishsplash-dfsph" + accuracy.PEER_MARK],
            "dx [m]": [0.04, 0.02, 0.03, 0.03],
            "worst ratio": [2.5, 7.0, 4.0, 9.0],
            "met": ["6 of 10", "3 of 10", "5 of 10", "0 of 10"],
        }
    )
    df = pd.DataFrame(
        {
            "scene": ["spheric-test2", "spheric-test2", "spheric-test2", "dam-break"],
            "status": ["diverged", "diverged", "ok", "diverged"],
            "sweep": ["ladder", "ladder", "ladder", "ladder"],
            "label": ["Adami no-slip", "Adami no-slip", "Adami no-slip", "Adami no-slip"],
            "p_dx": [0.03, 0.03, 0.04, 0.05],
            "reason": ["NaN in the state", "NaN in the state", None, "left the box"],
        }
    )
    got = accuracy.spheric_elsewhere(df, tab, "Adami no-slip", 0.04)
    assert got == ["at dx = 0.03 m diverged (NaN in the state)", "at dx = 0.02 m worst ratio 7, 3 of 10 met"]
    assert accuracy.spheric_elsewhere(None, tab, "DBC", 0.03) == []
    # the peer's row is never taken for ours
    assert accuracy.spheric_elsewhere(None, tab, "splishsplash-dfsph" + accuracy.PEER_MARK, 0.04) == []
