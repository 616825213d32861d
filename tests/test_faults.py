"""Fault injection: hostile input and faults against every entry point, each in a subprocess.

The promise under test (README): bad input gives one line on stderr and exit 2 (a
diverged run exit 3), never a traceback; nothing is written, and an existing output is
replaced only by a complete new one, under a full disk, SIGINT, SIGTERM or a kill too.
The report takes any results tree and names what it cannot use.  Faults come from the
kernel where it can make them (RLIMIT_FSIZE for a full disk, SIGXFSZ for a kill in the
middle of a write), otherwise from a small prelude run before the entry point.
"""

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sph_core.sim.scene import Scene

from helpers import write_asv_results

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = Path(__file__).parent / "fixtures" / "results"
NEWEST = "352934ea-existing-py.venv_bin_python.json"  # the fixture's full-protocol run
SWEEPS = ROOT / "results" / "sweeps"
RUN = ["run", "--driver", "numba-serial", "--n", "50", "--steps", "2"]


def run(args, module="sph_core", prelude=None, env=None, preexec_fn=None, timeout=300):
    """``python -m module args`` (after ``prelude``, Python run first in the same process)."""
    if prelude is None:
        cmd = [sys.executable, "-m", module, *args]
    else:
        entry = {
            "sph_core": "sph_core.cli",
            "analysis.report": "analysis.report",
            "benchmarks.common": "benchmarks.common",
        }[module]
        cmd = [sys.executable, "-c", f"import sys\n{prelude}\nfrom {entry} import main\nsys.exit(main({list(args)!r}))"]
    proc = subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env={**os.environ, **(env or {})},
        preexec_fn=preexec_fn,
    )
    return proc.returncode, proc.stdout, proc.stderr


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def full_disk(limit):
    """preexec_fn: files may not grow past ``limit`` bytes (EFBIG, as on a full disk)."""

    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def killed_when_writing(limit):
    """preexec_fn: once a file passes ``limit`` bytes the process is killed (SIGXFSZ, which
    the prelude gives back its default action: CPython ignores it), with no cleanup."""

    def apply():
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


KILLABLE = "import signal\nsignal.signal(signal.SIGXFSZ, signal.SIG_DFL)"


# ------------------------------------------------------------------ CLI input
@pytest.mark.parametrize(
    "args,needle",
    [
        (["--n", "1000000000000"], "--n: must be <= 2147483647"),
        (["--n", "1" + "0" * 400], "--n: must be <= 2147483647"),
        (["--n", "1" + "0" * 5000], "--n: expected a positive integer"),
        (["--n", "2147483647"], "GiB of memory (estimate for 2147483647 particles"),
        (["--n", "10", "--spacing-factor", "1e10"], "grid cells"),
        (["--n", "2000", "--save-every", "1", "--steps", "100000000000"], "saved frames"),
        (["--n", "10", "--seed", "99999999999999999999999"], "--seed: must be <="),
        (["--n", "10", "--dt", "1e309"], "--dt: must be a finite number"),
        (["--n", "10", "--steps", "1", "--t-end", "1"], "exactly one of --steps and --t-end"),
        (["--scene", "dam-break", "--resolution", "100000"], "--resolution: must be <= 65536"),
        (["--scene", "dam-break", "--resolution", "60000"], "n must be <= 2147483647, got 57600000000"),
        # a spacing too large for the box: the option is named, however large
        (["--n", "10", "--spacing-factor", "1e300"], "--spacing-factor 1e+300 (with --n 10): the container has about"),
        (["--n", "10", "--spacing-factor", "1e30"], "--spacing-factor 1e+30 (with --n 10): the container has"),
        (["--scene", "dam-break", "--resolution", "4", "--spacing-factor", "1e300"], "--spacing-factor 1e+300: too"),
        (["--scene", "dam-break", "--resolution", "4", "--spacing-factor", "1e12"], "--spacing-factor 1e+12 (with"),
        # a support radius larger than the container (h = 10 m in a 1 m tank: every particle a
        # neighbour of every other, an O(N^2) step that never ends)
        (
            ["--scene", "spheric-test2", "--dx", "0.1", "--spacing-factor", "0.01"],
            "spacing_factor 0.01) is larger than",
        ),
        (["--n", "300", "--spacing-factor", "0.01"], "the support radius must fit the domain"),
        # the size options and the probes belong to their scenes
        (["--scene", "spheric-test2", "--n", "1000"], "--n: spheric-test2 takes --dx"),
        (["--scene", "spheric-test2", "--resolution", "8"], "--resolution applies to dam-break only"),
        (["--scene", "dam-break", "--dx", "0.02"], "--dx applies to spheric-test2 only, not dam-break"),
        (["--n", "10", "--probe-every", "0.001"], "--probe-every applies to scenes with probes"),
        (["--scene", "spheric-test2", "--dx", "0.5"], "dx must be a number of metres in [0.002, 0.1]"),
        (["--scene", "spheric-test2", "--dx", "0.002"], "wall particles), "),  # the walls in the estimate
        (["--scene", "spheric-test2", "--dx", "0.08", "--boundary", "collide"], "need a boundary made of particles"),
    ],
)
def test_run_rejects_what_cannot_work_before_any_work(tmp_path, args, needle):
    base = ["run", "--driver", "numba-serial", "--out", str(tmp_path / "o.npz")]
    if "--steps" not in args and "--t-end" not in args:
        base += ["--steps", "1"]
    code, _, err = run(base + args)
    assert code == 2
    assert needle in one_line(err)
    assert os.listdir(tmp_path) == []


def test_taichi_index_width_is_checked_before_taichi_starts(tmp_path):
    code, _, err = run(
        ["run", "--driver", "taichi", "--n", "1500000000", "--steps", "1", "--out", str(tmp_path / "o.npz")]
    )
    assert code == 2 and "32-bit (Taichi drivers)" in one_line(err)
    assert os.listdir(tmp_path) == []


