"""Validation scenes, their metrics, and the failure detectors."""

import json
import math

import numpy as np
import pytest

from sph_core.cli import main
from sph_core.sim.diagnostics import Monitor, clustering, divergence
from sph_core.sim.drivers import State, make_driver
from sph_core.sim.scene import Scene
from sph_core.sim.scenes import dam_break, hydrostatic, thesis_cube
from sph_core.study import validation
from sph_core.study.ladder import HYDRO_FOOT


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


@pytest.mark.slow
def test_run_saves_a_time_series_the_front_can_be_computed_from(tmp_path):
    out = tmp_path / "db.npz"
    assert (
        main(
            [
                "run",
                "--driver",
                "numba-parallel",
                "--scene",
                "dam-break",
                "--resolution",
                "6",
                "--t-end",
                "0.03",
                "--save-every",
                "50",
                "--out",
                str(out),
            ]
        )
        == 0
    )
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
    sc = hydrostatic(1000, precision="f64", jitter=0.0)
    x, v = sc.initial_state()
    assert (sc.kernel, sc.density, sc.boundary) == ("wendland-c2", "continuity", "mirror-hydrostatic")
    assert sc.spacing_factor == pytest.approx(1 / 3) and sc.gravity_ramp_s == 0
    assert np.isclose(x[:, 0].min() - sc.box_min[0], 0.5 * sc.spacing, rtol=0.1)
    assert np.isclose(sc.box_max[0] - x[:, 0].max(), 0.5 * sc.spacing, rtol=0.1)
    # the exact hydrostatic pressure (surface half a spacing above the top layer)
    # scores 0; a gradient 10 % too steep scores 0.1 in gradient_error
    surface = x[:, 1].max() + 0.5 * sc.spacing
    p_exact = sc.rho0 * 9.81 * (surface - x[:, 1])
    rho = np.full(sc.n, sc.rho0)
    e = validation.hydrostatic_errors(State(x, v, rho, p_exact), sc)
    assert e["pressure_rms"] < 1e-12 and abs(e["gradient_error"]) < 1e-12
    assert e["rho_dev_max"] == 0 and e["height_m"] == pytest.approx(sc.extra["depth"])
    e2 = validation.hydrostatic_errors([State(x, v, rho, 1.1 * p_exact)] * 3, sc)
    assert e2["gradient_error"] == pytest.approx(0.1)
    assert 0.03 < e2["pressure_rms"] < 0.1 and e2["pressure_bias"] > 0
    # layer averaging: zero-mean noise on each particle's pressure cancels in a layer
    noise = np.random.default_rng(0).normal(scale=0.2 * sc.rho0 * 9.81 * 5, size=sc.n)
    layer_mean_zero = noise - np.array([noise[np.isclose(x[:, 1], y)].mean() for y in x[:, 1]])
    e3 = validation.hydrostatic_errors(State(x, v, rho, p_exact + layer_mean_zero), sc)
    assert e3["pressure_rms"] < 1e-9
    # settled water is compressed: its layers lie a little closer than a spacing, and
    # the surface is still the top particle plus half a spacing for both metrics (a
    # mean over the particles within one spacing of the top took in the second layer)
    xc = x.copy()
    xc[:, 1] = 0.5 * sc.spacing + 0.998 * (x[:, 1] - 0.5 * sc.spacing)
    pc = sc.rho0 * 9.81 * (xc[:, 1].max() + 0.5 * sc.spacing - xc[:, 1])
    st = State(xc, v, rho, pc)
    assert validation.hydrostatic_errors(st, sc)["pressure_rms"] < 1e-12
    assert validation.particle_pressure_error(st, sc) < 1e-12


def test_lattice_gradient_sum_predicts_the_hydrostatic_gradient_error():
    # S -> 1 as the kernel covers more of the lattice; the thesis's 0.95 h sees ~4 %
    from sph_core.sim import physics

    s = {sf: physics.lattice_gradient_sum(1.0, sf) for sf in (0.95, 0.5, 1 / 3)}
    assert 0.04 < s[0.95] < 0.05 and 0.94 < s[0.5] < 0.95 and 0.98 < s[1 / 3] < 1.0


def _sweep_case(scene, t_end, **params):
    """One numba-parallel sweep case of ``scene`` (its record, written nowhere), finished."""
    from sph_core.study.sweep import compute_case

    rec = compute_case({"sweep": "test", "scene": scene, "driver": "numba-parallel", "t_end": t_end, "params": params})
    assert rec["status"] == "ok", rec.get("reason") or rec.get("error_message")
    return rec


@pytest.mark.slow
def test_hydrostatic_pressure_within_the_tolerance_set_by_the_convergence_run():
    # The ladder's foot (summation density, Müller kernel, h/dx = 2, mirror walls): its
    # profile error is set by the kernel on the lattice, not by N (the lattice predicts a
    # gradient error 1/S - 1 = 0.056); the accuracy sweep's convergence runs spread
    # around it, and the tolerance here is that spread plus half again: pressure RMS
    # < 0.15, gradient error in [-0.1, 0.2].
    from sph_core.study.ladder import HYDRO_FOOT

    m = _sweep_case("hydrostatic", 3.0, n=1000, **HYDRO_FOOT)["metrics"]
    assert m["pressure_rms"] < 0.15 and -0.1 < m["gradient_error"] < 0.2, m
    assert m["height_m"] == pytest.approx(5.0, rel=0.05)  # the mirror walls hold the level
    assert m["rho_dev_mean"] < 0.01  # hydrostatic compression g H / 2k = 0.25 %


