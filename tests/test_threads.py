"""The Threads benchmark (numba-parallel's thread scaling in its best configuration):
its parameters and skip logic, one real protocol run through its setup at a small N, and
the report's thread-scaling table and figure from fixture results.

The fixture results (tests/fixtures/results, a real asv run at N = 1000) have no Threads
results: a copy in ``tmp_path`` gets them, made from the fixture's numba-parallel run the
way asv stores them (params ``threads``, ``n``; one record per thread count), its real
samples scaled per thread count.
"""

import ast
import importlib.util
import json
import shutil
from pathlib import Path

import numba
import pytest

from analysis import plots, report, tables
from analysis.load import load_results
from benchmarks import common
from benchmarks.common import BEST_CONFIG, Settings, thread_counts, threads_n, threads_unavailable

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = Path(__file__).parent / "fixtures" / "results"
MACHINE = "fixture-machine"
FULL = "352934ea"  # the fixture's full-protocol commit
LOADED = {
    "cores": 2,
    "before": {"load1": 0.1, "steal": 0.0, "others": 0.01, "window_s": 0.2},
    "during": {"steal": 0.0, "others": 0.61, "wall_s": 3.0},
    "after": {"load1": 0.9, "steal": 0.0, "others": 0.01, "window_s": 0.2},
}


# ----------------------------------------------------------------- params and skips


def test_thread_counts_reach_the_machines_cores_and_can_be_set():
    assert thread_counts(env={}, cores=6) == [1, 2, 4, 6, 8, 16, 32, 64, 128]
    assert thread_counts(env={}, cores=2) == [1, 2, 4, 8, 16, 32, 64, 128]
    assert thread_counts(env={"SPHBENCH_THREADS": "2, 1,2"}) == [1, 2]
    for bad in ("two", "0,1"):
        with pytest.raises(ValueError, match="SPHBENCH_THREADS"):
            thread_counts(env={"SPHBENCH_THREADS": bad})
    # the protocol's largest N (75,000 in the full protocol) unless set
    assert threads_n(Settings(), env={}) == 75000
    assert threads_n(Settings(n=(1000, 5000)), env={}) == 5000
    assert threads_n(Settings(), env={"SPHBENCH_THREADS_N": "300"}) == 300
    with pytest.raises(ValueError, match="SPHBENCH_THREADS_N"):
        threads_n(Settings(), env={"SPHBENCH_THREADS_N": "many"})


def test_a_thread_count_the_machine_cannot_run_is_skipped_with_its_reason():
    s = Settings()
    assert threads_unavailable(2, s, cores=2, numba_max=2) is None
    assert threads_unavailable(4, s, cores=2, numba_max=2) == "4 threads: this machine has 2 logical cores"
    why = threads_unavailable(2, s, cores=4, numba_max=1)
    assert "NUMBA_NUM_THREADS is 1" in why
    assert "not in SPHBENCH_DRIVERS" in threads_unavailable(1, Settings(drivers=("numba-serial",)))
    assert common.threads_run(10**6, 300, s) == {"unavailable": threads_unavailable(10**6, s)}  # no protocol run at all