def test_bench_checks_the_memory_of_its_samples():
    code, _, err = run(["bench", "--driver", "numba-serial", "--n", "10", "--steps", "1000000000000000"])
    assert code == 2 and "timing samples" in one_line(err)


def test_file_name_too_long_is_refused_before_the_run(tmp_path):
    code, _, err = run(RUN + ["--out", str(tmp_path / ("a" * 300 + ".npz"))])
    assert code == 2 and "longer than" in one_line(err)
    assert os.listdir(tmp_path) == []


def deep_folder(root: Path, levels: int = 20) -> Path:
    """An existing folder whose path is longer than PATH_MAX (4096 bytes): made level by
    level through folder descriptors, as no single path may name it."""
    name = "d" * 250
    fd = os.open(root, os.O_RDONLY)
    try:
        for _ in range(levels):
            os.mkdir(name, dir_fd=fd)
            fd, old = os.open(name, os.O_RDONLY, dir_fd=fd), fd
            os.close(old)
    finally:
        os.close(fd)
    return root.joinpath(*[name] * levels)


@pytest.mark.parametrize("case", ["deeper-than-path-max", "name-over-name-max"])
def test_a_path_too_long_is_said_so_not_that_the_folder_is_missing(tmp_path, case):
    folder = deep_folder(tmp_path) if case == "deeper-than-path-max" else tmp_path / ("a" * 300)
    code, _, err = run(RUN + ["--out", str(folder / "o.npz")])
    line = one_line(err)
    assert code == 2 and "--out folder has a name too long" in line and "does not exist" not in line


def test_any_bytes_in_a_path_work_under_a_strict_utf8_terminal(tmp_path):
    folder = tmp_path / os.fsdecode(b"x\xff\xfe")  # not UTF-8: a surrogate-escaped str
    folder.mkdir()
    code, out, err = run(RUN + ["--out", str(folder / "o.npz")], env={"PYTHONIOENCODING": "utf-8"})
    assert code == 0 and err == "", err
    assert (folder / "o.npz").exists() and "wrote " in out and "\\udcff" in out


def test_a_path_with_a_newline_is_one_line(tmp_path):
    code, _, err = run(
        ["--results", str(FIXTURE), "--out", str(tmp_path / "a\nb" / "reports")], module="analysis.report"
    )
    assert code == 2 and "a\\nb: " not in err and "the folder it goes in does not exist" in one_line(err)


def test_an_output_folder_that_cannot_be_written_is_refused_before_the_run():
    code, _, err = run(RUN + ["--out", "/proc/sphbench-fault-test.npz"])
    line = one_line(err)
    assert code == 2 and "/proc" in line and ("cannot write in" in line or "not writable" in line)


@pytest.mark.parametrize("text", ["[1, 2, 3]", "null", "5", '"scene"', "{", "", "\udcff"])
def test_scene_from_json_of_anything_but_a_scene_is_a_value_error(text):
    with pytest.raises(ValueError):
        Scene.from_json(text)


@pytest.mark.parametrize(
    "key,value,needle",
    [
        ("h", "0.1", "h must be a number, got '0.1'"),
        ("mass", True, "mass must be a number, got True"),
        ("jitter", "0.01", "jitter must be a number, got '0.01'"),
        ("gravity", "123", "gravity must be a 3-vector of numbers"),
        ("gravity", ["0", "-9.81", "0"], "gravity must be a 3-vector of numbers"),
        ("box_max", [1.0, 2.0, True], "box_max must be a 3-vector of numbers"),
        ("block_counts", [True, 5, 5], "block_counts must be 3 positive integers"),
        ("depth", "deep", "depth must be a finite number"),
        ("resolution", 2.5, "resolution must be an integer"),
    ],
)
def test_scene_json_types_are_checked_strictly_for_every_field(key, value, needle):
    from sph_core.sim.scenes import thesis_cube

    d = thesis_cube(100).to_dict()
    d[key] = value
    with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace("[", r"\[")):
        Scene.from_json(json.dumps(d))


@pytest.mark.parametrize(
    "key,value", [("precision", []), ("pressure_form", {}), ("extra", 5), ("n", 2**40), ("boundary", None)]
)
def test_scene_from_dict_with_wrong_types_is_a_value_error(key, value):
    from sph_core.sim.scenes import thesis_cube

    d = thesis_cube(100).to_dict()
    d[key] = value
    with pytest.raises(ValueError, match=key if key != "extra" else "extra must be an object"):
        Scene.from_dict(d)


# ------------------------------------------------------------ CLI output faults
@pytest.fixture
def old_output(tmp_path):
    """An output written by a real run, and its bytes."""
    out = tmp_path / "final.npz"
    code, _, err = run(RUN + ["--out", str(out)])
    assert code == 0, err
    return out, out.read_bytes()


def test_full_disk_at_save_keeps_the_old_file(old_output):
    out, before = old_output
    code, _, err = run(RUN + ["--seed", "1", "--out", str(out)], preexec_fn=full_disk(2048))
    assert code == 2
    line = one_line(err)
    assert f"cannot write {out}" in line and "File too large" in line and "old file is kept" in line
    assert out.read_bytes() == before
    assert os.listdir(out.parent) == [out.name]  # the temporary file is gone too


def test_killed_in_the_middle_of_the_save_leaves_no_npz_but_the_old_one(old_output):
    out, before = old_output
    code, _, _ = run(RUN + ["--seed", "1", "--out", str(out)], prelude=KILLABLE, preexec_fn=killed_when_writing(2048))
    assert code == -signal.SIGXFSZ  # killed, no cleanup ran
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.glob("*.npz")) == [out.name]
    left = [p for p in os.listdir(out.parent) if p != out.name]
    assert left and all(p.startswith(".final.npz.tmp-") for p in left)  # hidden, not *.npz


