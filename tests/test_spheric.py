"""SPHERIC Test 2: the experiment's series, the measurements in a state and the metrics,
each checked on a series or a state with a known answer."""

import math

import numpy as np
import pytest

from sph_core.sim import spheric
from sph_core.sim.scenes import thesis_cube


# ---------------------------------------------------------------------------
# the experiment as shipped
# ---------------------------------------------------------------------------
def test_the_experiment_gauges_are_named_by_x_and_wet_in_the_order_of_the_flow():
    h = spheric.experiment_heights()
    assert list(h.columns) == ["t", *spheric.GAUGES_X]
    arrival = {x: spheric.arrival_time(h["t"], h[x]) for x in (1.488, 0.992, 0.496)}
    # the water reaches x = 1.488 first (~0.19 s), then 0.992, then the gauge behind the box
    assert 0.15 < arrival[1.488] < arrival[0.992] < arrival[0.496]
    assert h[2.638].iloc[0] == pytest.approx(0.547, abs=0.002)  # in the column at rest


def test_the_experiment_pressures_match_figures_computed_from_the_1khz_record():
    # independent figures (from the raw ~1 kHz record): P1's plateau mean over 0.6-1.0 s is
    # 3.66 kPa with the offset in; its raw peak 11.24 kPa at 0.415 s (2-ms rows may miss it)
    p = spheric.experiment_pressures()
    assert spheric.window_mean(p["t"], p["P1"], (0.6, 1.0)) == pytest.approx(3660.0, rel=0.01)
    value, when = spheric.peak(p["t"], p["P1"])
    assert 9500.0 < value <= 11240.0 and when == pytest.approx(0.41, abs=0.01)
    offsets = [spheric.remove_offset(p["t"], p[c]) for c in ("P1", "P2", "P3", "P4")]
    assert all(abs(o[p["t"] <= 0.1].mean()) < 1e-9 for o in offsets)


# ---------------------------------------------------------------------------
# metrics on synthetic series with known answers
# ---------------------------------------------------------------------------
def test_rms_error_of_a_constant_offset_is_the_offset():
    t = np.linspace(0.0, 2.0, 2001)
    y = np.sin(t)
    t_ref = np.linspace(0.0, 2.0, 101)
    assert spheric.rms_error(t, y + 0.02, t_ref, np.sin(t_ref), t_end=1.5) == pytest.approx(0.02, rel=1e-4)
    with pytest.raises(ValueError, match="no reference point"):
        spheric.rms_error(t, y, t_ref + 5.0, np.sin(t_ref), t_end=1.0)


def test_arrival_time_interpolates_the_threshold_crossing():
    t = np.linspace(0.0, 1.0, 11)  # every 0.1 s
    h = np.maximum(0.0, t - 0.2)  # linear between the samples: crosses 0.01 m at 0.21 s
    assert spheric.arrival_time(t, h, 0.01) == pytest.approx(0.21)
    assert math.isnan(spheric.arrival_time(t, np.zeros_like(t)))


def test_a_shifted_copy_has_the_shift_as_its_peak_time_error_and_ratio_one():
    t = np.arange(0.0, 2.0, 0.001)
    pulse = 8000.0 * np.exp(-(((t - 0.41) / 0.01) ** 2)) + 3000.0 * ((t > 0.45) & (t < 1.2)) - 20.0
    later = 8000.0 * np.exp(-(((t - 0.43) / 0.01) ** 2)) + 3000.0 * ((t > 0.47) & (t < 1.2))
    m = spheric.probe_metrics(t, later, t, pulse)
    assert m.peak_time_error == pytest.approx(0.02, abs=1e-9)
    assert m.peak_ratio == pytest.approx(1.0, rel=1e-9)  # the offset (-20 Pa) is removed
    assert m.plateau_ratio == pytest.approx(1.0, rel=1e-9)


def test_the_moving_average_of_a_one_sample_spike_is_spread_over_the_window():
    t = np.arange(0.0, 0.1, 0.001)
    y = np.zeros_like(t)
    y[50] = 5.0
    grid, f = spheric.moving_average(t, y, window_s=0.005)
    assert f.max() == pytest.approx(1.0)  # 5 samples of 1 ms
    assert np.count_nonzero(f) == 5
    assert spheric.moving_average(t, y, window_s=0.0)[1].max() == pytest.approx(5.0)


