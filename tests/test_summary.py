"""The report's summary (analysis/summary.py) and its tables, on the fixture asv results
(tests/fixtures/results: a real asv run at N = 1000, Taichi on its CPU backend).

Variants of the fixture are made by editing copies of its files the way other machines
would have written them: the runs relabelled to N = 75,000 (the summary's N), a second
machine whose Taichi runs ran on a CUDA GPU, a run whose record says it was taken under
load.  The timings stay the fixture's real samples.
"""

import json
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from analysis import report, summary, tables
from analysis.load import load_results
from sph_core.bench.floor import SCENES as FLOOR_SCENES

FIXTURE = Path(__file__).parent / "fixtures" / "results"
MACHINE = "fixture-machine"
FULL = "352934ea"  # the fixture's full-protocol commit (the other one is shortened)


def NO_CHANGE(commit):  # a git check that finds nothing changed
    return "", None


QUIET = {
    "cores": 2,
    "before": {"load1": 0.1, "steal": 0.0, "others": 0.01, "window_s": 0.2},
    "during": {"steal": 0.0, "others": 0.02, "wall_s": 3.0},
    "after": {"load1": 0.9, "steal": 0.0, "others": 0.01, "window_s": 0.2},
}
LOADED = {**QUIET, "during": {"steal": 0.0, "others": 0.61, "wall_s": 3.0}}


def _results(tmp_path, n=None) -> Path:
    """A copy of the fixture results; ``n``: every run relabelled to that particle count."""
    root = tmp_path / "results"
    shutil.copytree(FIXTURE, root)
    if n is not None:
        for path in root.glob("*/*.json"):
            if path.name == "machine.json":
                continue
            data = json.loads(path.read_text())
            i = data["result_columns"].index("params")
            for row in data["results"].values():
                row[i] = [row[i][0], [str(n)]]
            path.write_text(json.dumps(data))
        _edit_records(root, lambda rec: rec.update(n=n))
    return root


def _edit_records(root: Path, fn, machine=MACHINE):
    for path in (root / machine / "sphbench-records").glob("*.record"):
        rec = json.loads(path.read_text())
        fn(rec)
        path.write_text(json.dumps(rec))


def _add_gpu_machine(root: Path, name="gpu-machine") -> Path:
    """A second machine: the fixture's runs, its Taichi runs recorded on a CUDA GPU."""
    shutil.copytree(root / MACHINE, root / name)
    mfile = root / name / "machine.json"
    mfile.write_text(json.dumps({**json.loads(mfile.read_text()), "machine": name, "gpu": "NVIDIA H100 80GB HBM3"}))

    def on_cuda(rec):
        if rec["driver"].startswith("taichi"):
            rec["driver_info"] = {
                **rec["driver_info"],
                "arch": "taichi/cuda",
                "is_gpu": True,
                "device": "NVIDIA H100 80GB HBM3",
                "device_type": "discrete",
            }

    _edit_records(root, on_cuda, name)
    return root / name


def _ratio(theirs, ours) -> str:
    return f"{theirs / ours:.3g}x"


def _text(lines) -> str:
    return "\n".join(lines)


def test_summary_of_a_machine_without_a_gpu_says_so_in_words(tmp_path):
    loaded = load_results(_results(tmp_path, n=75000))
    lines = summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE)
    text = _text(lines)
    assert lines[0] == "## Summary" and len(lines) <= 32
    assert not any(line.startswith("|") for line in lines)  # no table in the summary
    # the fixture's Taichi runs are on taichi/x64: CPU timings of the GPU code, never a GPU
    assert "**No GPU ran here.**" in text and "`taichi/x64`" in text
    assert "Fastest GPU" not in text and "Speedup: none" in text
    assert "no GPU machine has run the protocol at N = 75,000 yet" in text
    # the published figures beside ours, and the newest full-protocol run named and linked
    assert "16.55x" in text and "69x" in text
    full = loaded.frame[loaded.frame["commit"].str.startswith(FULL)]
    assert f"commit `{FULL}`, dated {full['date'].max():%Y-%m-%d %H:%M}" in text
    assert f"(#results-on-{MACHINE}-commit-{FULL})" in text
    sel = full[(full["kind"] == "cpu") & full["status"].eq("ok")]
    best = sel.loc[sel["mean_ms"].idxmin()]
    assert f"Fastest CPU: {best['driver']} (" in text
    assert f"{_ratio(863.6741, best['mean_ms'])} faster than the thesis (863.67 ms)" in text
    # the fixture itself has no run at 75,000 particles: said so, nothing made up
    raw = load_results(FIXTURE)
    at75 = _text(summary.summary(raw.frame, raw.machines, changes=NO_CHANGE))
    assert "Not measured at N = 75,000 (largest N here: 1,000)" in at75 and "Fastest CPU" not in at75


