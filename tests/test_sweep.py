"""Sweeps run as independent, resumable jobs; crashes and divergences are recorded."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sph_core.study import engine, sweep


def test_quick_stability_sweep_records_every_case_and_resumes(tmp_path, quick_study, monkeypatch):
    folder, study = quick_study  # the quick sweeps, run into one empty folder
    recs = study["stability"]
    assert [r["id"] for r in recs] == [sweep.case_id(c) for c in sweep.cases("stability", quick=True)]
    assert {r["status"] for r in recs} == {"ok", "diverged"}  # dt = 0.02 s blows up
    bad = next(r for r in recs if r["status"] == "diverged")
    assert bad["case"]["params"]["dt"] == 0.02 and "max speed" in bad["reason"]
    # one file per case, nothing else
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f"{r['id']}.json" for sweep_recs in study.values() for r in sweep_recs
    )
    files = [folder / f"{r['id']}.json" for r in recs]
    rec = json.loads(files[0].read_text())
    for key in ("scene", "driver_info", "hardware", "cost_ms_per_sim_s", "predicted_dt_bounds"):
        assert key in rec
    # a rerun on the records (copied: the folder is the session's) runs no case
    for f in files:
        shutil.copy(f, tmp_path / f.name)
    files = sorted(tmp_path.glob("*.json"))
    stamps = {f: os.stat(f).st_mtime_ns for f in files}

    def must_not_run(case):
        raise AssertionError("a recorded case ran again")

    monkeypatch.setattr(sweep, "compute_case", must_not_run)
    again = sweep.run_sweep("stability", str(tmp_path), quick=True, progress=False)
    assert [r["id"] for r in again] == [r["id"] for r in recs]
    assert again == [json.loads(f.read_text()) for f in (tmp_path / f"{r['id']}.json" for r in recs)]
    assert {f: os.stat(f).st_mtime_ns for f in files} == stamps  # nothing re-run


def test_a_crashing_case_is_recorded_and_does_not_stop_anything(tmp_path):
    case = {
        "sweep": "test",
        "scene": "hydrostatic",
        "driver": "numba-parallel",
        "t_end": 0.1,
        "params": {"n": 100, "dt": -1.0},
    }
    rec = sweep.run_case(case, str(tmp_path))
    assert rec["status"] == "crashed" and "dt must be > 0" in rec["error_message"]
    assert (tmp_path / f"{rec['id']}.json").exists()


def test_quick_accuracy_sweep_measures_every_scene(quick_study):
    recs = {r["case"]["scene"]: r for r in quick_study[1]["accuracy"]}
    assert set(recs) == {"dam-break", "hydrostatic", "thesis-cube"}
    assert all(r["status"] == "ok" and r["error"] > 0 for r in recs.values())
    T, Z = zip(*recs["dam-break"]["metrics"]["front"])
    assert T[0] == 0 and max(T) > 3 and Z[-1] > Z[0]
    hs = recs["hydrostatic"]["metrics"]
    assert hs["predicted_gradient_error"] > 0 and "gradient_error" in hs
    assert set(recs["thesis-cube"]["metrics"]) >= {"kinetic_energy_fraction", "momentum_drift"}


def test_a_record_of_other_code_is_not_taken_for_a_finished_case(tmp_path, monkeypatch):
    case = {"sweep": "test", "scene": "hydrostatic", "driver": "numba-parallel", "t_end": 0.05, "params": {"n": 100}}
    first = sweep.run_case(case, str(tmp_path))
    monkeypatch.setattr(sweep, "code_version", lambda: "another-version")
    assert sweep.case_id(case) != first["id"]  # a rerun with changed code runs it again


# --- records that cannot be read, unwritable outputs, temporary files -----------------

ROOT = Path(__file__).resolve().parents[1]
QUICK = {"sweep": "test", "scene": "hydrostatic", "driver": "numba-parallel", "t_end": 0.05}


@pytest.mark.slow
def test_an_unreadable_record_is_named_moved_aside_and_its_case_rerun(tmp_path, capsys):
    todo = [dict(QUICK, params={"n": 343}), dict(QUICK, params={"n": 512}), dict(QUICK, params={"n": 729})]
    first = sweep.run_cases(todo, str(tmp_path), progress=False)
    truncated, empty, kept = (tmp_path / f"{r['id']}.json" for r in first)
    truncated.write_text(truncated.read_text()[:40])
    empty.write_text("{}")
    stamp = kept.stat().st_mtime_ns
    capsys.readouterr()
    again = sweep.run_cases(todo, str(tmp_path), progress=False)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert str(truncated) in lines[0] and "JSONDecodeError" in lines[0]
    assert str(empty) in lines[1] and "'id'" in lines[1]
    for path, rec in ((truncated, again[0]), (empty, again[1])):
        assert Path(f"{path}.bad").exists()
        assert json.loads(path.read_text())["status"] == rec["status"] == "ok"
    assert kept.stat().st_mtime_ns == stamp  # the readable one was not rerun
    assert sorted(p.name for p in tmp_path.glob("*.json")) == sorted(
        f"{r['id']}.json" for r in first
    )  # .bad files are not records


@pytest.mark.parametrize("problem", ["a file in the path", "a read-only folder"])
def test_an_unwritable_out_is_one_line_and_exit_2_before_any_work(tmp_path, problem):
    if problem == "a file in the path":
        (tmp_path / "file").write_text("")
        out = tmp_path / "file" / "sweeps"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into a read-only folder")
        out = tmp_path / "ro"
        out.mkdir()
        out.chmod(0o500)
    run = subprocess.run(
        [sys.executable, "-m", "sph_core.study.sweep", "stiffness", "--quick", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and str(out) in run.stderr and "Traceback" not in run.stderr
    assert run.stdout == ""  # no cluster started, no case run


def test_an_unwritable_out_runs_no_case(tmp_path, monkeypatch):
    def must_not_run(case):
        raise AssertionError("a case ran")

    monkeypatch.setattr(sweep, "compute_case", must_not_run)
    (tmp_path / "file").write_text("")
    with pytest.raises(engine.OutputError, match="file"):
        sweep.run_cases([dict(QUICK, params={"n": 100})], str(tmp_path / "file" / "x"), progress=False)
    assert sweep.main(["stiffness", "--quick", "--serial", "--out", str(tmp_path / "file" / "x")]) == 2


def test_records_are_written_through_hidden_temporary_files_with_the_umask_mode(tmp_path, monkeypatch):
    store = engine.RecordStore(str(tmp_path))
    seen = []
    real_link = os.link

    def link(src, dst):
        seen.append((os.path.basename(src), sorted(p.name for p in tmp_path.glob("*.json"))))
        return real_link(src, dst)

    monkeypatch.setattr(engine.os, "link", link)
    old = os.umask(0o027)
    try:
        store = engine.RecordStore(str(tmp_path))
        rec = {"id": "test-1", "case": {}, "status": "ok", "error": 1.0}
        assert store.write(rec)
    finally:
        os.umask(old)
    ((tmp_name, visible),) = seen
    assert tmp_name.startswith(".test-1.json.tmp-") and visible == []  # hidden, not *.json
    assert os.stat(tmp_path / "test-1.json").st_mode & 0o777 == 0o640
    assert [p.name for p in tmp_path.iterdir()] == ["test-1.json"]  # no temporary file left
    assert not store.write(dict(rec, error=2.0))  # written once: the first record stays
    assert json.loads((tmp_path / "test-1.json").read_text())["error"] == 1.0
    with pytest.raises(TypeError):  # a failed write leaves nothing behind
        store.write({"id": "test-2", "case": {}, "status": "ok", "error": object()})
    assert [p.name for p in tmp_path.iterdir()] == ["test-1.json"]


def test_the_still_tank_follows_its_depth_but_the_foot_cases_keep_the_thesis_stiffness():
    from sph_core.sim.scenes import HYDROSTATIC_LAYERS, hydrostatic

    # the scene's default: k proportional to the layers beyond 10, dt as 1 / sqrt(k)
    assert (hydrostatic(1000).k, hydrostatic(1000).dt) == (1e4, 0.005)
    deep = hydrostatic(27000)  # 30 layers
    assert deep.k == pytest.approx(1e4 * 30 / HYDROSTATIC_LAYERS) and deep.dt == pytest.approx(0.005 / 3**0.5)
    assert hydrostatic(27000, k=1e4).dt == 0.005 and hydrostatic(27000, dt=0.001).k == deep.k
    # the sweeps: a foot-model tank keeps k = 1e4 and dt = 5 ms at every N; the default model follows
    for c in sweep.cases("accuracy"):
        if c["scene"] != "hydrostatic":
            continue
        scene = json.loads(sweep.resolved_scene(c))
        deep = scene["n"] > 1000
        if c["params"].get("density") is None:  # model="default": nothing pinned
            layers = scene["depth"] / (scene["spacing_factor"] * scene["h"])
            assert scene["k"] == pytest.approx(1e4 * max(1.0, layers / HYDROSTATIC_LAYERS))
        elif "k" not in c["params"] or deep:
            assert scene["k"] == c["params"].get("k", 1e4), c
            if c["params"].get("dt_mode") == "fixed":
                assert scene["dt"] == c["params"].get("dt", 0.005), c


def test_the_large_sweep_covers_the_sizes_a_cluster_affords():
    large = sweep.cases("large")
    db = [c for c in large if c["scene"] == "dam-break"]
    hs = [c for c in large if c["scene"] == "hydrostatic"]
    window = [c for c in large if c.get("label") == sweep.IMPACT_WINDOW["label"]]
    t2 = [c for c in large if c["scene"] == "spheric-test2" and c not in window]
    assert len(large) == len(db) + len(hs) + len(t2) + len(window) == len({sweep.case_id(c) for c in large})
    # Test 2's impact window: the default at dx 0.01, 0 to 0.65 s
    assert [(c["params"], c["t_end"]) for c in window] == [({"dx": 0.01}, 0.65)]
    assert max(c["params"]["resolution"] for c in db) >= 32
    assert max(c["params"]["n"] for c in hs) >= 27000
    # SPHERIC Test 2 at the test's own spacing and finer (the scene's default model), to 2.5 s
    assert {c["params"]["dx"] for c in t2} >= {0.02, 0.01} and {c["t_end"] for c in t2} == {2.5}
    # every candidate at every size of its scene
    for scene, group in (("dam-break", db), ("hydrostatic", hs), ("spheric-test2", t2)):
        n_candidates = sum(s == scene for s, _, _ in sweep.LARGE_CANDIDATES)
        assert len(group) == n_candidates * len(sweep.LARGE_SIZES[scene][1])
    assert {c["scene"] for c in sweep.cases("large", quick=True)} == {"dam-break", "hydrostatic", "spheric-test2"}


def test_a_local_cluster_is_sized_workers_times_threads_to_the_cores():
    assert engine.local_size(cores=8) == (1, 8)  # one case at a time: its cost its own
    assert engine.local_size(threads=4, cores=8) == (2, 4)
    assert engine.local_size(workers=3, cores=8) == (3, 2)
    assert engine.local_size(workers=4, threads=4, cores=8) == (4, 4)  # as told
    assert engine.local_size(threads=16, cores=8) == (1, 16)
    assert engine.worker_env(2)["NUMBA_NUM_THREADS"] == "2"


def _fake_case(case):
    return {"case": case, "id": sweep.case_id(case), "code_version": sweep.code_version(), "status": "ok", "error": 0.0}


def test_only_usable_records_are_counted_as_recorded_before(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep, "compute_case", _fake_case)
    todo = sweep.cases("stiffness", quick=True)
    ids = [sweep.case_id(c) for c in todo]
    (tmp_path / f"{ids[0]}.json").write_text(json.dumps(_fake_case(todo[0])))
    (tmp_path / f"{ids[1]}.json").write_text(json.dumps(_fake_case(todo[1]))[:30])  # truncated
    (tmp_path / f"{ids[2]}.json").write_text(json.dumps(_fake_case(todo[3])))  # another case's
    assert sweep.main(["stiffness", "--quick", "--serial", "--no-progress", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"{len(todo)} cases, 1 recorded before" in out, out
    assert all(engine.has_record(str(tmp_path), cid) for cid in ids)


def test_an_out_whose_parent_folders_are_missing_is_refused_not_created(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep, "compute_case", _fake_case)
    out = tmp_path / "typo" / "sweeps"
    assert sweep.main(["stiffness", "--quick", "--serial", "--no-progress", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured.err
    assert "the folder it goes in does not exist" in captured.err and str(tmp_path / "typo") in captured.err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(engine.OutputError, match="does not exist"):
        engine.RecordStore(str(out))
    # the folder itself, in a folder that exists, is created as before
    assert sweep.main(["stiffness", "--quick", "--serial", "--no-progress", "--out", str(tmp_path / "new")]) == 0