@pytest.mark.parametrize(
    "fault,code,needle",
    [
        ("shutil.rmtree(os.path.dirname(path))", 2, "No such file or directory"),
        ("os.kill(os.getpid(), signal.SIGTERM)", 128 + signal.SIGTERM, "terminated; nothing written"),
        ("raise KeyboardInterrupt", 130, "interrupted; nothing written"),
    ],
)
def test_fault_during_the_save_keeps_the_old_file(tmp_path, fault, code, needle):
    out = tmp_path / "sub" / "final.npz"
    out.parent.mkdir()
    out.write_bytes(b"previous result")
    prelude = (
        (
            "import os, shutil, signal\nfrom sph_core import safeio\nreal = safeio.atomic_file\n"
            "def atomic_file(path, *a, **k):\n"
            f"    {fault}\n"
            "    return real(path, *a, **k)\n"
            "safeio.atomic_file = atomic_file\n"
        )
        if "rmtree" in fault
        else (
            "import os, signal\nimport numpy as np\nreal = np.savez\n"
            "def savez(f, **kw):\n    real(f, **kw)\n"
            f"    {fault}\n"
            "np.savez = savez\n"
        )
    )
    rc, _, err = run(RUN + ["--out", str(out)], prelude=prelude)
    assert rc == code
    assert needle in one_line(err)
    if out.parent.exists():
        assert out.read_bytes() == b"previous result"
        assert os.listdir(out.parent) == [out.name]


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o077, 0o600)])
def test_outputs_get_the_usual_umask_mode(tmp_path, umask, mode):
    out = tmp_path / "final.npz"
    code, _, err = run(RUN + ["--out", str(out)], preexec_fn=lambda: os.umask(umask))
    assert code == 0, err
    assert out.stat().st_mode & 0o777 == mode


def test_a_corrupt_numba_cache_is_rebuilt_not_fatal(tmp_path):
    from sph_core.sim.drivers import numba_build

    warm = Path(numba_build._cache_dir())
    cache = tmp_path / "cache"
    if warm.is_dir():  # start from the warm cache: only the corrupted kernel recompiles
        shutil.copytree(warm, cache / warm.name)
    env = {"NUMBA_CACHE_DIR": str(cache)}
    out = tmp_path / "o.npz"
    code, _, err = run(RUN + ["--out", str(out)], env=env)
    assert code == 0, err
    victims = list(cache.rglob("numba_walk.serial_integrate-*.nbc"))
    assert victims, "the run left no cache entry to corrupt"
    for v in victims:
        v.write_bytes(v.read_bytes()[:100])  # truncated, as by a kill mid-write
    out.unlink()
    code, _, err = run(RUN + ["--out", str(out)], env=env)
    assert code == 0 and out.exists()
    line = one_line(err)
    assert "warning: unreadable Numba cache" in line and "rebuilding it" in line
    code, _, err = run(RUN + ["--out", str(out)], env=env)
    assert code == 0 and err == ""  # rebuilt: the next run loads it


# ------------------------------------------------------------------ asv setup
@pytest.mark.parametrize(
    "env,needle",
    [
        ({"SPHBENCH_N": "0"}, "SPHBENCH_N: particle counts must be in"),
        ({"SPHBENCH_N": "1000,abc"}, "SPHBENCH_N must be comma-separated integers"),
        ({"SPHBENCH_N": "2147483647", "SPHBENCH_DRIVERS": "numba-serial"}, "GiB of memory"),
        ({"SPHBENCH_N": "2147483647"}, "32-bit (Taichi drivers)"),
        ({"SPHBENCH_STEPS": "10", "SPHBENCH_WARMUP": "10"}, "warmup must be in"),
        ({"SPHBENCH_HASH": "xor"}, "SPHBENCH_HASH must be one of"),
        ({"SPHBENCH_TAICHI_ARCH": "opengl"}, "SPHBENCH_TAICHI_ARCH must be one of"),
        ({"SPHBENCH_DRIVERS": "numba-serial,cuda-magic"}, "unknown driver"),
    ],
)
def test_asv_setup_checks_the_settings_before_registering(tmp_path, env, needle):
    code, _, err = run(["fault-test-machine"], module="benchmarks.common", env={**env, "HOME": str(tmp_path)})
    assert code == 2 and needle in one_line(err)
    assert os.listdir(tmp_path) == []  # ~/.asv-machine.json not touched


# --------------------------------------------------------------------- report
def _results_file(folder: Path) -> Path:
    return folder / "fixture-machine" / NEWEST


def _nan_samples(data: dict, which: int | None, count: int) -> dict:
    cols = data["result_columns"]
    row = data["results"]["bench_protocol.Protocol.track_step_time"]
    samples = row[cols.index("samples")]
    for i in range(len(samples)) if which is None else [which]:
        samples[i][:count] = [float("nan")] * count
    return data