def test_summary_of_a_machine_with_a_gpu_and_one_without(tmp_path):
    root = _results(tmp_path, n=75000)
    _add_gpu_machine(root)
    loaded = load_results(root)
    lines = summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE)
    text = _text(lines)
    cpu_part = text[text.index(f"**{MACHINE}**") : text.index("**gpu-machine**")]
    gpu_part = text[text.index("**gpu-machine**") : text.index("- Accuracy")]
    f = tables.headline(loaded.frame)[0]
    g = f[(f["machine"] == "gpu-machine") & (f["n"] == 75000)]
    cpu_ms = g[g["kind"] == "cpu"]["mean_ms"].min()
    gpu = g[g["kind"] == "gpu"].sort_values("mean_ms").iloc[0]
    assert f"Fastest GPU: {gpu['driver']} on `taichi/cuda`, device NVIDIA H100 80GB HBM3" in gpu_part
    assert f"Speedup, fastest CPU / fastest GPU: {cpu_ms / gpu['mean_ms']:.3g}x" in gpu_part
    assert "thesis-faithful numba-serial / taichi-hostsort" in gpu_part
    assert "No GPU ran here" not in gpu_part
    # the machine without a GPU keeps its words, and nothing is "missing" a GPU machine
    assert "**No GPU ran here.**" in cpu_part and "Fastest GPU" not in cpu_part
    assert "no GPU machine has run" not in text
    assert len(lines) <= 32


def test_a_loaded_run_is_marked_and_kept_out_of_the_headline(tmp_path):
    root = _results(tmp_path, n=75000)
    loaded = load_results(root)
    f = loaded.frame[loaded.frame["commit"].str.startswith(FULL)]
    cpu = f[f["kind"] == "cpu"].sort_values("mean_ms")
    fastest, second = cpu["driver"].iloc[0], cpu["driver"].iloc[1]
    # older records have no load: "load not recorded", never loaded
    assert set(loaded.frame["load_status"]) == {"load not recorded"}
    assert "load not recorded" in _text(summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE))

    def mark(rec):  # the fastest CPU driver's full-protocol run was taken under load
        is_it = rec["driver"] == fastest and rec["commit"].startswith(FULL)
        rec["load"] = LOADED if is_it else QUIET

    _edit_records(root, mark)
    loaded = load_results(root)
    row = loaded.frame[(loaded.frame["driver"] == fastest) & loaded.frame["commit"].str.startswith(FULL)]
    assert list(row["load_status"]) == ["loaded"]
    assert "other processes used 61% of the CPU time during the timed steps" in row["load_why"].iloc[0]
    text = _text(summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE))
    assert f"Fastest CPU: {second} (" in text and f"Fastest CPU: {fastest} (" not in text
    assert "1 run(s) taken under load are kept out" in text
    report.build(root, tmp_path / "out")
    readme = (tmp_path / "out" / "README.md").read_text()
    problems = readme[readme.index("## Problems found") :]
    assert f"taken under load, so kept out of the tables and the summary: {fastest} N=75000" in problems
    section = readme[readme.index(f"## Results on {MACHINE}") : readme.index("## Hardware")]
    assert f"**Taken under load, so left out of this section:** {fastest} N=75000" in section
    table1 = section[section.index("### Table 1") : section.index("### Table 2")]
    assert f"| {fastest} ms" not in table1 and f"| {second} ms" in table1


