"""Fault injection for the sweep tests: case functions that announce themselves, wait,
or kill their own process, wrapped around the real ``sweep.compute_case``.

``python tests/sweep_faults.py ARGS`` is ``python -m sph_core.study.sweep ARGS`` with every
case announced (a file ``<SWEEP_FAULTS_DIR>/<case id>.<pid>.started``) and then held
for ``SWEEP_FAULTS_SLEEP`` seconds, so a test can interrupt a run in the middle; with
``SWEEP_FAULTS_FULL_AFTER=K`` the disk is full after K records (every later ``fsync`` of
the client fails with ENOSPC, as on a full disk).
"""

import errno
import os
import sys
import time

from sph_core.study import sweep

POISON = "poison"  # a case with this parameter kills its worker every time
_compute = sweep.compute_case


def announced(case, folder=None, sleep=None):
    """Announce the case in ``folder``, wait ``sleep`` seconds, then compute it (or, for
    a poisoned case, kill this process).  Defaults: SWEEP_FAULTS_DIR, SWEEP_FAULTS_SLEEP."""
    folder = folder or os.environ.get("SWEEP_FAULTS_DIR")
    if folder:
        name = f"{sweep.case_id(case)}.{os.getpid()}.started"
        with open(os.path.join(folder, name), "w") as f:
            f.write(str(os.getpid()))
    time.sleep(float(sleep if sleep is not None else os.environ.get("SWEEP_FAULTS_SLEEP", "0")))
    if case["params"].get(POISON):
        os._exit(13)  # like a worker killed for memory: no exception, no record
    return _compute(case)


def full_after(k: int):
    """``os.fsync`` that fails with ENOSPC after ``k`` calls."""
    real, calls = os.fsync, [0]

    def fsync(fd):
        calls[0] += 1
        if calls[0] > k:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    return fsync


if __name__ == "__main__":
    sweep.compute_case = announced  # run_cases looks it up when it starts
    if os.environ.get("SWEEP_FAULTS_FULL_AFTER"):
        os.fsync = full_after(int(os.environ["SWEEP_FAULTS_FULL_AFTER"]))
    sys.exit(sweep.main())
