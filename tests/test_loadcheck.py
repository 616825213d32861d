"""The machine's load around a measurement (sph_core/machine/loadcheck.py): the rule that calls a
run loaded, what the monitor records, and ``sphbench bench`` warning beside a CPU hog."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from sph_core.cli import main
from sph_core.machine import loadcheck

QUIET = {
    "cores": 2,
    "before": {"load1": 0.1, "steal": 0.0, "others": 0.01, "window_s": 0.2},
    "during": {"steal": 0.0, "others": 0.02, "wall_s": 3.0},
    "after": {"load1": 0.9, "steal": 0.0, "others": 0.01, "window_s": 0.2},
}


def _with(part, **values):
    return {**QUIET, part: {**QUIET[part], **values}}


def test_the_rule():
    assert not loadcheck.is_loaded(QUIET) and loadcheck.status(QUIET) == "quiet"
    # other processes during the timed steps, steal in any window
    assert loadcheck.load_reasons(_with("during", others=0.3)) == [
        "other processes used 30% of the CPU time during the timed steps"
    ]
    assert loadcheck.is_loaded(_with("after", steal=0.06))
    assert not loadcheck.is_loaded(_with("during", others=0.25))  # the bound itself is quiet
    # busy just before but not while timed: the timed steps decide
    assert not loadcheck.is_loaded(_with("before", others=0.9))
    # timed steps too short to measure: the window before decides
    short = {**_with("before", others=0.5), "during": {"steal": None, "others": None, "wall_s": 0.01}}
    assert loadcheck.load_reasons(short) == ["other processes used 50% of the CPU time just before the run"]
    # the load average decides only where the shares are unknown (it counts our own runs)
    assert not loadcheck.is_loaded(_with("before", load1=1.5))
    unknown = {
        "cores": 2,
        "before": {"load1": 1.5, "steal": None, "others": None},
        "during": {"steal": None, "others": None, "wall_s": 3.0},
    }
    assert loadcheck.is_loaded(unknown) and "1-minute load average 1.50" in loadcheck.load_reasons(unknown)[0]
    assert not loadcheck.is_loaded({**unknown, "before": {**unknown["before"], "load1": 0.9}})
    # a record from before the load was recorded: not loaded, "load not recorded"
    assert not loadcheck.is_loaded(None) and loadcheck.status(None) == "load not recorded"
    # a run done in child processes (a peer's): a check that took only its own process's
    # CPU as the run's (no "own": older records) saw the run as other load
    assert loadcheck.status(QUIET, children=True) == loadcheck.NOT_COMPARABLE
    assert loadcheck.status({**QUIET, "own": loadcheck.OWN}, children=True) == "quiet"
    assert loadcheck.status(None, children=True) == "load not recorded"


def test_the_monitor_records_before_during_and_after():
    m = loadcheck.Monitor(seconds=0.05)
    m.before()
    m.start()
    t = time.perf_counter()
    while time.perf_counter() - t < 0.6:  # long enough for the CPU-time ticks
        pass
    m.stop()
    m.after()
    load = json.loads(json.dumps(m.record()))  # it goes into JSON records as it is
    assert load["cores"] >= 1 and load["rule"] == loadcheck.RULE and load["own"] == loadcheck.OWN
    for part in ("before", "during", "after"):
        for key in ("steal", "others"):
            v = load[part][key]
            assert v is None or 0.0 <= v <= 1.0, (part, key, v)
    assert load["during"]["wall_s"] >= 0.6 and load["during"]["others"] is not None
    # our own busy loop is not "other processes"
    assert load["during"]["others"] < 0.9
    m = loadcheck.Monitor(seconds=0.05)
    m.start()
    m.stop()  # a few microseconds: no shares, not a zero
    assert m.record()["during"]["others"] is None


BUSY_CHILD = (
    "import time\nt = time.process_time()\nwhile time.process_time() - t < {s}: pass\nprint('done', flush=True)\n"
)


def test_a_child_process_is_the_runs_own_work():
    """A peer runs in a child process: its CPU time counts as this process's (``own``), live
    or waited for, so the rule never calls a peer's own run loaded."""
    a = loadcheck._counters()
    subprocess.run([sys.executable, "-c", BUSY_CHILD.format(s=0.6)], check=True)  # waited for
    b = loadcheck._counters()
    assert b["own"] - a["own"] >= 0.55, (a, b)
    child = subprocess.Popen([sys.executable, "-c", BUSY_CHILD.format(s=30)], stdout=subprocess.PIPE)
    try:
        time.sleep(0.8)  # the child is running: its CPU so far is read from it
        c = loadcheck._counters()
        assert c["own"] - b["own"] >= 0.3, (b, c)
    finally:
        child.kill()
        child.wait()
    d = loadcheck._counters()  # once it is reaped its time moves to children_*: never counted twice
    assert c["own"] - 0.05 <= d["own"] <= c["own"] + 0.25, (c, d)


@pytest.mark.skipif(loadcheck.logical_cores() > 16, reason="would take too many CPU hogs")
def test_bench_warns_beside_a_cpu_hog_and_records_the_run_as_loaded(capsys):
    # over half the machine, each started by a shell that exits at once: not our children
    # (a child's CPU is the run's own), as another user's processes would be
    hogs = [
        int(
            subprocess.run(
                ["sh", "-c", f"'{sys.executable}' -c 'while True: pass' >/dev/null 2>&1 & echo $!"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )
        for _ in range(loadcheck.logical_cores() // 2 + 1)
    ]
    try:
        time.sleep(0.5)
        code = main(
            ["bench", "--driver", "numba-serial", "--n", "300", "--steps", "12", "--warmup", "2", "--json", "--compact"]
        )
    finally:
        for pid in hogs:
            os.kill(pid, signal.SIGKILL)
    out, err = capsys.readouterr()
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("sphbench: warning:")]
    assert warnings and warnings[0].startswith(
        "sphbench: warning: the machine is busy before the run, so its timings will be noisy (other processes used"
    )
    d = json.loads(out)
    assert loadcheck.is_loaded(d["load"]) and d["load"]["before"]["others"] > loadcheck.OTHERS_MAX