def test_the_experiment_judged_against_itself_meets_every_tolerance():
    h = spheric.experiment_heights()
    p = spheric.experiment_pressures()
    gauges = spheric.gauge_metrics(h["t"], {x: h[x] for x in spheric.GAUGES_X}, t_end=2.5)
    probes = {"P1": spheric.probe_metrics(p["t"], p["P1"], p["t"], p["P1"])}
    assert all(r["height_rms_m"] == 0.0 for r in gauges.values())
    assert gauges[1.488]["arrival_s"] == 0.0
    verdict = spheric.judge(gauges, probes)
    assert verdict and all(verdict.values()), verdict
    # and a series 20 % too high misses the peak tolerance but not the timing
    worse = {"P1": spheric.probe_metrics(p["t"], 1.3 * p["P1"], p["t"], p["P1"])}
    verdict = spheric.judge(gauges, worse)
    assert not verdict["peak_ratio@P1"] and verdict["peak_time_s@P1"]


# ---------------------------------------------------------------------------
# measurements in a state: a still column with a known surface and pressure
# ---------------------------------------------------------------------------
def _column(kernel="wendland-c2"):
    # a lattice column 5 x 3 x 5 m (y up) at the scene's spacing (h = 2 spacings), density
    # rho0 and p = rho0 g depth; the scene supplies h and the kernel
    scene = thesis_cube(1000, kernel=kernel, precision="f64", spacing_factor=0.5)
    dx = scene.spacing
    axis = np.arange(0.5 * dx, 5.0, dx)
    ys = np.arange(0.5 * dx, 3.0, dx)
    x = np.stack(np.meshgrid(axis, ys, axis, indexing="ij"), -1).reshape(-1, 3)
    top = ys.max() + 0.5 * dx
    rho = np.full(len(x), scene.rho0)
    mass = scene.rho0 * dx**3
    p = spheric.hydrostatic_pressure(top - x[:, 1])
    return scene, x, rho, p, mass, top


@pytest.mark.parametrize("kernel", ["wendland-c2", "muller"])
def test_a_gauge_in_a_still_column_reads_its_depth(kernel):
    scene, x, rho, _, mass, top = _column(kernel)
    dx = scene.spacing
    height = spheric.gauge_height(x, rho, mass, scene, (2.5, 2.5), floor=0.0, top=5.0, dz=dx / 4)
    assert height == pytest.approx(top, abs=0.5 * dx)
    # the water elsewhere: this gauge is dry
    assert spheric.gauge_height(x + [20.0, 0, 0], rho, mass, scene, (2.5, 2.5), top=5.0) == 0.0


def test_a_probe_in_a_still_column_reads_the_hydrostatic_pressure():
    scene, x, rho, p, mass, top = _column()
    depth = 1.5
    inside = spheric.probe_pressure([(2.5, top - depth, 2.5)], x, rho, p, mass, scene)
    assert inside[0] == pytest.approx(spheric.hydrostatic_pressure(depth), rel=0.01)
    # a probe on the side wall (x = 0) moved 1.5 h' into the fluid sees the pressure there
    wall = spheric.probe_pressure([(0.0, top - depth, 2.5)], x, rho, p, mass, scene, normal=(1, 0, 0))
    assert wall[0] == pytest.approx(spheric.hydrostatic_pressure(depth), rel=0.01)
    # outside the water the kernel sum is below 0.5: no reading
    outside = spheric.probe_pressure([(2.5, top + 1.0, 2.5)], x, rho, p, mass, scene)
    assert math.isnan(outside[0])


def test_the_frames_map_z_up_to_y_up_and_back():
    assert spheric.to_scene((1.0, 2.0, 3.0)) == (1.0, 3.0, 2.0)
    assert spheric.from_scene(spheric.to_scene((0.8245, 0.471, 0.021))) == (0.8245, 0.471, 0.021)
