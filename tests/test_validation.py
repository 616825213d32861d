"""Validation scenes, their metrics, and the failure detectors."""
import json
import math

import numpy as np
import pytest

from sph_core import validation
from sph_core.cli import main
from sph_core.diagnostics import Monitor, clustering, divergence
from sph_core.drivers import State, make_driver
from sph_core.scene import Scene
from sph_core.scenes import dam_break, hydrostatic, thesis_cube


def test_martin_moyce_data_is_shipped_with_its_citation():
    ref = validation.martin_moyce()
    assert len(ref) == 15 and ref["T"].is_monotonic_increasing and ref["Z"].iloc[0] == 1.11


def test_front_rms_is_zero_on_the_experiment_and_the_shift_on_a_shifted_curve():
    ref = validation.martin_moyce()
    T = np.concatenate([[0.0], ref["T"]])
    Z = np.concatenate([[1.0], ref["Z"]])
    assert validation.front_rms(T, Z) == pytest.approx(0.0, abs=1e-12)
    assert validation.front_rms(T, Z + 0.25) == pytest.approx(0.25)
    with pytest.raises(ValueError, match="must reach T"):
        validation.front_rms(T[:5], Z[:5])


def test_dam_break_scene_geometry_and_json():
    sc = dam_break(resolution=10)
    d = json.loads(sc.to_json())
    assert d["a"] == pytest.approx(0.05715) and d["wall_x"] == 0.0 and d["resolution"] == 10
    assert Scene.from_json(sc.to_json()) == sc
    x, _ = sc.initial_state()
    a = d["a"]
    # a column a wide and 2a high against the wall at x = 0, bed at y = 0
    assert x[:, 0].max() + 0.5 * sc.spacing == pytest.approx(a, rel=0.02)
    assert x[:, 1].max() + 0.5 * sc.spacing == pytest.approx(2 * a, rel=0.02)
    assert validation.surge_front(x, sc) == pytest.approx(1.0, abs=1 / 10)
    with pytest.raises(ValueError, match="resolution"):
        dam_break(n=100)


def test_run_saves_a_time_series_the_front_can_be_computed_from(tmp_path):
    out = tmp_path / "db.npz"
    assert main(["run", "--driver", "numba-parallel", "--scene", "dam-break", "--resolution", "6",
                 "--t-end", "0.03", "--save-every", "50", "--out", str(out)]) == 0
    with np.load(out) as f:
        t, x, rho = f["t"], f["x"], f["rho"]
        scene = json.loads(str(f["scene"]))
    assert t[0] == 0 and t[-1] >= 0.03 and np.all(np.diff(t) > 0)
    assert x.shape == (len(t), scene["n"], 3) and rho.shape == (len(t), scene["n"])
    front = (x[:, :, 0].max(axis=1) - scene["wall_x"]) / scene["a"]
    assert front[0] < 1.0 and front[-1] > front[0]  # the column has started to collapse
    T = t * math.sqrt(2 * 9.81 / scene["a"])
    assert T[-1] > 0.5


def test_hydrostatic_scene_fills_the_tank_and_the_metric_sees_a_wrong_pressure():
    sc = hydrostatic(1000, precision="f64")
    x, _ = sc.initial_state()
    assert sc.gravity_ramp_s == 0.5
    assert np.isclose(x[:, 0].min() - sc.box_min[0], 0.5 * sc.spacing, rtol=0.1)
    assert np.isclose(sc.box_max[0] - x[:, 0].max(), 0.5 * sc.spacing, rtol=0.1)
    # the exact hydrostatic pressure scores 0; a pressure 10 % too high scores ~0.1 * depth/H
    surface = x[:, 1][x[:, 1] > x[:, 1].max() - sc.spacing].mean()
    p_exact = sc.rho0 * 9.81 * (surface - x[:, 1])
    e = validation.hydrostatic_errors(x, p_exact, np.full(sc.n, sc.rho0), sc)
    assert e["pressure_rms"] < 1e-12 and e["rho_dev_max"] == 0
    e2 = validation.hydrostatic_errors(x, 1.1 * p_exact, np.full(sc.n, sc.rho0), sc)
    assert 0.02 < e2["pressure_rms"] < 0.1


def test_too_large_dt_is_detected_and_the_default_is_quiet():
    # measured: dt = 0.02 s (4x the thesis's) reaches 861 m/s within 25 steps
    for dt, should_fail in ((0.02, True), (0.005, False)):
        sc = thesis_cube(1000, dt=dt)
        d = make_driver("numba-parallel", sc)
        monitor, reason = Monitor(sc), None
        while d.steps_done < 200 and reason is None:
            d.step(25)
            reason = monitor.check(d.state(), d.time)
        assert (reason is not None) == should_fail, reason


def test_clustering_detector_fires_on_collapsed_pairs_only():
    sc = thesis_cube(1000)
    x, v = sc.initial_state()
    z = np.zeros(sc.n)
    assert clustering(State(x, v, z + sc.rho0, z), sc) is None
    x2 = x.copy()
    x2[1::2] = x2[0::2] + 0.01 * sc.spacing  # half the particles paired up
    assert "clustering" in clustering(State(x2, v, z + sc.rho0, z), sc)


def test_kinetic_energy_growth_in_still_water_is_detected():
    sc = thesis_cube(100)
    x, v = sc.initial_state()
    z = np.full(sc.n, sc.rho0)
    m = Monitor(sc, still=True, settle_s=0.0)
    assert m.check(State(x, v + 1e-3, z, z * 0), 0.1) is None
    assert "kinetic energy grew" in m.check(State(x, v + 1.0, z, z * 0), 0.2)


def test_divergence_reports_nan_escape_and_gas():
    sc = thesis_cube(100)
    x, v = sc.initial_state()
    rho = np.full(sc.n, sc.rho0)
    x_nan = x.copy()
    x_nan[3, 1] = np.nan
    assert "non-finite x" in divergence(State(x_nan, v, rho, rho * 0), sc)
    x_out = x.copy()
    x_out[0, 0] = sc.box_max[0] + 1.0
    assert "left the box" in divergence(State(x_out, v, rho, rho * 0), sc)
    assert "max rho/rho0" in divergence(State(x, v, rho * 4, rho * 0), sc)
    assert divergence(State(x, v, rho, rho * 0), sc) is None


