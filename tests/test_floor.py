"""The floor (sph_core.bench.floor): numba-parallel's density and force passes over a fixed
neighbour list, the same formulas as the driver's step; ``sphbench bench --floor``."""

import json
import math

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


def test_floor_pair_count_is_the_drivers_neighbour_count(scene):
    own = make_driver("numba-parallel", scene)
    own.state()
    expected = sum(len(js) for js in own.neighbour_lists())
    result = floor.measure_floor(scene, steps=3, warmup=1)
    assert result["pairs"] == expected == int(own.nbr_count.sum())
    assert result["neighbours_mean"] == pytest.approx(own.neighbours_mean())


def test_floor_numbers_are_positive_and_finite(scene):
    result = floor.measure_floor(scene, steps=3, warmup=1)
    assert result["n"] == scene.n and result["steps"] == 3 and result["threads"] >= 1
    for key in ("density_ms", "forces_ms", "step_ms", "pairs_per_s", "density_pairs_per_s", "forces_pairs_per_s"):
        assert math.isfinite(result[key]) and result[key] > 0, key
    assert result["step_ms"] >= max(result["density_ms"], result["forces_ms"])
    with pytest.raises(ValueError, match="steps must be >= 1"):
        floor.measure_floor(scene, steps=0)


def test_bench_floor_reports_the_step_as_a_multiple_of_it(capsys):
    args = ["bench", "--driver", "numba-parallel", "--n", "500", "--steps", "12", "--warmup", "2", "--floor"]
    assert main(args + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["floor_ms"] == d["floor"]["step_ms"] > 0
    assert d["floor_ratio"] == pytest.approx(d["mean_ms"] / d["floor_ms"])  # the mean: rebuilds included
    assert d["floor"]["pairs"] > 0
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "times its floor" in out and "pair interactions/s" in out


def test_floor_and_skin_are_numba_parallel_options(capsys):
    for flag in (["--floor"], ["--skin", "0.1"]):
        code = main(["bench", "--driver", "numba-serial", "--n", "100", "--steps", "2", "--warmup", "0", *flag])
        assert code == 2
        assert f"{flag[0]} applies to numba-parallel only" in capsys.readouterr().err
