"""Sweeps on Dask distributed: the same records as in-process, on a local cluster and on
a scheduler and worker started as processes; worker deaths and Ctrl-C.

Loopback addresses only; every wait is bounded; every process and cluster started here
is stopped by a finalizer, also when a test fails.
"""

import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cloudpickle
import pytest
import sweep_faults

from sph_core.study import engine, sweep

pytestmark = pytest.mark.slow  # each test starts a Dask cluster

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
# same-process results, field by field (the cost is a wall time, the worker differs)
COMPARED = (
    "id",
    "case",
    "code_version",
    "status",
    "error",
    "metrics",
    "reason",
    "steps",
    "t_sim",
    "dt_mean",
    "diverged_at_step",
    "error_message",
    "scene",
    "predicted_dt_bounds",
)
# one Numba thread per process here: no spinning threads on the shared 2-core machine;
# every process (a script in tests/, a `dask worker`) imports this checkout's code
ENV = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "tests")]))


def quick_cases():
    """The quick stiffness sweep (still tank and thesis cube, ok and diverged) and the
    quick dam break (a front series)."""
    return sweep.cases("stiffness", quick=True) + [
        c for c in sweep.cases("accuracy", quick=True) if c["scene"] == "dam-break"
    ]


def records(folder):
    """{id: record} of every record file; fails on a truncated one."""
    return {p.stem: json.loads(p.read_text()) for p in Path(folder).glob("*.json")}


def as_json(recs):
    """Records as they read back from JSON (tuples become lists)."""
    return json.loads(json.dumps({r["id"]: r for r in recs}))


