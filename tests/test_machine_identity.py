"""One machine name, one machine: `make bench-machine` refuses a second machine under a
name bound to other hardware, and the report takes each run's hardware from its own record."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from benchmarks import common
from sph_core.machine import hardware

XEON = {"cpu": "Intel(R) Xeon(R) Processor", "cores": 2, "ram_gib": 23.59, "gpu": "none"}
AMD = {"cpu": "AMD EPYC 7763 64-Core Processor", "cores": 2, "ram_gib": 7.75, "gpu": "none"}
FIXTURE = Path(__file__).parent / "fixtures" / "results"


def machine_entry(name: str, ident: dict) -> dict:
    """An asv machine entry as `make bench-machine` writes it (asv's fields and ours)."""
    return {
        "machine": name,
        "arch": "x86_64",
        "os": "Linux 6.1",
        "cpu": ident["cpu"],
        "cpu_model": ident["cpu"],
        "num_cpu": str(ident["cores"]),
        "ram": str(int(ident["ram_gib"] * 2**30)),
        "gpu": ident["gpu"],
        "version": 1,
    }


def write_machine_json(results: Path, name: str, ident: dict) -> None:
    (results / name).mkdir(parents=True, exist_ok=True)
    (results / name / "machine.json").write_text(json.dumps(machine_entry(name, ident)))


def snapshot(root: Path) -> dict:
    return {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.fixture
def bench(tmp_path, monkeypatch):
    """HOME and the results folder in tmp_path, the default SPHBENCH_* settings, and no
    real `asv machine`: (home, results)."""
    home, results = tmp_path / "home", tmp_path / "results"
    home.mkdir()
    results.mkdir()
    for key in [k for k in os.environ if k.startswith("SPHBENCH_")]:
        monkeypatch.delenv(key)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("SPHBENCH_RESULTS_DIR", str(results))

    fake_asv(monkeypatch, None)
    return home, results


REAL_RUN = subprocess.run


def fake_asv(monkeypatch, home, calls=None):
    """`asv machine` stands in: creates asv's machine file in ``home`` and records the
    command in ``calls``; with ``home`` None it fails the test (a refused name)."""

    def run(cmd, *args, **kwargs):
        if "machine" not in cmd[1:2]:
            return REAL_RUN(cmd, *args, **kwargs)  # asv's own probes (uname)
        assert home is not None, "asv machine ran on a refused machine name"
        calls.append(cmd)
        (home / ".asv-machine.json").write_text(json.dumps({"version": 1}))
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(common.subprocess, "run", run)


def here(monkeypatch, ident: dict) -> None:
    """This machine's hardware, as the identity probe reports it."""
    monkeypatch.setattr(hardware, "current_identity", lambda: dict(ident))


@pytest.mark.parametrize("where", ["results", "home"])
def test_a_second_machine_under_the_name_is_refused_in_one_line(bench, monkeypatch, capsys, where):
    home, results = bench
    if where == "results":  # the committed results folder of the first machine
        write_machine_json(results, "vm", XEON)
    else:  # asv's own machine file
        (home / ".asv-machine.json").write_text(json.dumps({"vm": machine_entry("vm", XEON), "version": 1}))
    before = snapshot(home.parent)
    here(monkeypatch, AMD)
    assert common.main(["vm"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "AMD EPYC 7763" in err and "Intel(R) Xeon(R) Processor" in err and "CPU model" in err
    assert "MACHINE=vm-amd-epyc-7763" in err
    assert snapshot(home.parent) == before  # nothing written, nothing removed
    # the suggested name is free
    common.check_machine("vm-amd-epyc-7763", str(results), str(home / ".asv-machine.json"), AMD)


def test_the_suggested_name_is_free_or_bound_to_this_hardware(bench):
    home, results = bench
    home_file = str(home / ".asv-machine.json")
    write_machine_json(results, "vm", XEON)
    # the plain CPU slug is taken by another AMD machine (64 cores)
    write_machine_json(results, "vm-amd-epyc-7763", {**AMD, "cores": 64})
    with pytest.raises(ValueError) as exc:
        common.check_machine("vm", str(results), home_file, AMD)
    suggested = str(exc.value).rsplit("MACHINE=", 1)[1]
    assert suggested.startswith("vm-amd-epyc-7763-") and " " not in suggested
    common.check_machine(suggested, str(results), home_file, AMD)  # free
    # a name already bound to this very hardware is suggested as it is
    write_machine_json(results, "vm-amd-epyc-7763", AMD)
    with pytest.raises(ValueError, match=r"MACHINE=vm-amd-epyc-7763$"):
        common.check_machine("vm", str(results), home_file, AMD)


@pytest.mark.parametrize(
    "change,field",
    [
        ({"cores": 4}, "core count"),
        ({"ram_gib": 23.59 * 1.10}, "RAM"),
        ({"gpu": "NVIDIA H100 80GB HBM3"}, "GPU"),
    ],
)
def test_each_hardware_field_tells_machines_apart(change, field):
    with pytest.raises(ValueError, match=f"{field} differs.*MACHINE=vm-intel-xeon-"):
        common.check_identity("vm", XEON, {**XEON, **change})


def test_the_same_hardware_is_accepted_within_the_ram_drift():
    drifted = {**XEON, "ram_gib": 23.59 * 0.97, "cpu": "Intel Xeon  Processor"}
    assert common.check_identity("vm", XEON, drifted) is None
    # a field one side did not record is not a difference
    assert common.check_identity("vm", {**XEON, "gpu": None, "cores": None}, XEON) is None


@pytest.mark.parametrize("name", ["vm", "new-machine"])
def test_a_matching_or_new_name_registers_as_before(bench, monkeypatch, capsys, name):
    home, results = bench
    write_machine_json(results, "vm", XEON)
    here(monkeypatch, {**XEON, "ram_gib": 23.54})
    calls = []
    fake_asv(monkeypatch, home, calls)
    monkeypatch.setattr(common, "machine_extras", lambda: {"cpu_model": XEON["cpu"], "gpu": "none"})
    assert common.main([name]) == 0, capsys.readouterr().err
    assert len(calls) == 1 and calls[0][-2:] == ["--machine", name]
    data = json.loads((home / ".asv-machine.json").read_text())
    assert data[name]["machine"] == name and data[name]["cpu_model"] == XEON["cpu"]


def test_the_report_shows_the_runs_hardware_and_names_a_machine_json_from_elsewhere(tmp_path):
    from analysis import report, tables
    from analysis.load import load_results

    results = tmp_path / "results"
    shutil.copytree(FIXTURE, results)
    # the fixture's runs were recorded on an Intel Xeon; a later machine of the same
    # name (an AMD EPYC with 64 cores) rewrote machine.json
    mjson = results / "fixture-machine" / "machine.json"
    machine = json.loads(mjson.read_text())
    mjson.write_text(json.dumps({**machine, "cpu": AMD["cpu"], "cpu_model": AMD["cpu"], "num_cpu": "64"}))
    loaded = load_results(results)
    hw = tables.hardware(loaded.frame, loaded.machines)
    assert hw.loc["fixture-machine", "cpu"] == XEON["cpu"] and str(hw.loc["fixture-machine", "cores"]) == "2"
    report.build(results, tmp_path / "out")
    text = (tmp_path / "out" / "README.md").read_text()
    body, problems = text.split("## Problems found in the results", 1)
    assert f"machine `fixture-machine` ({XEON['cpu']}, 2 cores" in body
    assert "AMD EPYC" not in body
    mismatch = [line for line in problems.splitlines() if "machine.json" in line and "AMD EPYC" in line]
    assert len(mismatch) == 1 and XEON["cpu"] in mismatch[0] and "64 cores" in mismatch[0]


def test_runs_of_two_machines_under_one_name_are_named_and_each_section_shows_its_own(tmp_path):
    from analysis import report
    from analysis.load import load_results

    results = tmp_path / "results"
    shutil.copytree(FIXTURE, results)
    # the shortened run (commit 6c3ae33e) came later, from an AMD machine under the same name
    mdir = results / "fixture-machine"
    for path in (mdir / "sphbench-records").glob("6c3ae33e-*.record"):
        rec = json.loads(path.read_text())
        rec["hardware"].update(cpu=AMD["cpu"], cores_logical=64)
        path.write_text(json.dumps(rec))
    newest = max(json.loads(p.read_text())["date"] for p in mdir.glob("352934ea-*.json"))
    for path in mdir.glob("6c3ae33e-*.json"):
        path.write_text(json.dumps({**json.loads(path.read_text()), "date": newest + 1000}))
    mixed = [p for p in load_results(results).problems if "2 different machines" in p]
    assert len(mixed) == 1 and "AMD EPYC" in mixed[0] and "6c3ae33e" in mixed[0] and "352934ea" in mixed[0]
    report.build(results, tmp_path / "out")
    text = (tmp_path / "out" / "README.md").read_text()
    # the section shows the full-protocol commit 352934ea: the Xeon's runs, not the
    # latest run's AMD
    assert "commit `352934ea`" in text and f"machine `fixture-machine` ({XEON['cpu']}, 2 cores" in text
    assert "machine `fixture-machine` (AMD" not in text


@pytest.mark.parametrize(
    "name",
    ["my machine", "a/b", "..", ".", "../../evil", "/abs/path", "x" * 300, "-h", "--machine", "", "a;touch X", "é"],
)
def test_a_machine_name_that_is_not_one_safe_folder_name_is_refused_before_asv(bench, monkeypatch, capsys, name):
    home, results = bench
    here(monkeypatch, XEON)
    before = snapshot(home.parent)
    assert common.main([name]) == 2  # fake_asv(None): asv never runs
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "is not a machine name" in err and "letters, digits" in err
    assert snapshot(home.parent) == before and list(results.iterdir()) == []


@pytest.mark.parametrize("name", ["../../evil", "/abs/path", "a/b", ".."])
def test_a_record_path_never_leaves_the_results_folder(tmp_path, name):
    env = {"SPHBENCH_RESULTS_DIR": str(tmp_path), "ASV_COMMIT": "0" * 40, "SPHBENCH_MACHINE": name}
    with pytest.raises(ValueError, match="SPHBENCH_MACHINE .* is not a machine name"):
        common.record_path("numba-serial", 1000, env)
    env["SPHBENCH_MACHINE"] = "vm-1.a_b"
    path = common.record_path("numba-serial", 1000, env)
    assert os.path.commonpath([path, str(tmp_path)]) == str(tmp_path)