@pytest.fixture(scope="module")
def hostile_tree(tmp_path_factory):
    """A results tree and a sweep folder with one of every fault the report must survive."""
    root = tmp_path_factory.mktemp("hostile")
    res = root / "results"
    shutil.copytree(FIXTURE, res)
    m = res / "fixture-machine"
    newest = json.loads(_results_file(res).read_text())
    # NaN samples in one run of the newest commit, and one run an interrupted bench left
    # without a result (its protocol record was written, the asv result was not)
    damaged = _nan_samples(json.loads(json.dumps(newest)), 3, 3)
    cols = damaged["result_columns"]
    step_time = damaged["results"]["bench_protocol.Protocol.track_step_time"]
    step_time[cols.index("result")][1] = None
    step_time[cols.index("samples")][1] = None
    _results_file(res).write_text(json.dumps(damaged))
    # an older full-protocol commit whose runs are all NaN
    older = _nan_samples(json.loads(json.dumps(newest)), None, 450)
    older.update(commit_hash="0ld0ld00" + newest["commit_hash"][8:], date=newest["date"] - 10**7)
    (m / "0ld0ld00-existing.json").write_text(json.dumps(older))
    # an interrupted write, another suite's results, a JSON list, a bad protocol record
    (m / "deadbeef-truncated.json").write_text(json.dumps(newest)[:300])
    (m / "f00dfeed-foreign.json").write_text(
        json.dumps(
            {
                "version": 2,
                "commit_hash": "f00dfeed",
                "result_columns": ["result"],
                "results": {"other_suite.TimeSuite.time_x": [1.0]},
            }
        )
    )
    (m / "0badf00d-list.json").write_text("[1, 2, 3]")
    (m / "sphbench-records" / "bad.record").write_text(
        json.dumps({"commit": "352934ea", "driver": "numba-serial", "n": 1000, "driver_info": [1]})
    )
    # a machine folder without machine.json, and one whose machine.json is not an object
    (res / "no-machine-json").mkdir()
    shutil.copy(FIXTURE / "fixture-machine" / NEWEST, res / "no-machine-json" / NEWEST)
    (res / "broken-machine").mkdir()
    (res / "broken-machine" / "machine.json").write_text("[1]")
    shutil.copy(FIXTURE / "fixture-machine" / NEWEST, res / "broken-machine" / NEWEST)
    # a sweep folder with the stability sweep only, partly run, and malformed records
    sw = root / "sweeps"
    sw.mkdir()
    stability = sorted(SWEEPS.glob("stability-*.json"))
    assert len(stability) > 5
    for p in stability[:-3]:
        shutil.copy(p, sw / p.name)
    good = json.loads(stability[0].read_text())
    bad = {"m1": "[1, 2, 3]", "m5": json.dumps({"status": "ok"}), "m6": json.dumps(good)[:200]}
    for name, change in (
        ("m2", ("case", {**good["case"], "params": []})),
        ("m3", ("status", "exploded")),
        ("m4", ("scene", {**good["scene"], "n": "many"})),
    ):
        bad[name] = json.dumps({**good, change[0]: change[1]})
    for name, text in bad.items():
        (sw / f"{name}.json").write_text(text)
    (sw / "m7.json").write_bytes(b"\xff\xfe\x00garbage")
    return res, sw


@pytest.fixture(scope="module")
def hostile_report(hostile_tree, tmp_path_factory):
    res, sw = hostile_tree
    out = tmp_path_factory.mktemp("report") / "reports"
    code, stdout, err = run(["--results", str(res), "--sweeps", str(sw), "--out", str(out)], module="analysis.report")
    return code, stdout, err, out


def _problems(readme: str) -> str:
    return readme.split("## Problems found in the results")[1]


def test_report_names_every_unusable_file_and_run_and_reports_the_rest(hostile_report):
    code, stdout, err, out = hostile_report
    assert code == 0 and err == "", err
    readme = (out / "README.md").read_text()
    problems = _problems(readme)
    for needle in (
        "taichi N=1000 (commit 352934ea): 3 NaN of 450 per-step samples; run left out",
        "0ld0ld00-existing.json: numba-serial N=1000 (commit 0ld0ld00): 450 NaN",
        "deadbeef-truncated.json: corrupt results file",
        "f00dfeed-foreign.json: no bench_protocol.Protocol.track_step_time",
        "0badf00d-list.json: asv results version ?",
        "bad.record: unreadable protocol record",
        "no-machine-json: no machine.json",
        "broken-machine/machine.json: corrupt machine file",
        "fixture-machine/352934ea: numba-parallel N=1000: no timing (the benchmark "
        "failed, or the run was interrupted); left out of the tables",
    ):
        assert needle in problems, needle
    # everything else is still reported: the newest commit, with the NaN run left out
    assert "## Results on fixture-machine (commit 352934ea)" in readme
    assert "## Results on no-machine-json (commit 352934ea)" in readme
    t1 = (out / "table1_cpu-fixture-machine-352934ea.csv").read_text()
    assert "numba-serial mean ms" in t1 and "numba-parallel" not in t1
    t2 = (out / "table2_gpu-fixture-machine-352934ea.csv").read_text()
    assert "taichi-hostsort" in t2 and "taichi [" not in t2.replace("taichi-hostsort [", "")
    commits = (out / "across_commits.csv").read_text()
    assert "0ld0ld00" not in commits and ",nan" not in commits.lower() and ",," not in commits


def test_report_names_partial_missing_and_malformed_sweeps(hostile_report):
    code, _, _, out = hostile_report
    readme = (out / "README.md").read_text()
    problems = _problems(readme)
    assert "### Stability boundary: found against predicted" in readme
    assert "No stiffness sweep records" in readme
    assert "no records of the stiffness sweep" in problems
    assert "no records of the accuracy sweep" in problems
    assert "stability sweep has" in problems and "cases (interrupted?" in problems
    for name, needle in (
        ("m1", "a JSON list"),
        ("m2", "case.params is not an object"),
        ("m3", "status 'exploded'"),
        ("m4", "scene.n is not a number"),
        ("m5", "missing key 'case'"),
        ("m6", "unreadable sweep record"),
        ("m7", "unreadable sweep record"),
    ):
        assert f"{name}.json: " in problems and needle in problems, (name, needle)


def test_report_without_usable_runs_or_sweeps_still_writes_and_says_so(tmp_path):
    res = tmp_path / "results"
    shutil.copytree(FIXTURE, res)
    for path in res.glob("*/*-*.json"):
        path.write_text(json.dumps(_nan_samples(json.loads(path.read_text()), None, 1)))
    out = tmp_path / "reports"
    code, _, err = run(
        ["--results", str(res), "--sweeps", str(tmp_path / "no-such-sweeps"), "--out", str(out)],
        module="analysis.report",
    )
    assert code == 0, err
    readme = (out / "README.md").read_text()
    assert "NO USABLE BENCHMARK RUNS" in readme and "No usable sweep records" in readme
    assert "no-such-sweeps: sweep folder does not exist" in _problems(readme)


