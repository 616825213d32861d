"""The floor (sph_core.bench.floor): numba-parallel's density and force passes over a fixed
neighbour list, the same formulas as the driver's step; ``sphbench bench --floor``."""

import json
import math
import re

import numpy as np
import pytest

from sph_core.bench import floor
from sph_core.cli import main
from sph_core.sim.drivers import make_driver
from sph_core.sim.scenes import thesis_cube

from helpers import rel_err


@pytest.fixture(scope="module")
def scene():
    # ~16 neighbours per particle at spacing 0.6 h, f32 (the suite's precision)
    return thesis_cube(2000, spacing_factor=0.6)


def test_floor_density_pass_gives_the_drivers_densities(scene):
    drv = floor.prepare(scene)
    rho_own, p_own = drv.rho.copy(), drv.p.copy()  # the driver's own pass (search + density)
    drv.rho[:] = 0
    drv.p[:] = 0
    floor.density_pass(drv)
    assert rel_err(drv.rho, rho_own) < 1e-5  # f32: summation order only
    assert rel_err(drv.p, p_own) < 1e-3  # p = k (rho - rho0) cancels digits


def test_a_continuity_models_floor_holds_its_continuity_pass():
    # continuity density: the floor's density pass is the continuity equation's pair
    # pass (the step's, in its integrate stage), checked against a brute-force sum of
    # m v_ab . grad W_ab with the Wendland C2 gradient written out here
    sc = thesis_cube(1000, spacing_factor=0.6, density="continuity", kernel="wendland-c2")
    drv = floor.prepare(sc)
    rng = np.random.default_rng(3)
    drv.v[:] = rng.normal(0.0, 1.0, drv.v.shape).astype(drv.v.dtype)
    drv.drho[:] = 0
    floor.density_pass(drv)
    x, v = drv.x.astype(np.float64), drv.v.astype(np.float64)
    r = x[:, None, :] - x[None, :, :]
    d = np.sqrt((r * r).sum(-1))
    q = d / sc.h
    g = np.where((d > 0) & (q < 1), -210.0 / (np.pi * sc.h**5) * (1 - q) ** 3, 0.0)
    vr = ((v[:, None, :] - v[None, :, :]) * r).sum(-1)
    want = sc.mass * (g * vr).sum(1)
    assert rel_err(drv.drho, want) < 1e-4
    assert floor.measure_floor(sc, steps=12, warmup=2, every=10)["density_pass"] == "continuity"


@pytest.fixture(scope="module")
def falling():
    # the Peers scene's h = 2 spacings at dt 2.5 ms: the cube gathers neighbours as it falls
    return thesis_cube(1000, spacing_factor=0.5, dt=0.0025)


def test_the_floor_is_taken_on_the_states_the_step_reaches(falling):
    steps, warmup, every = 30, 10, 10
    result = floor.measure_floor(falling, steps=steps, warmup=warmup, every=every)
    assert result["samples"] == 2 and result["method"] == floor.METHOD
    # the same driver stepped alone to steps 20 and 30: its own neighbour counts there
    own = make_driver("numba-parallel", falling)
    own.warm_up()
    counts = []
    for _ in range(2):
        own.step(every if counts else warmup + every)
        own.state()
        counts.append(int(own.nbr_count.sum()))
    assert result["pairs"] == pytest.approx(np.mean(counts))
    first = make_driver("numba-parallel", falling)
    first.state()
    assert abs(int(first.nbr_count.sum()) - counts[-1]) > 0.02 * counts[-1]  # not the initial state's
    assert result["neighbours_mean"] == pytest.approx(result["pairs"] / falling.n)


def test_the_floor_of_a_verlet_step_is_over_pairs_within_h(scene):
    # the step with a skin lists pairs within 1.4 h; the floor only those within h
    result = floor.measure_floor(scene.replace(skin=0.4 * scene.h), steps=12, warmup=2, every=10)
    own = make_driver("numba-parallel", scene)
    own.warm_up()
    own.step(12)
    own.state()
    assert result["pairs"] == int(own.nbr_count.sum())