@pytest.mark.slow
def test_the_default_still_tank_meets_both_tolerances_at_t_2():
    # `sphbench run --scene hydrostatic --t-end 2` with no model options: the default
    # model meets the per-particle (worst over the last third, the last state among
    # them) and the profile tolerance of the report's cheapest-model table
    from analysis.accuracy import TOLERANCES

    rec = _sweep_case("hydrostatic", 2.0, n=1000)
    m = rec["metrics"]
    for scene, key, tol, _what in TOLERANCES:
        if scene == "hydrostatic":
            assert m[key] <= tol, (key, m[key])
    assert m["particle_error_final"] <= m["particle_error"]
    assert rec["t_sim"] == pytest.approx(2.0) and rec["steps"] == 400


@pytest.mark.slow
def test_dam_break_front_within_the_tolerance_set_by_the_convergence_run():
    # Convergence run (make sweep): the default dam break's front RMS against Martin &
    # Moyce is 0.140 / 0.189 / 0.215 / 0.236 at resolution 8 / 12 / 16 / 24, and the
    # curves approach one another (RMS to the resolution-24 front 0.103 / 0.051 /
    # 0.023); the limit runs ahead of the experiment (free-slip bed, no gate).
    # Resolution 8 must stay within 0.1 of its measured 0.140 and ahead of the column.
    rec = _sweep_case("dam-break", 0.17, resolution=8)
    assert 0.04 < rec["error"] < 0.24
    T, Z = np.array(rec["metrics"]["front"]).T
    assert np.all(np.diff(Z) > -0.05)  # the front only advances (up to a particle's jitter)
    assert np.interp(3.0, T, Z) > 3.0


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


# --- the failure modes of the thesis (4.1), each against its detector ------------------
# the tank in the model the failures were found in (summation density, Müller kernel,
# h = 2 spacings, mirror walls, gravity ramp, fixed dt): the foot of the ladder
FOOT = HYDRO_FOOT


def _first_alarm(scene, steps=500, every=25, **monitor):
    d = make_driver("numba-parallel", scene)
    m = Monitor(scene, **monitor)
    while d.steps_done < steps:
        d.step(every)
        reason = m.check(d.state(), d.time)
        if reason:
            return d.steps_done, reason
    return None


@pytest.mark.slow
def test_poly6_gradient_pressure_clusters_and_the_default_does_not():
    # The still tank at h = 2 spacings (mirror walls, clamped EOS).  Measured: with the
    # Poly6 gradient the share of particles within 0.25 spacing of a neighbour goes
    # 0 -> 2 % (step 200) -> 21 % (300) -> 54 % (500); with the Spiky gradient it stays 0.
    quiet = _first_alarm(hydrostatic(1000, **{**FOOT, "eos": "clamped"}), still=True)
    assert quiet is None, quiet
    fired = _first_alarm(hydrostatic(1000, **{**FOOT, "eos": "clamped", "pressure_form": "poly6-gradient"}), still=True)
    assert fired is not None and "clustering" in fired[1], fired


def _free_droplet(**kw):
    """A cube of fluid at h = 2 spacings floating in zero gravity, 2.5 h from every wall."""
    sc = thesis_cube(1000, spacing_factor=0.5, gravity=(0.0, 0.0, 0.0), box_factor=3.0, k=100.0, **kw)
    w = sc.block_counts[0] * sc.spacing
    return sc.replace(block_min=(w + 0.5 * sc.spacing, 0.5 * w + 0.5 * sc.spacing, w + 0.5 * sc.spacing))


@pytest.mark.slow
def test_muller_eq10_does_not_conserve_momentum_and_is_detected():
    # Müller's first pressure force (his Eq. 10) is not pairwise antisymmetric where
    # pressures differ (the droplet's surface): measured, the droplet self-propels,
    # |P| / (N m c) = 0.02 after 500 steps against 1e-18 (f64) and 8e-10 (f32) for the
    # symmetric form.  (The clustering the thesis saw with it does not occur here.)
    assert _first_alarm(_free_droplet()) is None
    fired = _first_alarm(_free_droplet(pressure_form="muller-eq10"))
    assert fired is not None and "momentum" in fired[1], fired


def test_spacing_equal_to_h_with_the_volume_mass_is_flagged_at_the_first_check():
    # The thesis's "explosive start" configuration: spacing = h leaves no neighbour
    # inside the support, so with the textbook mass rho0 dx^3 the density is the self
    # term alone, 1.57 rho0, throughout.  Here it does not go on to explode (the Spiky
    # gradient vanishes at r -> h, so the pressure switches on gently: measured max
    # speed 6 m/s, the block piles up at 1.57 rho0); the density band flags the state
    # before anything is timed.  The calibrated default (0.95 h) stays quiet.
    sc = thesis_cube(1000, spacing_factor=1.0, mass=1000.0 * 1.0**3)
    fired = _first_alarm(sc, steps=25)
    assert fired == (25, fired[1]) and "mean rho/rho0 = 1.57" in fired[1], fired
    assert _first_alarm(thesis_cube(1000), steps=100) is None


@pytest.mark.slow
def test_a_tank_too_soft_for_the_fixed_step_keeps_moving_and_is_detected():
    # k = 300 (c = 17 m/s) at dt = 0.005 s: the tank compresses by g H / k = 16 % and
    # keeps swinging; measured, its kinetic energy grows 13x after settling, to 2 % of the
    # column's potential energy, by step 325.  The default k = 1e4 stays quiet (0.01 %).
    fired = _first_alarm(hydrostatic(1000, **FOOT, k=300.0), steps=600, still=True)
    assert fired is not None and "kinetic energy grew" in fired[1], fired
    assert _first_alarm(hydrostatic(1000, **FOOT), steps=600, still=True) is None