@pytest.mark.parametrize("case", ["missing", "empty", "out-is-file", "out-has-other-files", "out-holds-results"])
def test_report_input_errors_write_nothing(tmp_path, case):
    res, out = FIXTURE, tmp_path / "reports"
    if case == "missing":
        res = tmp_path / "nothing"
    elif case == "empty":
        res = tmp_path / "empty"
        res.mkdir()
    elif case == "out-is-file":
        out.write_text("a file")
    elif case == "out-has-other-files":
        out.mkdir()
        (out / "README.md").write_text("# my notes\n")
    elif case == "out-holds-results":
        res = tmp_path / "reports" / "results"
        shutil.copytree(FIXTURE, res)
    before = snapshot(tmp_path)
    code, _, err = run(["--results", str(res), "--out", str(out)], module="analysis.report")
    assert code == 2
    assert one_line(err).startswith("analysis.report: ")
    assert snapshot(tmp_path) == before and sorted(os.listdir(tmp_path)) == sorted(
        p for p in os.listdir(tmp_path) if not p.startswith(".")
    )


@pytest.mark.parametrize("case", ["notes-beside-a-report", "a-subfolder", "notes-beside-an-old-report"])
def test_report_refuses_an_out_holding_files_it_did_not_write(previous_report, tmp_path, case):
    out = tmp_path / "reports"
    shutil.copytree(previous_report, out)
    if case == "notes-beside-an-old-report":  # written before the report named its files
        (out / ".report-files.json").unlink()
    if case == "a-subfolder":
        (out / "drafts").mkdir()
        (out / "drafts" / "fig.png").write_bytes(b"mine")
    else:
        (out / "notes.txt").write_text("mine")
    before = snapshot(tmp_path)
    code, _, err = run(["--results", str(FIXTURE), "--out", str(out)], module="analysis.report")
    line = one_line(err)
    assert (
        code == 2
        and "the report did not write" in line
        and ("drafts" if case == "a-subfolder" else "notes.txt") in line
    )
    assert snapshot(tmp_path) == before


@pytest.mark.slow
def test_report_rewrites_its_own_earlier_report(previous_report, tmp_path):
    out = tmp_path / "reports"
    shutil.copytree(previous_report, out)
    (out / ".report-files.json").unlink()  # a report of before the manifest: its kinds of file
    args = ["--results", str(FIXTURE), "--out", str(out), "--sweeps", str(tmp_path / "none")]
    code, _, err = run(args, module="analysis.report")
    assert code == 0, err
    names = sorted(p.name for p in out.iterdir() if p.name != ".report-files.json")
    assert json.loads((out / ".report-files.json").read_text()) == names and "README.md" in names


@pytest.mark.slow
def test_report_carries_the_dashboards_screenshot_into_its_new_folder(previous_report, tmp_path):
    """reports/dashboard.png (python -m analysis.dashboard screenshot) is not the report's:
    neither refused as foreign nor lost when the report's folder is swapped."""
    out = tmp_path / "reports"
    shutil.copytree(previous_report, out)
    (out / "dashboard.png").write_bytes(b"\x89PNG screenshot")
    args = ["--results", str(FIXTURE), "--out", str(out), "--sweeps", str(tmp_path / "none")]
    code, _, err = run(args, module="analysis.report")
    assert code == 0, err
    assert (out / "dashboard.png").read_bytes() == b"\x89PNG screenshot"
    assert "dashboard.png" not in json.loads((out / ".report-files.json").read_text())


@pytest.mark.slow
def test_report_takes_paths_with_any_bytes_and_any_length(tmp_path):
    odd = tmp_path / os.fsdecode(b"r\xff")
    odd.mkdir()
    shutil.copytree(FIXTURE, odd / "results")
    env = {"PYTHONIOENCODING": "utf-8"}  # a strict UTF-8 terminal
    args = ["--results", str(odd / "results"), "--sweeps", str(odd / "none"), "--peers", str(odd / "none")]
    code, out, err = run([*args, "--out", str(odd / "reports")], module="analysis.report", env=env)
    assert code == 0 and err == "", err
    assert "r\\udcff/none: sweep folder does not exist" in (odd / "reports" / "README.md").read_text()
    deep = deep_folder(tmp_path)
    code, _, err = run(["--results", str(deep), "--out", str(tmp_path / "o")], module="analysis.report")
    assert code == 2 and "has a name too long" in one_line(err)
    code, _, err = run(
        ["--results", str(FIXTURE), "--sweeps", str(deep), "--out", str(tmp_path / "o")], module="analysis.report"
    )
    assert code == 0, err
    assert "sweep folder has a name too long: the path is" in _problems((tmp_path / "o" / "README.md").read_text())


def test_report_into_a_folder_that_cannot_be_written_is_one_line():
    code, _, err = run(["--results", str(FIXTURE), "--out", "/proc/sphbench-fault-test"], module="analysis.report")
    line = one_line(err)
    assert code == 2 and "/proc" in line and ("cannot create a folder" in line or "not writable" in line)


@pytest.fixture(scope="module")
def previous_report(tmp_path_factory):
    from analysis import report

    out = tmp_path_factory.mktemp("previous") / "reports"
    report.build(FIXTURE, out)
    return out