@pytest.fixture
def one_numba_thread():
    """In-process cases on one Numba thread, like the workers (the results do not depend
    on it; spinning threads on a loaded 2-core machine do slow them down)."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


def wait_for(predicate, timeout, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def stop(proc, timeout=15):
    """SIGTERM, then SIGKILL, the whole session of ``proc``."""
    if proc.poll() is None:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout)
                break
            except subprocess.TimeoutExpired:
                continue


@pytest.fixture(scope="module")
def local_cluster():
    """A 2-worker local cluster (one Numba thread each); one retry after a worker death."""
    cloudpickle.register_pickle_by_value(sweep_faults)  # workers need not import tests/
    eng = engine.DaskEngine.local(workers=2, threads=1, retries=1)
    yield eng
    eng.close()
    cloudpickle.unregister_pickle_by_value(sweep_faults)


def test_local_cluster_gives_the_serial_records(tmp_path, local_cluster, one_numba_thread):
    todo = quick_cases()
    serial = sweep.run_cases(todo, str(tmp_path / "serial"), engine.Serial(), progress=False)
    dist = sweep.run_cases(todo, str(tmp_path / "dask"), local_cluster, progress=False)
    assert [r["id"] for r in dist] == [r["id"] for r in serial] == [sweep.case_id(c) for c in todo]
    assert {r["status"] for r in serial} == {"ok", "diverged"}
    for a, b in zip(serial, dist):  # the drivers are deterministic: equal to the bit
        for key in COMPARED:
            assert json.dumps(a.get(key)) == json.dumps(b.get(key)), (a["id"], key)
    assert all(r["worker"]["address"] is None for r in serial)
    workers = {r["worker"]["address"] for r in dist}
    assert workers <= set(local_cluster.client.scheduler_info(n_workers=-1)["workers"])
    assert all(r["worker"]["host"] and r["worker"]["pid"] != os.getpid() for r in dist)
    assert records(tmp_path / "dask") == as_json(dist)


def test_a_killed_worker_retries_its_case_and_a_poisoned_case_is_recorded_failed(tmp_path, local_cluster):
    todo = sweep.cases("stiffness", quick=True)
    poison = sweep._case("test", "hydrostatic", "numba-parallel", 0.1, n=100, **{sweep_faults.POISON: True})
    marks = tmp_path / "started"
    marks.mkdir()
    fn = functools.partial(sweep_faults.announced, folder=str(marks), sleep=1.0)
    out = tmp_path / "records"
    result = {}

    def run():
        try:
            result["records"] = sweep.run_cases(todo + [poison], str(out), local_cluster, progress=False, fn=fn)
        except BaseException as exc:  # reported by the test thread
            result["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    victim_id = sweep.case_id(todo[0])
    mark = wait_for(lambda: list(marks.glob(f"{victim_id}.*.started")), 300, "the first case to start")[0]
    pid = int(mark.read_text())
    assert pid != os.getpid()
    os.kill(pid, signal.SIGKILL)  # the worker dies in the middle of the case
    thread.join(600)  # generous: three worker restarts on a loaded machine
    assert not thread.is_alive(), "the sweep did not finish"
    assert "error" not in result, result.get("error")
    recs = {r["id"]: r for r in result["records"]}
    assert len(recs) == len(todo) + 1
    assert records(out) == as_json(recs.values())  # every record once, none truncated
    victim = recs[victim_id]
    assert victim["status"] == "ok" and victim["worker"]["pid"] != pid
    assert len(list(marks.glob(f"{victim_id}.*.started"))) == 2  # killed once, run again
    failed = recs[sweep.case_id(poison)]
    assert failed["status"] == "crashed" and failed["error_message"].startswith("KilledWorker")
    assert len(list(marks.glob(f"{sweep.case_id(poison)}.*.started"))) == 2  # 1 + 1 retry
    assert {r["status"] for r in recs.values() if r["id"] != failed["id"]} == {"ok", "diverged"}
    assert not list(out.glob(".*")) and not list(out.glob("*.bad"))


@pytest.fixture
def cluster_processes(tmp_path):
    """``dask scheduler`` and one ``dask worker`` as processes on 127.0.0.1: (the
    scheduler's address, the scheduler process, the worker process)."""
    dask = str(Path(PY).with_name("dask"))
    info = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [
                    dask,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(info),
                ],
                env=ENV,
                start_new_session=True,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        wait_for(lambda: info.exists() and info.stat().st_size, 120, "the scheduler file")
        address = json.loads(info.read_text())["address"]
        procs.append(
            subprocess.Popen(
                [dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard"],
                env=ENV,
                start_new_session=True,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        yield address, *procs
    finally:
        for p in reversed(procs):
            stop(p)


@pytest.fixture
def scheduler_and_worker(cluster_processes):
    """The address of a ``dask scheduler`` with one ``dask worker``, processes on 127.0.0.1."""
    return cluster_processes[0]


def test_a_sweep_on_an_existing_scheduler_writes_every_record(tmp_path, scheduler_and_worker):
    out = tmp_path / "records"
    run = subprocess.run(
        [
            PY,
            "-m",
            "sph_core.study.sweep",
            "stiffness",
            "--quick",
            "--out",
            str(out),
            "--scheduler",
            scheduler_and_worker,
        ],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    assert f"Dask scheduler {scheduler_and_worker}" in run.stdout
    recs = records(out)
    assert set(recs) == {sweep.case_id(c) for c in sweep.cases("stiffness", quick=True)}
    assert {r["status"] for r in recs.values()} == {"ok", "diverged"}
    addresses = {r["worker"]["address"] for r in recs.values()}
    assert len(addresses) == 1 and addresses.pop().startswith("tcp://127.0.0.1:")


def sweep_cli(args, timeout=60, env=None, script=False):
    """``python -m sph_core.study.sweep ARGS`` (``script``: through tests/sweep_faults.py) in a
    session of its own: (exit status, stdout, stderr, seconds); the status is None where
    it ran past ``timeout`` (it is then stopped)."""
    cmd = [PY, str(ROOT / "tests" / "sweep_faults.py")] if script else [PY, "-m", "sph_core.study.sweep"]
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [*cmd, *args],
        cwd=ROOT,
        env=env or ENV,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop(proc)
        out, err = proc.communicate()
        return None, out, err, timeout
    finally:
        stop(proc)
    return proc.returncode, out, err, time.monotonic() - t0


@pytest.mark.parametrize(
    "case,needle",
    [
        ("no-answer", "no Dask scheduler answered at tcp://127.0.0.1:9 within 2 s (--connect-timeout): "),
        ("file-missing", "scheduler.json: no such file (is the scheduler started"),
        ("file-not-json", "scheduler.json: not a scheduler file (not JSON: "),
        ("file-a-list", 'scheduler.json: not a scheduler file (no "address")'),
        ("file-no-address", 'scheduler.json: not a scheduler file (no "address")'),
        ("too-many-workers", "more worker processes than the"),
        ("too-many-threads", "more Numba threads than the"),
        ("workers-for-a-scheduler", "--workers sizes a local cluster; it does nothing with an existing scheduler"),
        ("threads-in-process", "--threads sizes a local cluster; it does nothing with --serial"),
        ("no-timeout", "--connect-timeout must be in (0, 3600] seconds, got inf"),
    ],
)
def test_dask_facing_inputs_are_one_line_and_exit_2_within_seconds(tmp_path, case, needle):
    """Checked before anything waits: no cluster starts, nothing is written, no wait for
    a scheduler file to appear or a scheduler to answer beyond the stated timeout."""
    out, info = tmp_path / "records", tmp_path / "scheduler.json"
    more = str(engine.machine_cores() + 1)
    args = {
        "no-answer": ["--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "2"],
        "too-many-workers": ["--workers", more],
        "too-many-threads": ["--threads", more],
        "workers-for-a-scheduler": ["--scheduler", "tcp://127.0.0.1:9", "--workers", "1"],
        "threads-in-process": ["--serial", "--threads", "1"],
        "no-timeout": ["--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "inf"],
    }.get(case, ["--scheduler-file", str(info)])
    text = {"file-not-json": "{'address': ", "file-a-list": "[1, 2]", "file-no-address": '{"type": "Scheduler"}'}
    if case in text:
        info.write_text(text[case])
    code, _, err, took = sweep_cli(["stiffness", "--quick", "--out", str(out), *args])
    assert code == 2 and took < 30, (code, took, err)
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err
    assert not out.exists() or not list(out.iterdir())


def test_a_lost_scheduler_is_one_line_with_the_finished_records_kept(tmp_path, cluster_processes):
    address, scheduler, _ = cluster_processes
    out, marks, log = tmp_path / "records", tmp_path / "started", tmp_path / "dask.log"
    marks.mkdir()
    args = ["stiffness", "--quick", "--out", str(out), "--scheduler", address, "--connect-timeout", "2"]
    env = dict(ENV, SWEEP_FAULTS_DIR=str(marks), SWEEP_FAULTS_SLEEP="2.0")
    proc = subprocess.Popen(
        [PY, str(ROOT / "tests" / "sweep_faults.py"), *args, "--log", str(log)],
        cwd=ROOT,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        wait_for(lambda: list(out.glob("*.json")), 300, "the first record")
        os.killpg(scheduler.pid, signal.SIGKILL)  # the scheduler is lost, the worker on its own
        _, stderr = proc.communicate(timeout=120)
    finally:
        stop(proc)
    kept = records(out)  # every finished record, complete
    assert proc.returncode == 1, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("sweep: ") and "Traceback" not in stderr, stderr
    assert f"{len(kept)} of 4 records in {out} are kept, the same command resumes (Dask's log: {log})" in stderr
    assert 1 <= len(kept) < 4 and not list(out.glob(".*"))
    assert "distributed.client" in log.read_text()  # the client's side of it, in the log


@pytest.mark.parametrize("where", [["--serial"], ["--workers", "2", "--threads", "1"]])
def test_sigterm_keeps_finished_records_and_is_one_line_exit_143(tmp_path, where):
    """SIGTERM to the whole process group (a batch system's cancel; a local cluster's
    workers included)."""
    out, marks = tmp_path / "records", tmp_path / "started"
    marks.mkdir()
    log = [] if "--serial" in where else ["--log", str(tmp_path / "dask.log")]  # not in /tmp
    env = dict(ENV, SWEEP_FAULTS_DIR=str(marks), SWEEP_FAULTS_SLEEP="1.0")
    proc = subprocess.Popen(
        [PY, str(ROOT / "tests" / "sweep_faults.py"), "stiffness", "--quick", "--out", str(out), *where, *log],
        cwd=ROOT,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        wait_for(lambda: list(out.glob("*.json")), 300, "the first record")
        os.killpg(proc.pid, signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
    finally:
        stop(proc)
    kept = records(out)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("sweep: terminated; ") and "Traceback" not in stderr
    assert f"{len(kept)} of 4 records in {out} are kept, the same command resumes" in stderr
    assert 1 <= len(kept) < 4 and not list(out.glob(".*"))


@pytest.mark.parametrize("fault", ["full", "removed"])
def test_a_full_or_removed_out_during_a_sweep_is_one_line(tmp_path, fault):
    out, marks = tmp_path / "records", tmp_path / "started"
    marks.mkdir()
    env = dict(ENV, SWEEP_FAULTS_DIR=str(marks), SWEEP_FAULTS_SLEEP="1.0")
    if fault == "full":
        env["SWEEP_FAULTS_FULL_AFTER"] = "1"  # the disk is full after the first record
    proc = subprocess.Popen(
        [PY, str(ROOT / "tests" / "sweep_faults.py"), "stiffness", "--quick", "--out", str(out), "--serial"],
        cwd=ROOT,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        wait_for(lambda: list(out.glob("*.json")), 300, "the first record")
        if fault == "removed":
            shutil.rmtree(out)
        _, stderr = proc.communicate(timeout=300)
    finally:
        stop(proc)
    assert proc.returncode == 2, stderr
    assert (
        stderr.count("\n") == 1 and stderr.startswith("sweep: cannot write the record ") and "Traceback" not in stderr
    )
    if fault == "full":
        assert "No space left on device; 1 of 4 records in" in stderr and len(records(out)) == 1
        assert not list(out.glob(".*"))  # no temporary file left
    else:
        assert f"No such file or directory; {out} is gone, with every record" in stderr


def _default_sigint():
    """The child's SIGINT as a terminal's: a runner that starts the suite in the background
    (``cmd &`` without job control, nohup) ignores SIGINT, and the child would inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("where", [["--serial"], ["--workers", "2", "--threads", "1"]])
def test_ctrl_c_keeps_finished_records_and_a_rerun_resumes(tmp_path, where):
    """Ctrl-C in a terminal: SIGINT to the whole process group (a local cluster's
    workers included)."""
    out, marks = tmp_path / "records", tmp_path / "started"
    marks.mkdir()
    log = [] if "--serial" in where else ["--log", str(tmp_path / "dask.log")]  # not in /tmp
    env = dict(ENV, SWEEP_FAULTS_DIR=str(marks), SWEEP_FAULTS_SLEEP="1.0")
    proc = subprocess.Popen(
        [PY, str(ROOT / "tests" / "sweep_faults.py"), "stiffness", "--quick", "--out", str(out), *where, *log],
        cwd=ROOT,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_default_sigint,
    )
    try:
        wait_for(lambda: list(out.glob("*.json")), 300, "the first record")
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        stop(proc)
    assert proc.returncode == 130, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("sweep: interrupted"), stderr
    kept = records(out)
    assert 1 <= len(kept) < 4  # finished ones kept, complete; the sweep did not finish
    assert not list(out.glob(".*"))
    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*.json")}
    rerun = subprocess.run(
        [PY, "-m", "sph_core.study.sweep", "stiffness", "--quick", "--out", str(out), "--serial"],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(kept)} recorded before" in rerun.stdout
    assert len(records(out)) == 4
    assert {n: (out / n).stat().st_mtime_ns for n in stamps} == stamps  # kept, not rerun


def test_the_report_reads_serial_and_distributed_records_together(tmp_path, local_cluster, one_numba_thread):
    from analysis.accuracy import load_sweeps

    todo = sweep.cases("stiffness", quick=True)
    sweep.run_cases(todo[:2], str(tmp_path), engine.Serial(), progress=False)
    sweep.run_cases(todo, str(tmp_path), local_cluster, progress=False)
    df, problems = load_sweeps(tmp_path)
    # only the other sweeps of the study are missing: one stiffness sweep, two engines
    assert [p for p in problems if "no records of the" not in p] == [] and len(df) == 4
    by_id = {r["id"]: r for r in records(tmp_path).values()}
    assert sum(by_id[sweep.case_id(c)]["worker"]["address"] is None for c in todo) == 2
    assert set(df["status"]) == {"ok", "diverged"} and df["machine"].notna().all()