def _git(repo, *args):
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout.strip()


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_code_changed_since_the_results_is_warned(tmp_path, monkeypatch):
    repo = tmp_path / "repo"
    (repo / "sph_core").mkdir(parents=True)
    _git(repo, "init", "-q")
    _git(repo, "config", "user.email", "t@example.com")
    _git(repo, "config", "user.name", "t")
    (repo / "sph_core" / "physics.py").write_text("K = 1\n")
    (repo / "README.md").write_text("words\n")
    _git(repo, "add", ".")
    _git(repo, "commit", "-qm", "measured")
    measured = _git(repo, "rev-parse", "HEAD")
    loaded = load_results(FIXTURE)
    frame = loaded.frame.assign(commit=measured)  # the fixture's runs, of that commit

    def text():
        return _text(
            summary.summary(frame, loaded.machines, n=1000, changes=lambda c: summary.code_changes(c, repo=repo))
        )

    (repo / "README.md").write_text("other words\n")  # not the timed code: no warning
    _git(repo, "commit", "-qam", "docs")
    assert "The timed code changed" not in text() and "could not be checked" not in text()
    (repo / "sph_core" / "physics.py").write_text("K = 2\n")  # the timed code, uncommitted
    warned = text()
    assert f"**The timed code changed since `{measured[:8]}`**" in warned
    assert "1 file changed" in warned and "`make bench` refreshes them" in warned
    # no such commit here, or no git at all: said so, and the summary is still written
    assert summary.code_changes("0" * 40, repo=repo)[1].startswith("commit 00000000 is not in the history")

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    assert "could not be checked: git is not available" in text()


CELL = re.compile(r"\|\s*(nan|NaN|None|<NA>|NaT)\s*(?=\|)")


def test_no_nan_or_none_in_any_markdown_table_of_the_report(tmp_path):
    root = _results(tmp_path, n=75000)  # the 75k comparison table, with its gaps
    _add_gpu_machine(root)
    _edit_records(root, lambda rec: rec.update(load=LOADED if rec["driver"] == "taichi" else QUIET))
    report.build(root, tmp_path / "out")
    readme = (tmp_path / "out" / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith("|")]
    assert any("fastest CPU run" in r for r in rows)  # the row with no GPU pair is there
    bad = [r for r in rows if CELL.search(r + "|")]
    assert not bad, bad[:3]
    assert "_–: no GPU pair in that row" in readme  # the dashes are explained
    # the summary comes first, before any table
    assert readme.index("## Summary") < readme.index("|")
    # each table trimmed for the page has its full CSV beside it, linked
    for name in re.findall(r"\]\(([^)]+\.csv)\)", readme):
        assert (tmp_path / "out" / name).exists(), name
    assert "statistics-gpu-machine-" in readme


def test_md_writes_a_dash_and_a_note_for_a_missing_value():
    df = pd.DataFrame({"a": [1.0, float("nan")], "b": ["x", None]})
    text = report._md(df, note="why it is empty")
    assert "nan" not in text and "None" not in text
    assert text.count("–") >= 3 and text.endswith("_–: why it is empty._")
    assert report._md(pd.DataFrame({"a": [1.0]})).count("_–") == 0  # nothing missing: no note


def test_slug_is_the_anchor_of_the_heading():
    assert summary.slug("Results on vm-lavapipe (commit 0f3d1ccc)") == "results-on-vm-lavapipe-commit-0f3d1ccc"
    assert (
        summary.slug("The cheapest configuration that meets each tolerance")
        == "the-cheapest-configuration-that-meets-each-tolerance"
    )
    assert summary.machine_title("vm", "31045843abcdef") == "Results on vm (commit 31045843)"


def test_the_machine_with_the_newest_run_comes_first(tmp_path):
    # the first screen opens with the current figures: a machine whose run is a day newer
    # leads, though its name sorts after
    root = _results(tmp_path, n=75000)
    _add_gpu_machine(root, name="z-newer-machine")
    for path in (root / "z-newer-machine").glob("*.json"):
        data = json.loads(path.read_text())
        if "date" in data:
            data["date"] += 86_400_000  # ms
            path.write_text(json.dumps(data))
    loaded = load_results(root)
    text = _text(summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE))
    assert text.index("**z-newer-machine**") < text.index(f"**{MACHINE}**")
    # the same dates: by name, as before
    root = _results(tmp_path / "same", n=75000)
    _add_gpu_machine(root, name="a-same-day-machine")
    loaded = load_results(root)
    text = _text(summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE))
    assert text.index("**a-same-day-machine**") < text.index(f"**{MACHINE}**")