@pytest.mark.parametrize(
    "fault,code,needle",
    [
        ("disk", 2, "File too large"),
        ("os.kill(os.getpid(), signal.SIGTERM)", 128 + signal.SIGTERM, "terminated; the previous report"),
        ("raise KeyboardInterrupt", 130, "interrupted; the previous report"),
    ],
)
def test_a_failed_report_leaves_the_previous_one_intact(previous_report, tmp_path, fault, code, needle):
    out = tmp_path / "reports"
    shutil.copytree(previous_report, out)
    before = snapshot(out)
    res = tmp_path / "results"
    shutil.copytree(FIXTURE, res)
    _results_file(res).write_text(
        json.dumps(_nan_samples(json.loads(_results_file(res).read_text()), 0, 1))
    )  # a new report would differ
    args = ["--results", str(res), "--out", str(out), "--sweeps", str(tmp_path / "none")]
    if fault == "disk":
        rc, _, err = run(args, module="analysis.report", preexec_fn=full_disk(20000))
    else:  # in the middle: after the first figure was written into the new folder
        prelude = (
            "import os, signal\nfrom analysis import plots\nreal = plots._save\n"
            f"def _save(fig, path):\n    real(fig, path)\n    {fault}\n"
            "plots._save = _save\n"
        )
        rc, _, err = run(args, module="analysis.report", prelude=prelude)
    assert rc == code
    assert needle in one_line(err)
    assert snapshot(out) == before
    assert sorted(os.listdir(tmp_path)) == ["reports", "results"]  # no temporary folder left


@pytest.mark.slow
def test_a_part_that_fails_on_its_data_is_named_and_the_rest_written(tmp_path):
    out = tmp_path / "reports"
    prelude = (
        "from analysis import tables\n"
        "def scaling(sel, n_min=10000):\n    raise RuntimeError('fit did not converge')\n"
        "tables.scaling = scaling\n"
    )
    code, _, err = run(
        ["--results", str(FIXTURE), "--out", str(out), "--sweeps", str(tmp_path / "none")],
        module="analysis.report",
        prelude=prelude,
    )
    assert code == 0, err
    readme = (out / "README.md").read_text()
    assert (
        "scaling for fixture-machine-352934ea failed on these results (RuntimeError: fit did "
        "not converge); left out" in _problems(readme)
    )
    assert "### Table 1" in readme and (out / "table1_cpu-fixture-machine-352934ea.csv").exists()


@pytest.mark.slow
def test_saved_time_series_round_trip_through_the_atomic_write(tmp_path):
    out = tmp_path / "series.npz"
    code, _, err = run(RUN + ["--save-every", "1", "--out", str(out)])
    assert code == 0, err
    with np.load(out) as f:
        assert f["x"].shape == (3, 50, 3) and Scene.from_json(str(f["scene"])).n == 50


# -------------------------------------------------------------------- records
def _copies(folder: Path, pattern: str, version: str | None = None, count: int | None = None) -> list[Path]:
    """Committed sweep records matching ``pattern`` copied into ``folder``, made by code
    ``version`` (default: the checked-out code's)."""
    from sph_core.study import sweep

    folder.mkdir(exist_ok=True)
    out = []
    for p in sorted(SWEEPS.glob(pattern))[:count]:
        rec = json.loads(p.read_text())
        rec["code_version"] = version or sweep.code_version()
        (folder / p.name).write_text(json.dumps(rec))
        out.append(folder / p.name)
    return out


def test_a_folder_where_a_record_or_its_bad_should_be_never_breaks_a_rerun(tmp_path):
    from sph_core.study import engine, sweep

    todo = sweep.cases("stiffness", quick=True)
    ids = [sweep.case_id(c) for c in todo]
    out = tmp_path / "records"
    out.mkdir()
    (out / f"{ids[0]}.json").mkdir()  # a folder where the record should be
    (out / f"{ids[0]}.json" / "x").write_text("x")
    (out / f"{ids[1]}.json").write_text("{trunc")  # a broken record, and a folder where its .bad goes
    (out / f"{ids[1]}.json.bad").mkdir()
    (out / f"{ids[1]}.json.bad" / "y").write_text("y")
    (out / f"{ids[2]}.json.bad").mkdir()  # a .bad folder beside a case that has no record

    def fake(case):  # a record at once; the last case finds a folder in its place meanwhile
        cid = sweep.case_id(case)
        if cid == ids[3]:
            (out / f"{cid}.json").mkdir()
        return {"case": case, "id": cid, "code_version": sweep.code_version(), "status": "ok", "error": 0.0}

    recs = sweep.run_cases(todo, str(out), engine.Serial(), progress=False, fn=fake)
    assert [r["id"] for r in recs] == ids
    for cid in ids:  # every record written, as a file, whatever held its names
        assert json.loads((out / f"{cid}.json").read_text())["id"] == cid
    assert (out / f"{ids[1]}.json.bad" / "y").read_text() == "y"  # kept
    assert (out / f"{ids[1]}.json.bad.1").read_text() == "{trunc"  # moved beside it
    assert (out / f"{ids[0]}.json.bad" / "x").exists() and (out / f"{ids[3]}.json.bad").is_dir()
    assert not list(out.glob(".*"))


def test_the_report_keeps_the_checked_out_codes_records_beside_a_foreign_one(tmp_path):
    from analysis import accuracy

    sw = tmp_path / "sweeps"
    current = _copies(sw, "stability-*.json")
    foreign = json.loads(current[0].read_text())
    foreign.update(id="stability-f0f0f0f0f0f0", code_version="f0f0f0f0f0f0", finished_utc="2026-12-23T00:00:00+00:00")
    (sw / "stability-f0f0f0f0f0f0.json").write_text(json.dumps(foreign))  # the newest to finish
    df, problems = accuracy.load_sweeps(sw, study=False)
    assert len(df) == len(current) and "f0f0f0f0f0f0" not in set(df["code_version"])
    assert problems == [
        f"{sw}: 1 sweep record(s) of other code left out (versions f0f0f0f0f0f0); delete them or rerun `make sweep`"
    ]


