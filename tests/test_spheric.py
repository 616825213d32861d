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


# ---------------------------------------------------------------------------
# the scene, the probes during a run, the judged record
# ---------------------------------------------------------------------------
def test_the_scene_puts_the_column_and_the_box_where_the_test_has_them():
    from sph_core.sim.scenes import spheric_test2
    from sph_core.sim.walls import of_scene

    dx = 0.04
    scene = spheric_test2(dx=dx)
    x, _ = scene.initial_state()
    assert scene.n == len(x) == 31 * 14 * 25
    # the column against the far wall x = 3.22, y up to its depth, across the whole tank
    # (the lattice's spacing per axis fills it exactly: tests/test_spheric_judge.py)
    sx, sy, sz = scene.lattice_spacings()
    assert x[:, 0].max() == pytest.approx(3.22 - sx / 2) and x[:, 0].min() == pytest.approx(1.992 + sx / 2)
    assert x[:, 1].max() + sy / 2 == pytest.approx(scene.extra["depth"]) == pytest.approx(0.55)
    assert x[:, 2].min() == pytest.approx(sz / 2) and x[:, 2].max() == pytest.approx(1.0 - sz / 2)
    # the box on the floor in the y-up frame: x along the tank, y up, z across
    (lo, hi) = scene.obstacles[0]
    assert lo == pytest.approx((0.6635, 0.0, 0.2955)) and hi == pytest.approx((0.8245, 0.161, 0.6985))
    walls = of_scene(scene)
    in_box = np.all((walls > np.array(lo)) & (walls < np.array(hi)), axis=1)
    assert in_box.sum() == 4 * 4 * 10  # its lattice sites, filled solid
    assert scene.h == pytest.approx(2 * dx) and scene.k == pytest.approx(100 * 2 * 9.81 * 0.55)
    assert (scene.boundary, scene.density, scene.dt_mode) == ("dbc", "continuity", "adaptive")


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(n=1000), "follows from --dx"),
        (dict(dx=0.5), r"dx must be a number of metres in \[0.002, 0.1\]"),
        (dict(dx=float("nan")), "dx must be"),
        (dict(boundary="mirror"), "need a boundary made of particles"),
        (dict(density="summation"), "needs density='continuity'"),
        (dict(spacing=0.1), "unknown spheric-test2 parameter"),
    ],
)
def test_the_scene_refuses_what_it_cannot_run(kw, match):
    from sph_core.sim.scenes import make_scene

    n = kw.pop("n", None)
    with pytest.raises(ValueError, match=match):
        make_scene("spheric-test2", n, **kw)


def _still_state(scene):
    """The column at rest: the scene's lattice at its hydrostatic density and the EOS
    pressure, and the wall particles at theirs."""
    from sph_core.sim import physics, reference
    from sph_core.sim.drivers.base import State
    from sph_core.sim.walls import of_scene

    x, v = scene.initial_state()
    w = of_scene(scene)
    rho = physics.initial_density(scene, x)
    rho_w = physics.wall_density(scene, x, w)
    fluid = State(x, v, rho, reference.pressure(rho, scene))
    walls = State(w, np.zeros_like(w), rho_w, reference.pressure(rho_w, scene))
    return fluid, walls


def test_the_probes_of_the_column_at_rest_read_its_depth_and_no_impact():
    from sph_core.sim.scenes import spheric_test2

    scene = spheric_test2(dx=0.04)
    fluid, walls = _still_state(scene)
    probes = spheric.Probes(scene, every_s=0.001)
    assert probes.due(0.0)
    probes.sample(0.0, fluid, walls)
    assert not probes.due(0.0005) and probes.due(0.001)
    s = probes.series()
    assert list(s) == [*probes.columns(), "snapshots"] and len(s["t"]) == 1 and s["snapshots"] == {}
    # the reservoir gauge reads the column's depth; the others are dry
    assert s["height@2.638"][0] == pytest.approx(scene.extra["depth"], abs=0.5 * scene.spacing)
    assert s["height@0.496"][0] == s["height@0.992"][0] == s["height@1.488"][0] == 0.0
    # no water at the box: the fluid-only probes read nothing; on the face the walls alone
    # (at rho0, no pressure) fill about half the support, so each reads 0 or nothing
    assert all(math.isnan(s[f"fluid@{k}"][0]) for k in spheric.PROBES)
    assert all(math.isnan(s[f"face@{k}"][0]) or abs(s[f"face@{k}"][0]) < 1e-6 for k in spheric.PROBES)


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_a_sample_is_the_kernel_sums_of_its_definition_at_every_gauge_and_probe(precision):
    """Probes.sample (compiled, one pass over the particles) against the reference
    measurements (gauge_height's and probe_pressure's tree-based kernel_sums) on a state
    whose water reaches every gauge and probe: scattered particles with random densities
    and pressures, walls included."""
    from sph_core.sim.drivers.base import State
    from sph_core.sim.scenes import spheric_test2
    from sph_core.sim.walls import of_scene

    scene = spheric_test2(dx=0.04)
    rng = np.random.default_rng(3)
    dt = np.float32 if precision == "f32" else np.float64
    n = 40_000
    x = (rng.random((n, 3)) * [3.22, 0.4, 1.0]).astype(dt)  # the scene's frame: y up
    rho = (scene.rho0 * (0.98 + 0.04 * rng.random(n))).astype(dt)
    p = (3000.0 * rng.random(n)).astype(dt)
    w = of_scene(scene)
    rho_w = (scene.rho0 * (1.0 + 0.02 * rng.random(len(w)))).astype(dt)
    p_w = (2000.0 * rng.random(len(w))).astype(dt)
    fluid, walls = State(x, np.zeros_like(x), rho, p), State(w.astype(dt), np.zeros_like(w, dt), rho_w, p_w)
    probes = spheric.Probes(scene)
    probes.sample(0.0, fluid, walls)
    row = dict(zip(probes.columns(), probes.rows[0]))
    m = scene.mass
    for g, gx in enumerate(spheric.GAUGES_X):
        s, _ = spheric.kernel_sums(probes.lines[g], x, rho, m, scene)
        want = spheric.surface_height(probes.zs, s)
        assert want > 0.1 and row[spheric.column("height", gx)] == pytest.approx(want, rel=1e-9)
    both = (np.concatenate([x, walls.x]), np.concatenate([rho, rho_w]), np.concatenate([p, p_w]))
    face = spheric.shepard(*spheric.kernel_sums(probes.face, *both[:2], m, scene, p=both[2]))
    inside = spheric.probe_pressure(probes.face, x, rho, p, m, scene, normal=(1.0, 0.0, 0.0))
    for k, name in enumerate(spheric.PROBES):
        assert np.isfinite(inside[k]) and np.isfinite(face[k])
        assert row[spheric.column("fluid", name)] == pytest.approx(inside[k], rel=1e-9)
        assert row[spheric.column("face", name)] == pytest.approx(face[k], rel=1e-9)


