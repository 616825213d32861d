"""Sweeps run as independent, resumable jobs; crashes and divergences are recorded."""
import json
import os

from sph_core import sweep


def test_quick_stability_sweep_records_every_case_and_resumes(tmp_path):
    recs = sweep.run_sweep("stability", str(tmp_path), quick=True, progress=False)
    assert {r["status"] for r in recs} == {"ok", "diverged"}  # dt = 0.02 s blows up
    bad = next(r for r in recs if r["status"] == "diverged")
    assert bad["case"]["params"]["dt"] == 0.02 and "max speed" in bad["reason"]
    files = sorted(tmp_path.glob("*.json"))
    assert len(files) == len(recs)
    rec = json.loads(files[0].read_text())
    for key in ("scene", "driver_info", "hardware", "cost_ms_per_sim_s", "predicted_dt_bounds"):
        assert key in rec
    stamps = {f: os.stat(f).st_mtime_ns for f in files}
    again = sweep.run_sweep("stability", str(tmp_path), quick=True, progress=False)
    assert [r["id"] for r in again] == [r["id"] for r in recs]
    assert {f: os.stat(f).st_mtime_ns for f in files} == stamps  # nothing re-run


def test_a_crashing_case_is_recorded_and_does_not_stop_anything(tmp_path):
    case = {"sweep": "test", "scene": "hydrostatic", "driver": "numba-parallel", "t_end": 0.1,
            "params": {"n": 100, "dt": -1.0}}
    rec = sweep.run_case(case, str(tmp_path))
    assert rec["status"] == "crashed" and "dt must be > 0" in rec["error_message"]
    assert (tmp_path / f"{rec['id']}.json").exists()


def test_quick_accuracy_sweep_measures_every_scene(tmp_path):
    recs = {r["case"]["scene"]: r for r in
            sweep.run_sweep("accuracy", str(tmp_path), quick=True, progress=False)}
    assert set(recs) == {"dam-break", "hydrostatic", "thesis-cube"}
    assert all(r["status"] == "ok" and r["error"] > 0 for r in recs.values())
    T, Z = zip(*recs["dam-break"]["metrics"]["front"])
    assert T[0] == 0 and max(T) > 3 and Z[-1] > Z[0]
    hs = recs["hydrostatic"]["metrics"]
    assert hs["predicted_gradient_error"] > 0 and "gradient_error" in hs
    assert set(recs["thesis-cube"]["metrics"]) >= {"kinetic_energy_fraction", "momentum_drift"}


def test_a_record_of_other_code_is_not_taken_for_a_finished_case(tmp_path, monkeypatch):
    case = {"sweep": "test", "scene": "hydrostatic", "driver": "numba-parallel", "t_end": 0.05,
            "params": {"n": 100}}
    first = sweep.run_case(case, str(tmp_path))
    monkeypatch.setattr(sweep, "code_version", lambda: "another-version")
    assert sweep.case_id(case) != first["id"]  # a rerun with changed code runs it again