def test_floor_numbers_are_positive_and_finite(falling):
    result = floor.measure_floor(falling, steps=12, warmup=2, every=5)
    assert result["n"] == falling.n and result["steps"] == 12 and result["threads"] >= 1
    assert result["samples"] == 2 and not result["diverged"]
    keys = (
        "density_ms",
        "forces_ms",
        "floor_ms",
        "step_ms",
        "pairs_per_s",
        "density_pairs_per_s",
        "forces_pairs_per_s",
    )
    for key in keys:
        assert math.isfinite(result[key]) and result[key] > 0, key
    assert result["floor_ms"] == pytest.approx(result["density_ms"] + result["forces_ms"])
    assert result["ratio"] == pytest.approx(result["step_ms"] / result["floor_ms"])
    lo, hi = result["ratio_range"]
    assert 0 < lo <= hi
    assert set(result["load"]) >= {"before", "during", "after"}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(steps=0), "steps must be an integer >= 1, got 0"),
        (dict(warmup=-1), "warmup must be in [0, steps), got -1"),
        (dict(steps=1.5), "steps must be an integer, got 1.5"),
        (dict(every=0), "every must be an integer >= 1, got 0"),
        (dict(steps=12, warmup=5, every=10), "steps - warmup must be >= every"),
        (dict(check_every=0), "check_every must be >= 1, got 0"),
    ],
)
def test_floor_refuses_bad_counts(falling, kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        floor.measure_floor(falling, **kwargs)


def test_a_diverging_step_gives_no_floor():
    result = floor.measure_floor(thesis_cube(500, dt=0.2), steps=60, warmup=2, every=5, check_every=5)
    assert result["diverged"] and result["divergence"] and result["diverged_at_step"] <= 60
    assert "ratio" not in result and "floor_ms" not in result


def test_bench_floor_reports_the_step_as_a_multiple_of_it(capsys):
    args = ["bench", "--driver", "numba-parallel", "--n", "500", "--steps", "12", "--warmup", "2", "--floor"]
    assert main(args + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    f = d["floor"]
    assert d["floor_ms"] == f["floor_ms"] > 0 and f["samples"] == 1 and f["every"] == 10
    assert d["floor_ratio"] == f["ratio"] == pytest.approx(f["step_ms"] / f["floor_ms"])  # its own run's step
    assert f["pairs"] > 0 and "scene" not in f
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "times its floor" in out and "pair interactions/s" in out


def test_floor_and_skin_are_numba_parallel_options(capsys):
    for flag in (["--floor"], ["--skin", "0.1"]):
        code = main(["bench", "--driver", "numba-serial", "--n", "100", "--steps", "2", "--warmup", "0", *flag])
        assert code == 2
        assert f"{flag[0]} applies to numba-parallel only" in capsys.readouterr().err


def test_the_floor_benchmark_keeps_one_alternating_run_with_its_load(tmp_path, monkeypatch):
    # asv's Floor benchmark: one measurement per (asv run, scene, N), kept as *.floor with the
    # load around it, which the report's loader reads back by (commit, scene, N)
    from analysis.load import _floor_records
    from benchmarks import common
    from benchmarks.bench_protocol import Floor

    commit = "c0ffee00" * 5
    monkeypatch.setenv("SPHBENCH_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("SPHBENCH_COMMIT", commit)
    monkeypatch.setenv("SPHBENCH_MACHINE", "m")
    settings = common.Settings(steps=14, warmup=4, n=(600,))
    monkeypatch.setattr("benchmarks.bench_protocol.SETTINGS", settings)
    bench = Floor()
    bench.setup(600, "peers")
    run = bench.run
    assert run["floor_scene"] == "peers" and run["method"] == floor.METHOD and run["samples"] == 1
    assert bench.track_step_over_floor(600, "peers") == run["ratio"] == pytest.approx(run["step_ms"] / run["floor_ms"])
    assert bench.track_floor_ms(600, "peers") == run["floor_ms"] and bench.track_step_ms(600, "peers") == run["step_ms"]
    again = Floor()
    again.setup(600, "peers")
    assert (again.run["step_ms"], again.run["load"]) == (run["step_ms"], run["load"])  # read back, not rerun
    records = _floor_records(tmp_path / "m", problems := [])
    assert not problems and records[commit[:8], "peers", 600]["load"] == run["load"]