def test_evaluate_judges_the_experiment_against_itself_as_met_and_a_late_copy_as_late():
    h = spheric.experiment_heights()
    p = spheric.experiment_pressures()
    t = np.arange(0.0, 2.0, 0.001)
    series = {"t": t}
    for x in spheric.GAUGES_X:
        series[spheric.column("height", x)] = np.interp(t, h["t"], h[x])
    for k in spheric.PROBES:
        series[spheric.column("fluid", k)] = np.interp(t, p["t"], p[k])
    ev = spheric.evaluate(series, t_end=2.0)
    assert ev["met_count"] == ev["tolerance_count"] == len(spheric.judged_keys())
    assert ev["worst_ratio"] == pytest.approx(0.0, abs=0.05)
    # 40 ms late everywhere: the arrivals and P1's peak time miss (ratio 40 / 30 and 40 / 20)
    late = {k: (np.interp(t - 0.04, t, y) if k != "t" else y) for k, y in series.items()}
    ev = spheric.evaluate(late, t_end=2.0)
    assert not ev["met"]["arrival_s@1.488"] and not ev["met"]["peak_time_s@P1"]
    assert ev["tolerance_ratios"]["peak_time_s@P1"] == pytest.approx(2.0, abs=0.1)
    assert ev["worst_ratio"] == max(ev["tolerance_ratios"].values())
    # a run too short for P1's peak: those tolerances are not met, and the whole not judged
    short = {k: y[t < 0.3] for k, y in series.items()}
    ev = spheric.evaluate(short, t_end=0.3)
    assert ev["worst_ratio"] is None and not ev["met"]["plateau_ratio@P1"]


@pytest.mark.slow
def test_a_probed_sweep_case_is_judged_and_saves_its_series(tmp_path):
    from sph_core.study.sweep import compute_case

    case = {"sweep": "test", "scene": "spheric-test2", "driver": "numba-parallel", "t_end": 0.03}
    rec = compute_case({**case, "params": {"dx": 0.08}})
    assert rec["status"] == "ok", rec
    m = rec["metrics"]
    assert rec["driver_info"]["n_wall"] > rec["driver_info"]["n_fluid"] > 0
    assert m["tolerance_count"] == len(spheric.judged_keys()) and rec["error"] is None  # too short for P1's plateau
    assert len(m["series"]["t"]) == len(m["series"]["height@2.638"]) > 2
    assert m["series"]["height@2.638"][0] == pytest.approx(0.56, abs=0.04)
    # the report's table and figure read it as a study case
    import json

    from analysis import accuracy

    rec["case"]["sweep"] = "accuracy"
    (tmp_path / "accuracy-case.json").write_text(json.dumps(rec))
    # beside it the same run as a labelled ladder rung (the other row's label is then NaN)
    rung = {**rec, "id": "x" + rec["id"], "case": {**rec["case"], "sweep": "ladder", "label": "a rung"}}
    (tmp_path / "ladder-case.json").write_text(json.dumps(rung))
    df, _ = accuracy.load_sweeps(tmp_path)
    tab = accuracy.spheric_table(df)
    assert len(tab) == 2 and set(tab["met"]) == {f"{m['met_count']} of {m['tolerance_count']}"}
    assert "a rung" in set(tab["case"]) and any(c.startswith("numba-parallel") for c in tab["case"])
    assert (
        tab.loc[0, "fluid + wall particles"] == f"{rec['driver_info']['n_fluid']:,} + {rec['driver_info']['n_wall']:,}"
    )
    assert [p.name for p in accuracy.plot_spheric_series(df, tmp_path)] == ["fig_spheric_series.png"]
    assert accuracy.plot_spheric_snapshots(df, tmp_path) == []  # 0.03 s: no snapshot time reached