def test_records_of_other_code_only_are_shown_and_said_to_be_of_other_code(tmp_path):
    from analysis import accuracy
    from sph_core.study import sweep

    sw = tmp_path / "sweeps"
    old = _copies(sw, "stability-*.json", version="0ld0ld0ld0ld")
    _copies(sw, "stiffness-*.json", version="01de501de500", count=2)  # older still
    for p in sw.glob("stiffness-*.json"):
        rec = json.loads(p.read_text())
        p.write_text(json.dumps({**rec, "finished_utc": "2000-01-01T00:00:00+00:00"}))
    df, problems = accuracy.load_sweeps(sw, study=False)
    assert len(df) == len(old) and set(df["code_version"]) == {"0ld0ld0ld0ld"}
    assert (
        f"{sw}: no sweep record is of the checked-out code: the {len(old)} shown were made by code "
        f"version 0ld0ld0ld0ld while the checked-out code is {sweep.code_version()}; `make sweep` refreshes them"
    ) in problems
    assert f"{sw}: 2 sweep record(s) of other code left out (versions 01de501de500)" in problems[1]


def test_a_scene_rerun_on_new_code_replaces_its_own_records_and_hides_no_other_scene(tmp_path):
    # the still tank's records of the checked-out code, the dam break's of an older one:
    # each scene shows one code version, the dam break's said to be older
    import pandas as pd

    from analysis import accuracy
    from sph_core.study import sweep

    sw = tmp_path / "sweeps"
    recs = _copies(sw, "stability-*.json")
    scenes = pd.Series([json.loads(p.read_text())["case"]["scene"] for p in recs])
    assert {"hydrostatic", "dam-break"} <= set(scenes)
    stale = None
    for p in recs:
        rec = json.loads(p.read_text())
        if rec["case"]["scene"] == "dam-break":
            p.write_text(json.dumps({**rec, "code_version": "0ld0ld0ld0ld"}))
        elif rec["case"]["scene"] == "hydrostatic" and stale is None:  # one stale tank record beside the rest
            stale = p.with_name("stale-" + p.name)
            stale.write_text(json.dumps({**rec, "id": "x", "code_version": "0ld0ld0ld0ld"}))
    df, problems = accuracy.load_sweeps(sw, study=False)
    by_scene = df.groupby("scene")["code_version"].agg(set).to_dict()
    assert by_scene["hydrostatic"] == {sweep.code_version()} and by_scene["dam-break"] == {"0ld0ld0ld0ld"}
    assert len(df) == len(recs)  # every record but the stale tank one
    assert any("dam-break (" in p and "of code version 0ld0ld0ld0ld" in p for p in problems), problems
    assert any("1 sweep record(s) of other code left out" in p for p in problems), problems


def test_impossible_record_values_are_named_and_kept_out_of_the_tables(tmp_path):
    from analysis import accuracy

    sw = tmp_path / "sweeps"
    paths = _copies(sw, "accuracy-*.json")
    ok = [p for p in paths if json.loads(p.read_text())["status"] == "ok"]
    faults = {ok[0]: ("error", -0.5), ok[1]: ("error", float("nan")), ok[2]: ("cost_ms_per_sim_s", -3.0)}
    for p, (key, value) in faults.items():
        p.write_text(json.dumps({**json.loads(p.read_text()), key: value}))  # NaN: JSON's NaN
    df, problems = accuracy.load_sweeps(sw, study=False)
    assert len(df) == len(paths) - 3 and not set(df["id"]) & {p.stem for p in faults}
    for p, (key, value) in faults.items():
        what = "error" if key == "error" else "cost"
        assert f"{p}: impossible {what} {value!r} (a finite number >= 0 or none); left out" in " ".join(problems)
    assert (df["error"].dropna() >= 0).all() and (df["cost_ms_per_sim_s"].dropna() >= 0).all()
    assert not accuracy.pareto(df).index.difference(df.index).size


def test_non_numeric_rung_costs_are_named_and_left_out(tmp_path):
    from analysis import accuracy

    path = tmp_path / "rung_costs.json"
    good = {"rung": "thesis", "median_ms": 10.0, "ratio_to_thesis": 1.0, "neighbours_mean": 30.0}
    bad = {**good, "rung": "fast", "median_ms": "quick", "ratio_to_thesis": float("nan")}
    path.write_text(json.dumps({"rungs": [good, bad, [1]]}))
    problems = []
    table = accuracy.rung_costs(path, problems)
    assert list(table["rung"]) == ["thesis"]
    assert problems == [
        f"{path}: rung 'fast': median_ms 'quick', ratio_to_thesis nan not a finite number >= 0; "
        "left out of the price table",
        f"{path}: rung 2 has no name; left out of the price table",
    ]


def test_a_corrupt_rung_costs_file_leaves_out_its_price_table_only(tmp_path):
    from analysis import report

    sw = tmp_path / "sweeps"
    _copies(sw, "ladder-*.json")
    (tmp_path / "rung_costs.json").write_text('{"rungs": [')  # cut short
    out = tmp_path / "out"
    out.mkdir()
    problems = []
    text = "\n".join(report.accuracy_section(sw, out, problems))
    assert "### The model ladder" in text and "### The price of each rung" not in text
    assert [p for p in problems if "rung_costs.json" in p or "failed" in p] == [
        f"{tmp_path / 'rung_costs.json'}: corrupt rung costs file (JSONDecodeError: Expecting value: line 1 "
        "column 12 (char 11)); the price of each rung is left out"
    ]


@pytest.mark.parametrize("case", ["empty", "only-unreadable"])
def test_an_empty_peers_folder_is_said_of_the_peers_not_the_sweeps(tmp_path, case):
    from analysis import peers

    folder = tmp_path / "peers"
    folder.mkdir()
    if case == "only-unreadable":
        (folder / "peers-0.json").write_text("{")
    df, problems = peers.load_study(folder)
    assert df.empty and len(problems) == (1 if case == "empty" else 2)
    assert problems[-1].startswith(f"{folder}: no peer study records (run `make peers-study`")
    assert not [p for p in problems if "sweep" in p or "accuracy section" in p]


