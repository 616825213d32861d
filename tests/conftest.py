"""Shared fixtures: small scenes with real neighbours (the helpers are in helpers.py),
and the threads of a pytest-xdist worker."""

import os

import pytest

from sph_core.sim.scenes import thesis_cube


@pytest.fixture
def dense_cube():
    """The thesis cube at spacing 0.6 h: ~16 neighbours per particle, N = 1000."""
    return thesis_cube(1000, precision="f64", spacing_factor=0.6)


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """The quick variant of the study the report is about (``sweep.STUDY``, as ``make
    sweep-quick`` runs it), run once for the session: (its folder, {sweep: records}).
    Read only: a test that writes copies the records it needs."""
    from sph_core.study import sweep

    folder = tmp_path_factory.mktemp("quick-study")
    records = {name: sweep.run_sweep(name, str(folder), quick=True, progress=False) for name in sweep.STUDY}
    return folder, records


def pytest_configure(config):
    """Under pytest-xdist (``make test``: one worker per core), each worker's share of the
    cores: Numba's threads in this process (``numba.set_num_threads``) and Taichi's CPU
    threads (``TI_CPU_MAX_NUM_THREADS``, read by ``ti.init``).  Two workers each running a
    2-thread OpenMP loop on 2 cores spin against each other: a numba-parallel run took 10x
    its time alone (measured: 113 s against 11 s).  ``NUMBA_NUM_THREADS`` stays as it is:
    Numba rereads it at every compilation and refuses a value other than its running
    pool's.  Outside xdist nothing is set: a test run alone, or asv, gets every core."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if not os.environ.get("PYTEST_XDIST_WORKER") or workers < 2:
        return
    import numba

    share = max(1, (os.cpu_count() or 1) // workers)
    numba.set_num_threads(min(share, numba.config.NUMBA_NUM_THREADS))
    os.environ.setdefault("TI_CPU_MAX_NUM_THREADS", str(share))


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist reads the groups
def pytest_collection_modifyitems(items):
    """A test module that defines ``order_key(item)`` has its tests run sorted by it
    (stable, the module's tests still together): tests/test_taichi.py groups its tests by
    the Taichi runtime they need, as every switch of arch or precision re-initialises
    Taichi and loads every kernel again (seconds per driver, even from Taichi's cache).

    For pytest-xdist's ``--dist loadgroup`` (``make test`` runs one worker per core): every
    test that uses the session's ``quick_study`` is in one group, so the study runs once,
    and a module that defines ``xdist_group(item)`` names its tests' groups (None: no
    group).  A group runs in one worker, in this order: the Taichi tests of one runtime
    (arch, precision) share a group across modules, so a model's kernels are compiled
    once, by the first of them, and found in the runtime by the rest."""
    for item in items:
        module = getattr(item, "module", None)
        group = getattr(module, "xdist_group", None)
        name = (
            "quick-study"
            if "quick_study" in getattr(item, "fixturenames", ())
            else (group(item) if group is not None else None)
        )
        if name is not None:
            item.add_marker(pytest.mark.xdist_group(name))
        if name == "quick-study":  # the study runs minutes before its first user
            item.add_marker(pytest.mark.slow)
    start = 0
    while start < len(items):
        module = getattr(items[start], "module", None)
        end = start
        while end < len(items) and getattr(items[end], "module", None) is module:
            end += 1
        key = getattr(module, "order_key", None)
        if key is not None:
            items[start:end] = sorted(items[start:end], key=key)
        start = end