@pytest.mark.slow
def test_run_saves_the_probes_and_the_walls_and_says_how_the_run_compares(tmp_path, capsys):
    from sph_core.cli import main

    out = tmp_path / "t2.npz"
    args = ["run", "--driver", "numba-serial", "--scene", "spheric-test2", "--dx", "0.08", "--t-end", "0.01"]
    assert main([*args, "--probe-every", "0.002", "--out", str(out), "--vtk", str(tmp_path / "vtk")]) == 0
    said = capsys.readouterr().out
    assert "wall particles" in said and "spheric-test2 against the experiment:" in said
    assert "not reached by t = 0.01" in said
    with np.load(out) as f:
        columns = list(f["probe_columns"])
        assert columns[0] == "t" and "fluid@P1" in columns and "face@P4" in columns
        rows = f["probes"]
        assert rows.shape[1] == len(columns) and len(rows) >= 5  # t = 0, then every 2 ms
        assert np.all(np.diff(rows[:, 0]) > 0)
        assert f["wall_x"].shape[1] == 3 and f["wall_rho"].shape == f["wall_p"].shape == (len(f["wall_x"]),)
    # the ParaView frame holds fluid and wall particles, told apart by kind
    from sph_core import vtkio

    frames = sorted((tmp_path / "vtk").glob("*.vtu"))
    assert frames and vtkio.KIND_WALL in set(vtkio.read_vtu(str(frames[-1]))["kind"].tolist())


@pytest.mark.slow
def test_the_asv_benchmark_times_every_particle_and_converts_to_wall_per_simulated_second():
    from benchmarks.common import SPHERIC_STEPS, SPHERIC_WARMUP, Settings, spheric_run

    run = spheric_run("numba-parallel", 0.08, Settings(drivers=("numba-parallel",)))
    assert not run["diverged"] and len(run["samples_ms"]) == SPHERIC_STEPS - SPHERIC_WARMUP
    info = run["driver_info"]
    assert info["n_wall"] > 0 and info["n_fluid"] == run["n"]
    mean_s = float(np.mean(run["samples_ms"])) / 1e3  # a Verlet list's rebuilds included
    assert run["wall_s_per_sim_s"] == pytest.approx(mean_s / run["sim_dt_mean_s"])
    assert run["fluid_particle_steps_per_s"] == pytest.approx(info["n_fluid"] / mean_s)
    assert info["skin"] > 0 and info["list_rebuilds"] >= 1  # Test 2's own Verlet list
    assert info["hash"] == "linear"  # and its own keys, not the cube's SPHBENCH_HASH
    assert 0 < run["sim_dt_mean_s"] <= 1e-3  # the adaptive step under the scene's 1 ms


def test_a_side_view_holds_the_mean_pressure_of_each_cell_and_the_report_draws_it(tmp_path):
    import pandas as pd

    from analysis import accuracy
    from sph_core.sim.scenes import spheric_test2

    scene = spheric_test2(dx=0.04)
    fluid, walls = _still_state(scene)
    probes = spheric.Probes(scene)
    for t in (0.0, 0.4, 0.45, 0.6):
        probes.sample(t, fluid, walls)
    views = probes.series()["snapshots"]
    assert sorted(views) == [0.4, 0.6] and views[0.4]["t"] == 0.4
    v = views[0.4]
    p = np.array([[np.nan if c is None else c for c in row] for row in v["p"]])
    assert p.shape == (len(v["x_edges"]) - 1, len(v["y_edges"]) - 1)
    # the bottom cell at the far wall: its particles' mean EOS pressure, the column's
    # hydrostatic pressure at that depth (Tait's EOS of the hydrostatic density)
    bottom = fluid.p[(fluid.x[:, 0] >= v["x_edges"][-2]) & (fluid.x[:, 1] < v["y_edges"][1])]
    assert p[-1, 0] == pytest.approx(bottom.mean(), abs=0.1)
    assert p[-1, 0] == pytest.approx(spheric.hydrostatic_pressure(scene.extra["depth"] - 0.02), rel=0.02)
    assert np.isnan(p[0, 0]) and np.isnan(p[-1, -1])  # no water at the gate end, nor above
    # the report draws the views of the case with the lowest worst ratio
    metrics = {"series": {"t": [0.0, 0.005]}, "snapshots": [views[0.4], views[0.6]], "worst_ratio": 2.0}
    df = pd.DataFrame(
        [dict(scene="spheric-test2", status="ok", sweep="ladder", metrics=metrics, label="x", p_dx=0.04, machine="m")]
    )
    assert [f.name for f in accuracy.plot_spheric_snapshots(df, tmp_path)] == ["fig_spheric_snapshots.png"]