def _bench_module(monkeypatch, tmp_path, **env):
    """benchmarks/bench_protocol.py imported afresh with these SPHBENCH_* settings, its
    records going under ``tmp_path`` (as asv's run would put them)."""
    for key, value in {
        "SPHBENCH_N": "300",
        "SPHBENCH_STEPS": "12",
        "SPHBENCH_WARMUP": "2",
        "SPHBENCH_RESULTS_DIR": str(tmp_path / "results"),
        "SPHBENCH_MACHINE": "test-machine",
        "SPHBENCH_COMMIT": "0123456789abcdef",
        **env,
    }.items():
        monkeypatch.setenv(key, value)
    for key in ("SPHBENCH_THREADS", "SPHBENCH_THREADS_N", "SPHBENCH_DRIVERS", "ASV_COMMIT", "ASV_CONF_DIR"):
        if key not in env:
            monkeypatch.delenv(key, raising=False)
    spec = importlib.util.spec_from_file_location("bench_under_test", ROOT / "benchmarks" / "bench_protocol.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_threads_benchmark_runs_the_protocol_on_the_threads_asked_for(monkeypatch, tmp_path):
    bench = _bench_module(monkeypatch, tmp_path)
    cores = common.logical_cores()
    assert bench.Threads.param_names == ["threads", "n"]
    assert bench.Threads.params == (thread_counts(), [300])  # N: the largest SPHBENCH_N
    assert 1 in bench.Threads.params[0] and cores in bench.Threads.params[0]
    before = numba.get_num_threads()
    b = bench.Threads()
    b.setup(1, 300)
    assert numba.get_num_threads() == before  # restored after the run
    run = b.run
    assert run["config"] == "threads" and run["threads_requested"] == 1
    assert run["driver_info"]["threads"] == 1 and run["driver_info"]["hash"] == "linear"
    skin_h = BEST_CONFIG["numba-parallel"]["skin_h"]  # the best configuration's Verlet list
    assert run["driver_info"]["skin"] == pytest.approx(skin_h * run["scene"]["h"]) and skin_h > 0
    assert b.track_threads(1, 300) == 1
    assert len(b.track_step_time(1, 300)["samples"]) == 10  # 12 steps - 2 dropped
    assert b.track_protocol_steps(1, 300) == 12
    assert run["load"]["during"] is not None  # the load around it, as every protocol run
    records = sorted((tmp_path / "results" / "test-machine" / "sphbench-records").glob("*.record"))
    assert [p.name for p in records] == ["01234567-env-numba-parallel-linear-threads-1-300.record"]
    assert json.loads(records[0].read_text())["driver_info"]["threads"] == 1
    if cores >= 2 and numba.config.NUMBA_NUM_THREADS >= 2:
        b.setup(2, 300)
        assert b.run["driver_info"]["threads"] == 2 and b.track_threads(2, 300) == 2
    with pytest.raises(NotImplementedError, match=f"this machine has {cores} logical core"):
        b.setup(cores + 1, 300)


def test_threads_benchmark_is_skipped_without_numba_parallel(monkeypatch, tmp_path):
    bench = _bench_module(monkeypatch, tmp_path, SPHBENCH_DRIVERS="numba-serial", SPHBENCH_THREADS="1,2")
    assert bench.Threads.params == ([1, 2], [300])
    with pytest.raises(NotImplementedError, match="numba-parallel is not in SPHBENCH_DRIVERS"):
        bench.Threads().setup(1, 300)


# ----------------------------------------------------------------- the report


def _without_threads(root: Path) -> Path:
    """``root`` (a copy of the fixture) with no Threads results or records, whether or not
    the fixture has them (tests/fixtures/make_results.sh runs every benchmark)."""
    for path in root.glob("*/*.json"):
        if path.name != "machine.json":
            data = json.loads(path.read_text())
            data["results"] = {k: v for k, v in data["results"].items() if ".Threads." not in k}
            path.write_text(json.dumps(data))
    for path in root.glob("*/sphbench-records/*-threads-*.record"):
        path.unlink()
    return root


def _plain(tmp_path) -> Path:
    root = tmp_path / "plain"
    shutil.copytree(FIXTURE, root)
    return _without_threads(root)


def _with_threads(tmp_path, factors=None, edit=None) -> Path:
    """A copy of the fixture with Threads results at N = 1000 for 1, 2 and 4 threads (4
    skipped: above the fixture machine's 2 cores, so no record), made from the fixture's
    full-protocol numba-parallel run, its samples times ``factors[threads]``; ``edit(rec)``
    changes each new record."""
    factors = factors or {1: 1.0, 2: 0.55}
    root = tmp_path / "results"
    shutil.copytree(FIXTURE, root)
    _without_threads(root)
    counts = [1, 2, 4]
    path = next(root.glob(f"{MACHINE}/{FULL}-*.json"))
    data = json.loads(path.read_text())
    cols = data["result_columns"]
    for key in [k for k in data["results"] if k.startswith("bench_protocol.Protocol.")]:
        row = dict(zip(cols, data["results"][key]))
        drivers = [ast.literal_eval(v) for v in row["params"][0]]
        assert row["params"][1] == ["1000"]
        i = drivers.index("numba-parallel")
        new = dict(row, params=[[str(k) for k in counts], ["1000"]])
        for col in ("result", "samples", "stats_ci_99_a", "stats_ci_99_b", "stats_q_25", "stats_q_75"):
            if isinstance(row.get(col), list):
                new[col] = [row[col][i] if k in factors else None for k in counts]
        if key.endswith("track_step_time"):
            new["samples"] = [[s * factors[k] for s in row["samples"][i]] if k in factors else None for k in counts]
        data["results"][key.replace(".Protocol.", ".Threads.")] = [new.get(c) for c in cols]
    path.write_text(json.dumps(data))
    records = root / MACHINE / "sphbench-records"
    base = json.loads((records / f"{FULL}-env-numba-parallel-1000.record").read_text())
    for k in factors:
        rec = dict(base, config="threads", threads_requested=k)
        rec["driver_info"] = dict(base["driver_info"], threads=k, hash="linear")
        if edit is not None:
            edit(rec)
        (records / f"{FULL}-env-numba-parallel-linear-threads-{k}-1000.record").write_text(json.dumps(rec))
    return root


def test_loader_keeps_the_threads_runs_apart_from_the_protocol_tables(tmp_path):
    loaded = load_results(_with_threads(tmp_path))
    plain = load_results(_plain(tmp_path))
    assert len(loaded.frame) == len(plain.frame)  # Tables 1-2 never see them
    assert loaded.problems == plain.problems
    t = loaded.threads.set_index("threads_requested")
    assert list(t.index) == [1, 2, 4]
    assert list(t["status"]) == ["ok", "ok", "skipped"]
    assert set(t["driver"]) == {"numba-parallel (linear hash)"} and set(t["config"]) == {"threads"}
    assert t.loc[1, "threads"] == 1 and t.loc[2, "threads"] == 2 and t.loc[2, "hash"] == "linear"
    assert t.loc[2, "median_ms"] == pytest.approx(0.55 * t.loc[1, "median_ms"])
    assert plain.threads.empty


def test_thread_scaling_table_and_figure_from_the_results(tmp_path):
    loaded = load_results(_with_threads(tmp_path))
    runs = tables.thread_runs(loaded.threads, MACHINE)
    assert sorted(runs["threads_requested"]) == [1, 2] and set(runs["commit"].str[:8]) == {FULL}
    table = tables.thread_scaling(runs)
    assert list(table.columns) == ["mean ms per step", "speedup over 1 thread", "parallel efficiency"]
    assert table.index.name == "threads" and list(table.index) == [1, 2]
    one = runs[runs["threads_requested"] == 1]["mean_ms"].iloc[0]
    assert table["mean ms per step"].iloc[0] == pytest.approx(one)
    assert list(table["speedup over 1 thread"]) == pytest.approx([1.0, 1 / 0.55])
    assert list(table["parallel efficiency"]) == pytest.approx([1.0, 1 / 0.55 / 2])
    png = plots.thread_scaling(table, "numba-parallel (linear hash): thread scaling", tmp_path / "threads.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # without a 1-thread run there is nothing to divide by: empty cells, not made-up ones
    no_one = tables.thread_scaling(runs[runs["threads_requested"] == 2])
    assert list(no_one.index) == [2] and no_one["speedup over 1 thread"].isna().all()
    assert tables.thread_scaling(tables.thread_runs(load_results(_plain(tmp_path)).threads, MACHINE)).empty


def test_report_shows_the_thread_scaling_in_the_machine_section(tmp_path):
    report.build(_with_threads(tmp_path), tmp_path / "out")
    out = tmp_path / "out"
    readme = (out / "README.md").read_text()
    section = readme[readme.index(f"## Results on {MACHINE}") : readme.index("## Hardware")]
    part = section[section.index("### Thread scaling") :]
    assert f"N = 1,000, commit `{FULL}`" in part
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in part.splitlines() if line.startswith("|")]
    assert rows[0] == ["threads", "mean ms per step", "speedup over 1 thread", "parallel efficiency"]
    assert len(rows) == 4 and rows[3][0] == "2" and rows[3][2:] == ["1.82", "0.91"]  # header, rule, 1, 2
    assert not any("nan" in c.lower() or "none" in c.lower() for r in rows for c in r)
    tag = f"{MACHINE}-{FULL}"
    assert f"![fig_threads-{tag}](fig_threads-{tag}.png)" in part and (out / f"fig_threads-{tag}.png").exists()
    assert f"(thread_scaling-{tag}.csv)" in part and (out / f"thread_scaling-{tag}.csv").exists()


def test_report_says_when_there_is_no_thread_scaling_yet(tmp_path):
    report.build(_plain(tmp_path), tmp_path / "out")
    readme = (tmp_path / "out" / "README.md").read_text()
    section = readme[readme.index(f"## Results on {MACHINE}") : readme.index("## Hardware")]
    assert "No thread-scaling results yet: `make bench` runs them" in section
    assert not list((tmp_path / "out").glob("fig_threads-*"))


def test_a_threads_run_under_load_or_on_other_threads_is_left_out_and_named(tmp_path):
    def edit(rec):
        if rec["threads_requested"] == 2:
            rec["load"] = LOADED

    loaded = load_results(_with_threads(tmp_path, edit=edit))
    assert list(tables.thread_runs(loaded.threads, MACHINE)["threads_requested"]) == [1]
    assert any("Threads benchmark, taken under load" in p and "2 threads (" in p for p in loaded.problems)

    def other(rec):
        rec["driver_info"]["threads"] = 1  # asked for 2, ran on 1

    loaded = load_results(_with_threads(tmp_path / "b", edit=other))
    assert list(tables.thread_runs(loaded.threads, MACHINE)["threads_requested"]) == [1]
    named = [p for p in loaded.problems if "ran on another thread count than asked for" in p]
    assert len(named) == 1 and "2 threads (recorded 1)" in named[0]


@pytest.mark.parametrize(
    "env,needle",
    [
        ({"SPHBENCH_THREADS": "1,x"}, "SPHBENCH_THREADS must be comma-separated integers"),
        ({"SPHBENCH_THREADS_N": "0"}, "SPHBENCH_THREADS_N: particle counts must be in"),
        ({"SPHBENCH_THREADS_N": "2147483647"}, "SPHBENCH_THREADS_N 2147483647: needs about"),
    ],
)
def test_make_bench_machine_checks_the_threads_settings_before_registering(monkeypatch, tmp_path, capsys, env, needle):
    for key in ("SPHBENCH_THREADS", "SPHBENCH_THREADS_N", "SPHBENCH_N", "SPHBENCH_DRIVERS"):
        monkeypatch.delenv(key, raising=False)
    for key, value in {**env, "HOME": str(tmp_path)}.items():
        monkeypatch.setenv(key, value)
    assert common.main(["threads-test-machine"]) == 2
    assert needle in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # ~/.asv-machine.json not touched