def test_the_floor_benchmark_has_its_section_per_machine(tmp_path):
    # the Floor benchmark's three tracks, read from the full-protocol results file into
    # its machine's section; a machine without them says so
    root = _results(tmp_path)
    report.build(root, tmp_path / "before")
    assert "No `Floor` results yet: `make bench` runs them." in (tmp_path / "before" / "README.md").read_text()
    path = next(p for p in (root / MACHINE).glob(f"{FULL}*.json"))
    data = json.loads(path.read_text())
    cols = data["result_columns"]
    for track, value in (("floor_ms", 4.25), ("pair_interactions_per_s", 3.5e8), ("step_over_floor", 2.75)):
        row = [None] * len(cols)
        row[cols.index("result")], row[cols.index("params")] = [value], [["1000"]]
        data["results"][f"bench_protocol.Floor.track_{track}"] = row
    path.write_text(json.dumps(data))
    loaded = load_results(root)
    f = loaded.floor
    # a results file from before the benchmark's scene parameter: the protocol's
    assert f[["n", "scene", "floor_ms", "pairs_per_s", "step_over_floor"]].values.tolist() == [
        [1000, "protocol", 4.25, 3.5e8, 2.75]
    ]
    report.build(root, tmp_path / "after")
    text = (tmp_path / "after" / "README.md").read_text()
    section = text[text.index("### Distance to the floor") :]
    assert f"The `Floor` benchmark (commit `{FULL}`)" in section
    protocol = re.escape(FLOOR_SCENES["protocol"])
    # results from before the step was timed with its floor: "separate", no step ms, no load
    old = r"\| separate\s+\| not recorded\s+\|"
    assert re.search(rf"\|\s+{FULL[:8]} \|\s+1000 \| {protocol}\s+{old}\s+4\.25 \| –\s+\|\s+350 \|\s+2\.75 \|", section)
    assert "at h = 2 spacings: not measured in this run" in section

    # with the scene parameter: the target is judged on the Peers scene's row alone
    for track, values in (
        ("floor_ms", [4.25, 9.5]),
        ("pair_interactions_per_s", [3.5e8, 3e8]),
        ("step_over_floor", [2.75, 1.75]),
    ):
        row = [None] * len(cols)
        row[cols.index("result")], row[cols.index("params")] = values, [["1000"], ["'protocol'", "'peers'"]]
        data["results"][f"bench_protocol.Floor.track_{track}"] = row
    path.write_text(json.dumps(data))
    f = load_results(root).floor
    assert f[["scene", "step_over_floor"]].values.tolist() == [["peers", 1.75], ["protocol", 2.75]]
    report.build(root, tmp_path / "scenes")
    section = (tmp_path / "scenes" / "README.md").read_text()
    section = section[section.index("### Distance to the floor") :]
    peers = re.escape(FLOOR_SCENES["peers"])
    assert re.search(
        rf"\|\s+1000 \| {protocol}\s+\|[^\n]+\n"
        rf"\|\s+\w+ \|\s+1000 \| {peers}\s+{old}\s+9\.5\s+\|[^|]+\|\s+300 \|\s+1\.75 \|",
        section,
    )
    assert "at h = 2 spacings: met, 1.75x, with the step and the floor timed in separate runs." in section

    # a later run of the benchmark alone (`asv run --bench Floor`) is shown beside the
    # tables' run, and the target is judged on the newest
    later = {k: v for k, v in data.items() if k != "results"}
    later.update(commit_hash="f100d00f" * 5, date=data["date"] + 60_000)
    later["results"] = {k: v for k, v in data["results"].items() if "Floor" in k}
    later["results"]["bench_protocol.Floor.track_step_over_floor"] = [None] * len(cols)
    row = later["results"]["bench_protocol.Floor.track_step_over_floor"]
    row[cols.index("result")], row[cols.index("params")] = [2.5, 2.25], [["1000"], ["'protocol'", "'peers'"]]
    (path.parent / "f100d00f-existing.json").write_text(json.dumps(later))
    report.build(root, tmp_path / "rerun")
    section = (tmp_path / "rerun" / "README.md").read_text()
    section = section[section.index("### Distance to the floor") :]
    assert f"The `Floor` benchmark (commit `{FULL[:8]}`, and after it `f100d00f`)" in section
    assert re.search(rf"\|\s+{FULL[:8]} \|\s+1000 \| {peers}\s+\|[^\n]+\|\s+1\.75 \|", section)
    assert re.search(rf"\|\s+f100d00f \|\s+1000 \| {peers}\s+\|[^\n]+\|\s+2\.25 \|", section)
    assert "at h = 2 spacings: missed, 2.25x (the newest run, `f100d00f`), with the step and" in section

    # timed alternately (the step_ms track), with the load from its *.floor records:
    # judged where quiet, not judged where taken under load
    later["results"]["bench_protocol.Floor.track_step_ms"] = list(row)
    later["results"]["bench_protocol.Floor.track_step_ms"][cols.index("result")] = [10.0, 16.5]
    (path.parent / "f100d00f-existing.json").write_text(json.dumps(later))
    records = path.parent / "sphbench-records"
    records.mkdir(exist_ok=True)
    quiet = {"cores": 2, "before": {"load1": 0.1, "steal": 0.0, "others": 0.01, "window_s": 0.2}}
    busy = {"cores": 2, "before": {"load1": 3.0, "steal": 0.0, "others": 0.9, "window_s": 0.2}}
    for load, name in ((quiet, "quiet"), (busy, "busy")):
        for scene in FLOOR_SCENES:
            rec = {"n": 1000, "floor_scene": scene, "commit": "f100d00f" * 5, "load": load}
            (records / f"f100d00f-existing-floor-{scene}-1000.floor").write_text(json.dumps(rec))
        report.build(root, tmp_path / name)
        section = (tmp_path / name / "README.md").read_text()
        section = section[section.index("### Distance to the floor") :]
        status = "quiet" if load is quiet else "loaded"
        assert re.search(rf"\|\s+f100d00f \|\s+1000 \| {peers}\s+\| alternating, same states \| {status}\s+\|", section)
        assert re.search(rf"\| {status}\s+\|\s+9\.5\s+\|\s+16\.5\s+\|\s+300 \|\s+2\.25 \|", section)
    verdict = "at h = 2 spacings: not judged: the run (the newest run, `f100d00f`) was taken under load (other"
    assert verdict in section
    section = (tmp_path / "quiet" / "README.md").read_text()
    assert "at h = 2 spacings: missed, 2.25x (the newest run, `f100d00f`)." in section