def _peers_benchmark(root: Path) -> Path:
    """A results tree with one Peers benchmark run (ours and SPlisHSPlasH WCSPH at N = 1000)."""
    mdir = root / "m1"
    (mdir / "sphbench-records").mkdir(parents=True)
    (mdir / "machine.json").write_text(json.dumps({"machine": "m1", "version": 1}))
    codes = ["numba-parallel-linear", "splishsplash-wcsph"]
    params = [[repr(c) for c in codes], ["1000"]]
    values = {"ms_per_step": [2.0, 5.0], "neighbours_mean": [28.0, 28.0], "threads": [2, 2], "steps": [500, 500]}
    results = {f"bench_peers.Peers.track_{k}": [v, params] for k, v in values.items()}
    write_asv_results(mdir / "abcdef01-existing.json", "abcdef0123456789", 1.7e12, results)
    return root


def test_a_sweep_folder_with_nothing_comparable_keeps_the_peers_table(tmp_path):
    from analysis import peers, report

    results = _peers_benchmark(tmp_path / "results")
    sw = tmp_path / "sweeps"
    _copies(sw, "stability-*.json")  # no accuracy or ladder case: nothing to set a peer against
    study, _ = peers.load_study(ROOT / "results" / "peers")
    assert not study.empty
    out = tmp_path / "out"
    out.mkdir()
    problems = []
    text = "\n".join(report.peers_section(results, sw, study, out, problems))
    assert "| splishsplash-wcsph" in text and (out / "peers.csv").exists()  # the Peers table
    assert "on m1: met at N = none; missed at N = 1,000 on 2 threads (2.50x)" in text  # the target, per machine
    assert "none of our cases is this accurate" in text and "0 can be compared" in text
    assert not [p for p in problems if "failed" in p]


@pytest.mark.parametrize("before", ["empty", "missing"])
def test_a_failed_report_where_there_was_none_says_nothing_written(tmp_path, before):
    out = tmp_path / "reports"
    if before == "empty":
        out.mkdir()
    prelude = (
        "from analysis import plots\nreal = plots._save\n"
        "def _save(fig, path):\n    real(fig, path)\n    raise KeyboardInterrupt\n"
        "plots._save = _save\n"
    )
    args = ["--results", str(FIXTURE), "--out", str(out), "--sweeps", str(tmp_path / "none")]
    rc, _, err = run(args, module="analysis.report", prelude=prelude)
    assert rc == 130 and one_line(err) == "analysis.report: interrupted; nothing written"
    assert (os.listdir(out) == []) if before == "empty" else not out.exists()


@pytest.mark.parametrize(
    "args,needle",
    [
        # a speed squared past 1.8e308: numpy's overflow in the divergence test itself
        (["--n", "300", "--steps", "60", "--precision", "f64", "--dt", "1e100", "--k", "1e100"], "max speed inf"),
        # a state the probes cannot sample (non-finite) before the divergence check: diverged, not exit 2
        (
            ["--scene", "spheric-test2", "--dx", "0.1", "--steps", "60", "--dt-mode", "fixed", "--dt", "0.02"],
            "non-finite",
        ),
    ],
)
def test_a_diverging_run_is_one_line_and_exit_3_whatever_warned_or_failed_on_the_way(tmp_path, args, needle):
    out = tmp_path / "d.npz"
    rc, stdout, err = run(["run", "--driver", "numba-serial", *args, "--out", str(out)])
    line = one_line(err)
    assert rc == 3 and line.startswith("sphbench: diverged at step ") and needle in line, err
    assert line.endswith("; nothing written") and not out.exists() and stdout == ""


def test_warnings_during_a_diverging_run_go_into_its_line_not_before_it(tmp_path):
    prelude = (
        "import warnings\nfrom sph_core.sim import diagnostics\nreal = diagnostics.divergence\n"
        "def divergence(state, scene, *a):\n"
        "    warnings.warn('overflow encountered in multiply', RuntimeWarning)\n"
        "    return real(state, scene, *a)\n"
        "diagnostics.divergence = divergence\n"
    )
    args = ["run", "--driver", "numba-serial", "--n", "300", "--steps", "60", "--dt", "1e6"]
    rc, _, err = run([*args, "--out", str(tmp_path / "d.npz")], prelude=prelude)
    line = one_line(err)
    assert rc == 3 and "diverged at step 50" in line
    assert "warned before: RuntimeWarning overflow encountered in multiply" in line, line
    # a run that finishes shows its warnings as before
    rc, _, err = run(
        ["run", "--driver", "numba-serial", "--n", "50", "--steps", "2", "--out", str(tmp_path / "ok.npz")],
        prelude=prelude,
    )
    assert rc == 0 and "RuntimeWarning: overflow encountered in multiply" in err


@pytest.mark.parametrize(
    "sig,code,word", [("SIGINT", 130, "interrupted"), ("SIGTERM", 128 + signal.SIGTERM, "terminated")]
)
def test_sigterm_in_the_middle_of_a_run_acts_as_ctrl_c(tmp_path, sig, code, word):
    prelude = (
        # Python's Ctrl-C handler even where the test runs in a background job (SIGINT ignored)
        "import os, signal\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from sph_core.sim import diagnostics\nreal = diagnostics.divergence\n"
        f"def divergence(*a):\n    os.kill(os.getpid(), signal.{sig})\n    return real(*a)\n"
        "diagnostics.divergence = divergence\n"
    )
    out = tmp_path / "o.npz"
    rc, stdout, err = run(
        ["run", "--driver", "numba-serial", "--n", "300", "--steps", "100000", "--out", str(out)], prelude=prelude
    )
    assert rc == code and one_line(err) == f"sphbench: {word}; nothing written" and stdout == ""
    assert os.listdir(tmp_path) == []