NEWEST_FILE = next(p.name for p in (FIXTURE / MACHINE).glob(f"{FULL}-*.json"))  # the full-protocol run


def _future_run(root: Path, commit="f0f0f0f0f0f0", date_ms=4102444800000.0) -> Path:
    """A copy of the full-protocol run under another commit, dated 2100-01-01 (its records
    copied too, so its runs are complete and ok)."""
    mdir = root / MACHINE
    data = json.loads((mdir / NEWEST_FILE).read_text())
    path = mdir / NEWEST_FILE.replace(FULL, commit[:8])
    path.write_text(json.dumps({**data, "commit_hash": commit, "date": date_ms}))
    for rec_path in list((mdir / "sphbench-records").glob(f"{FULL}*.record")):
        rec = json.loads(rec_path.read_text())
        rec["commit"] = commit
        (rec_path.parent / rec_path.name.replace(FULL, commit[:8])).write_text(json.dumps(rec))
    return path


def test_a_run_dated_in_the_future_is_named_and_never_the_newest(tmp_path):
    root = _results(tmp_path)
    future = _future_run(root)
    loaded = load_results(root)
    assert any(str(future) in p and "dated 2100-01-01, in the future" in p for p in loaded.problems), loaded.problems
    mine = loaded.frame[loaded.frame["commit"].str.startswith("f0f0f0f0")]
    assert len(mine) and mine["date"].isna().all()  # kept, undated
    chosen, _ = tables.headline(loaded.frame)
    assert set(chosen["commit"].str[:8]) == {FULL}
    text = _text(summary.summary(loaded.frame, loaded.machines, changes=NO_CHANGE))
    assert f"newest full-protocol run: commit `{FULL}`" in text and "2100" not in text


def test_a_corrupt_machine_json_keeps_its_machines_results_as_a_missing_one_does(tmp_path):
    root = _results(tmp_path)
    (root / MACHINE / "machine.json").write_text("{not json")
    loaded = load_results(root)
    assert any(
        "machine.json: corrupt machine file" in p and "reported with their own machine" in p for p in loaded.problems
    )
    good = load_results(FIXTURE)
    assert len(loaded.frame) == len(good.frame) > 0 and set(loaded.frame["machine"]) == {MACHINE}
    assert (loaded.frame["status"] == "ok").sum() == (good.frame["status"] == "ok").sum()


def test_the_same_asv_run_twice_is_counted_once_and_named(tmp_path):
    root = _results(tmp_path)
    copy = root / MACHINE / ("copy-" + NEWEST_FILE)
    shutil.copy(root / MACHINE / NEWEST_FILE, copy)
    loaded, good = load_results(root), load_results(FIXTURE)
    assert len(loaded.frame) == len(good.frame)
    assert any(
        f"{copy}: the same asv run" in p or f"{root / MACHINE / NEWEST_FILE}: the same asv run" in p
        for p in loaded.problems
    ), loaded.problems
