"""SPHERIC Test 2's judge: the experiment's water at every dx, the gauge's floor and the
threshold it sets, P1's impulse, ensembles of runs, and the ideal dam break beside them.
Each checked against an independent reference: the experiment's own numbers, a
brute-force kernel sum, closed-form integrals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sph_core.sim import physics, spheric, walls
from sph_core.sim.scenes import make_scene

# the experiment's column: 1.228 x 1.0 x 0.55 m of water (Kleefsman et al. 2005)
COLUMN_M3 = 1.228 * 1.0 * 0.55
DXS = (0.04, 0.03, 0.02, 0.55 / 30)


@pytest.mark.parametrize("dx", DXS)
def test_the_column_is_the_experiments_water_at_every_dx(dx):
    scene = make_scene("spheric-test2", dx=dx)
    x, _ = scene.initial_state()
    d = scene.lattice_spacings()
    assert np.all(np.abs(d - dx) <= 0.02 * dx)  # the lattice stays at the asked resolution
    # the depth, the front face and the far wall from the particles themselves
    depth = x[:, 1].max() + d[1] / 2
    assert depth == pytest.approx(0.55, rel=0.01)
    assert x[:, 0].min() - d[0] / 2 == pytest.approx(1.992, abs=dx / 2)
    assert x[:, 0].max() + d[0] / 2 == pytest.approx(3.22, abs=1e-9)
    assert x[:, 2].min() - d[2] / 2 == pytest.approx(0.0, abs=1e-9)
    assert x[:, 2].max() + d[2] / 2 == pytest.approx(1.0, abs=1e-9)
    # the volume the particles fill (their lattice cells) and the one they carry (m / rho
    # at the hydrostatic start), and the mass: the experiment's 0.6754 m^3 and 675.4 kg
    cells = np.prod(x.max(axis=0) - x.min(axis=0) + d)
    assert cells == pytest.approx(COLUMN_M3, rel=0.005)
    carried = float(np.sum(scene.mass / physics.initial_density(scene, x)))
    assert carried == pytest.approx(COLUMN_M3, rel=0.005)
    assert scene.n * scene.mass == pytest.approx(1000.0 * COLUMN_M3, rel=0.005)


@pytest.mark.parametrize("dx", (0.04, 0.03))
def test_the_box_is_where_the_experiment_has_it_as_the_fluid_sees_it(dx):
    # the fluid meets a face half a wall spacing beyond the outermost wall particles, as
    # it meets the container's walls half a spacing beyond the first wall layer
    scene = make_scene("spheric-test2", dx=dx)
    (lo, hi) = scene.obstacles[0]
    box = walls.obstacle_particles(scene, scene.spacing)
    for axis in range(3):
        coords = np.unique(np.round(box[:, axis], 9))
        half = 0.5 * np.diff(coords).mean() if len(coords) > 1 else 0.5 * (hi[axis] - lo[axis])
        assert coords.min() - half == pytest.approx(lo[axis], abs=1e-9)
        assert coords.max() + half == pytest.approx(hi[axis], abs=1e-9)
        # round(L / dx) sites: the spacing within dx / (2 L) of dx, i.e. 1 / (2 sites)
        assert half == pytest.approx(scene.spacing / 2, rel=0.5 / len(coords))
    # the box face toward the water (x = 0.8245 m) in particular
    assert box[:, 0].max() + half_spacing_x(box) == pytest.approx(spheric.BOX[1][0], abs=1e-9)
    # the container: its first wall layer half a spacing beyond each plane
    tank = walls.container_particles(scene, scene.spacing)
    assert tank[:, 1].max() < scene.box_max[1] + 1e-9  # open top
    floor = tank[tank[:, 1] < 0, 1]
    assert floor.max() == pytest.approx(-scene.spacing / 2)


def half_spacing_x(points):
    coords = np.unique(np.round(points[:, 0], 9))
    return 0.5 * np.diff(coords).mean()


def _brute_force_reading(scene, thickness):
    """An independent gauge: the layer of spheric.layer_reading rebuilt here, its fluid
    kernel sum summed over every particle directly (no tree), scanned every h/100 from
    h/2 above the floor, the surface at the first crossing of 0.5."""
    d = scene.lattice_spacings()
    k = max(1, round(thickness / d[1]))
    dy = thickness / k
    n = math.ceil((scene.h + 2 * d[0]) / d[0])
    ix = np.arange(-n, n + 1)
    gx, gy, gz = np.meshgrid(ix, np.arange(k), ix, indexing="ij")
    x = np.stack([(gx.ravel() + 0.5) * d[0], (gy.ravel() + 0.5) * dy, (gz.ravel() + 0.5) * d[2]], axis=1)
    w, _ = physics._numpy_kernel(scene.kernel)
    P = physics.kernel_params(scene.kernel, scene.h)
    vol = scene.mass * dy / d[1] / scene.rho0
    for z in np.arange(0.5 * scene.h, thickness + 2 * scene.h, scene.h / 100):
        r2 = np.sum((x - [0.0, z, 0.0]) ** 2, axis=1)
        near = r2 < P.h2
        s = vol * np.sum(w(r2[near], P))
        if s < 0.5:
            return 0.0 if z == 0.5 * scene.h else z
    return math.inf


@pytest.mark.parametrize("dx", (0.04, 0.02))
def test_the_gauge_reads_a_still_layer_from_its_floor_up_and_nothing_thinner(dx):
    scene = make_scene("spheric-test2", dx=dx)
    floor = spheric.gauge_floor(scene)
    h = scene.h
    # a kernel-sum gauge that starts half a support radius above the bed cannot read a
    # film thinner than that; above it, it reads within the tolerance
    assert 0.45 * h <= floor <= 0.75 * h
    for thick in (floor, 1.3 * floor, 1.5 * h):
        reading = spheric.layer_reading(scene, thick)
        assert reading == pytest.approx(thick, rel=spheric.GAUGE_FLOOR_TOLERANCE)
        assert reading == pytest.approx(_brute_force_reading(scene, thick), abs=h / 50)
    thin = 0.9 * floor
    assert abs(spheric.layer_reading(scene, thin) - thin) > spheric.GAUGE_FLOOR_TOLERANCE * thin
    assert _brute_force_reading(scene, thin) == 0.0  # dry, by the independent gauge too
    # the arrival threshold is that floor where it exceeds 1 cm
    assert spheric.arrival_threshold(scene) == pytest.approx(max(0.01, floor))


def test_arrival_is_judged_on_both_series_at_the_threshold_the_gauge_can_see():
    # a gauge that reads every film thinner than 4 cm as dry, on the experiment's own
    # series: at 1 cm it is judged 30-50 ms late, at 4 cm on time
    h = spheric.experiment_heights()
    blind = {x: np.where(h[x] >= 0.04, h[x], 0.0) for x in spheric.GAUGES_X}
    at_1cm = spheric.gauge_metrics(h["t"].to_numpy(), blind, t_end=2.0, threshold=0.01)
    at_4cm = spheric.gauge_metrics(h["t"].to_numpy(), blind, t_end=2.0, threshold=0.04)
    assert 0.025 < at_1cm[1.488]["arrival_s"] < 0.06
    # (within the record's sampling: the clipped series jumps between two samples)
    assert abs(at_4cm[1.488]["arrival_s"]) < 0.01 and abs(at_4cm[0.992]["arrival_s"]) < 0.01


def test_p1s_impulse_is_the_experiments_about_1425_pa_s_and_no_filter_changes_it():
    p = spheric.experiment_pressures()
    t, p1 = p["t"].to_numpy(), spheric.remove_offset(p["t"], p["P1"])
    raw = spheric.impulse(t, p1)
    assert raw == pytest.approx(1425, rel=0.01)
    for window in (0.005, 0.011, 0.021):
        tf, pf = spheric.moving_average(t, p1, window)
        assert spheric.impulse(tf, pf) == pytest.approx(raw, rel=0.005)
    # the impulse of a triangle inside the window is its area
    tt = np.linspace(0.0, 1.0, 1001)
    tri = np.interp(tt, [0.0, 0.4, 0.45, 0.5, 1.0], [0.0, 0.0, 1000.0, 0.0, 0.0])
    assert spheric.impulse(tt, tri) == pytest.approx(0.5 * 0.1 * 1000.0)
    with pytest.raises(ValueError, match="does not cover"):
        spheric.impulse(tt[tt < 0.5], tri[tt < 0.5])


def _experiment_series(scale_p1=1.0, shift=0.0):
    h = spheric.experiment_heights()
    p = spheric.experiment_pressures()
    t = np.arange(0.0, 2.0, 0.001)
    series = {"t": t}
    for x in spheric.GAUGES_X:
        series[spheric.column("height", x)] = np.interp(t - shift, h["t"], h[x])
    for k in spheric.PROBES:
        series[spheric.column("fluid", k)] = (scale_p1 if k == "P1" else 1.0) * np.interp(t - shift, p["t"], p[k])
    return series


def test_the_impulse_is_judged_within_20_percent():
    ev = spheric.evaluate(_experiment_series(), t_end=2.0)
    assert ev["met"]["impulse_ratio@P1"] and ev["probes"]["P1"]["impulse_ratio"] == pytest.approx(1.0, abs=1e-3)
    assert ev["tolerance_count"] == len(spheric.judged_keys()) == 10
    ev = spheric.evaluate(_experiment_series(scale_p1=1.3), t_end=2.0)
    assert ev["probes"]["P1"]["impulse_ratio"] == pytest.approx(1.3, rel=1e-3)
    assert not ev["met"]["impulse_ratio@P1"]
    assert ev["tolerance_ratios"]["impulse_ratio@P1"] == pytest.approx(1.5, rel=1e-3)


def test_an_ensemble_is_judged_on_its_medians_and_says_what_it_cannot_resolve():
    runs = [spheric.evaluate(_experiment_series(scale_p1=s), t_end=2.0) for s in (0.9, 1.0, 1.05, 1.5, 2.0)]
    ens = spheric.ensemble(runs)
    peak = ens["metrics"]["peak_ratio@P1"]
    assert ens["members"] == peak["runs"] == 5
    assert peak["median"] == pytest.approx(1.05, rel=1e-4)
    assert (peak["min"], peak["max"]) == (pytest.approx(0.9, rel=1e-4), pytest.approx(2.0, rel=1e-4))
    # the median's peak is within 25 %, but the runs spread over 110 %: met, not resolved
    assert ens["met"]["peak_ratio@P1"] and not peak["resolved"]
    assert "peak_ratio@P1" in ens["unresolved"] and "height_rms_m@2.638" not in ens["unresolved"]
    assert ens["tolerance_ratios"]["peak_ratio@P1"] == pytest.approx(0.05 / 0.25, rel=1e-3)
    # a metric some run could not compute: judged on the others, never resolved
    short = spheric.evaluate({k: y[y < 0.5] if k == "t" else y[:500] for k, y in _experiment_series().items()}, 0.5)
    mixed = spheric.ensemble([runs[1], runs[1], short])
    assert mixed["metrics"]["plateau_ratio@P1"]["runs"] == 2 and not mixed["metrics"]["plateau_ratio@P1"]["resolved"]
    with pytest.raises(ValueError, match="at least one run"):
        spheric.ensemble([])


def test_the_ideal_dam_break_conserves_the_water_and_its_front_runs_at_2_c0():
    # Ritter: the water in the wave at time t is the H0 c0 t the rarefaction took from
    # the reservoir; depth 4 H0 / 9 at the gate; the front at 2 c0 t
    H0, g = 0.55, 9.81
    c0 = math.sqrt(g * H0)
    t = 0.2
    x = np.linspace(spheric.GATE_X - 2 * c0 * t - 0.1, spheric.GATE_X + c0 * t + 0.1, 200001)
    h = spheric.ritter_depth(x, t)
    s = spheric.GATE_X - x
    wave = (s > -c0 * t) & (s < 2 * c0 * t)
    assert np.trapezoid(np.where(wave, h, 0.0), x) == pytest.approx(H0 * c0 * t, rel=1e-3)
    assert float(spheric.ritter_depth(spheric.GATE_X, t)) == pytest.approx(4 * H0 / 9)
    assert float(spheric.ritter_depth(spheric.GATE_X - 2 * c0 * t * 0.999, t)) < 1e-5
    assert float(spheric.ritter_depth(spheric.GATE_X - 2 * c0 * t * 1.001, t)) == 0.0
    assert float(spheric.ritter_depth(3.0, 0.0)) == H0
    # where it holds: never behind the box; in the reservoir until the back wall's echo
    assert spheric.ritter_valid_until(0.496) == 0.0
    assert spheric.ritter_valid_until(2.638) == pytest.approx((1.228 + 3.22 - 2.638) / c0)
    assert 0 < spheric.ritter_valid_until(0.992) < spheric.ritter_valid_until(1.488)


def test_probes_at_a_tiny_interval_find_their_next_time_in_closed_form():
    scene = make_scene("spheric-test2", dx=0.1)
    probes = spheric.Probes(scene, every_s=1e-12)
    fluid, wall = _still(scene)
    probes.sample(0.5, fluid, wall)  # would loop 5e11 times by additions
    assert 0.5 < probes.next_t <= 0.5 + 2e-12 and not probes.due(0.5)
    coarse = spheric.Probes(scene, every_s=0.001)
    coarse.sample(0.0, fluid, wall)
    coarse.sample(0.0034, fluid, wall)
    assert coarse.next_t == pytest.approx(0.004)


def _still(scene):
    from sph_core.sim.drivers.base import State

    x, v = scene.initial_state()
    rho = physics.initial_density(scene, x)
    w = walls.of_scene(scene)
    return State(x, v, rho, np.zeros(len(x))), State(w, np.zeros_like(w), np.full(len(w), scene.rho0), np.zeros(len(w)))


# ---------------------------------------------------------------------------
# the study: ensembles in the ladder, collapsed in the report, misses told apart
# ---------------------------------------------------------------------------
def test_the_ladder_judges_each_test2_rung_by_an_ensemble_of_jittered_runs():
    from sph_core.study import ladder, sweep

    cases = [c for c in ladder.ladder_cases() if c["scene"] == "spheric-test2"]
    at_04 = [c for c in cases if c["params"]["dx"] == ladder.SPHERIC_DX]
    rungs = {c["label"] for c in at_04}
    assert len(at_04) == ladder.SPHERIC_ENSEMBLE[ladder.SPHERIC_DX] * len(rungs) == 5 * len(rungs)
    one = [c for c in at_04 if c["label"] == "... + artificial viscosity"]
    assert [c["member"] for c in one] == [1, 2, 3, 4, 5] and {c["members"] for c in one} == {5}
    assert {c["params"]["seed"] for c in one} == {1, 2, 3, 4, 5}
    assert len({sweep.case_id(c) for c in one}) == 5  # five records
    # the members start apart by far less than the resolution, and not by nothing in float32
    scenes = [make_scene("spheric-test2", **{k: v for k, v in c["params"].items()}) for c in one[:2]]
    (xa, _), (xb, _) = (s.initial_state() for s in scenes)
    apart = np.abs(xa.astype(np.float32) - xb.astype(np.float32)).max()
    assert 0 < apart <= 2.1 * ladder.SPHERIC_JITTER * scenes[0].spacing  # 2 jitters and rounding
    # the other scenes' rungs stay single runs
    assert all("member" not in c for c in ladder.ladder_cases() if c["scene"] != "spheric-test2")
    # a part of the sweep keeps the full sweep's case ids
    part = sweep.select(sweep.cases("ladder"), scenes=["spheric-test2"], labels=["... + artificial viscosity"])
    assert len(part) == 5 + 3 + 3 and {c["label"] for c in part} == {"... + artificial viscosity"}
    assert {sweep.case_id(c) for c in part} <= {sweep.case_id(c) for c in sweep.cases("ladder")}


def _record(i, label, scale, member=None, members=None, sweep="ladder", driver="numba-parallel", status="ok"):
    ev = spheric.evaluate(_experiment_series(scale_p1=scale), t_end=2.0, threshold=0.04)
    case = {"sweep": sweep, "scene": "spheric-test2", "driver": driver, "t_end": 2.0, "params": {"dx": 0.04}}
    case["label"] = label
    if member is not None:
        case.update(member=member, members=members)
    return {
        "id": f"r{i}",
        "case": case,
        "status": status,
        "reason": None if status == "ok" else "diverged: NaN",
        "scene": {"n": 10850, "spacing_factor": 0.5, "h": 0.08},
        "driver_info": {"n_wall": 16090, "threads": 2},
        "metrics": {**ev, "series": {"t": [0.0, 1.0]}} if status == "ok" else {},
        "cost_ms_per_sim_s": 1000.0 * (i + 1),
        "steps": 100,
        "t_sim": 2.0,
    }


def _frame(records):
    import pandas as pd

    from analysis import accuracy

    df = pd.DataFrame([accuracy._row(r) for r in records])
    for col in accuracy.PARAM_COLUMNS:
        if col not in df:
            df[col] = np.nan
    return accuracy.collapse_ensembles(df)


def test_the_report_collapses_an_ensemble_into_one_case_judged_on_its_medians():
    from analysis import accuracy

    scales = (0.9, 1.0, 1.05, 1.5, 2.0)
    records = [_record(i, "rung", s, member=i + 1, members=5) for i, s in enumerate(scales)]
    records.append(_record(9, "single", 1.0))
    df = _frame(records)
    assert len(df) == 2 and sorted(df["runs"]) == [1, 5]
    row = df[df["label"] == "rung"].iloc[0]
    m = row["metrics"]
    assert m["probes"]["P1"]["peak_ratio"] == pytest.approx(1.05, rel=1e-4)  # the median, not one run's
    assert row["cost_ms_per_sim_s"] == 3000.0 and row["error"] == m["worst_ratio"]
    tab = accuracy.spheric_table(df)
    rung = tab[tab["case"] == "rung"].iloc[0]
    assert rung["runs"] == 5 and "peak_ratio@P1" in rung["not resolved at this dx"]
    assert tab[tab["case"] == "single"].iloc[0]["not resolved at this dx"] == ""
    assert rung["arrival threshold [m]"] == 0.04
    ens = accuracy.ensemble_table(df)
    peak = ens[ens["metric"] == "peak_ratio@P1"].iloc[0]
    assert (peak["runs"], peak["met"], peak["resolved"]) == (5, True, False)
    assert peak["min"] == pytest.approx(0.9, rel=1e-4) and peak["max"] == pytest.approx(2.0, rel=1e-4)
    # a member that diverged makes the whole ensemble a failure, said so
    records[2] = _record(2, "rung", 1.0, member=3, members=5, status="diverged")
    bad = _frame(records)
    failed = bad[bad["label"] == "rung"].iloc[0]
    assert failed["status"] == "diverged" and failed["reason"].startswith("1 of 5 runs did not finish")
    # members not run yet: the ensemble says how many were made; one alone has no spread
    part = _frame(records[:1] + records[3:4] + [records[-1]])
    two = accuracy.spheric_table(part)
    two = two[two["case"] == "rung"].iloc[0]
    assert two["runs"] == 2 and "2 of 5 runs made" in two["not resolved at this dx"]
    one = accuracy.spheric_table(_frame(records[:1]))
    assert (
        one.iloc[0]["runs"] == 1 and one.iloc[0]["not resolved at this dx"] == "spread not measured (1 of 5 runs made)"
    )
    assert accuracy.ensemble_table(_frame(records[:1])).empty


def test_the_misses_every_code_shares_are_told_apart_from_ours_alone():
    import pandas as pd

    from analysis import accuracy

    # P1 scaled: ours 1.5x (peak, plateau and impulse missed), the peer's 1.22x (within the
    # peak's 25 %, outside the plateau's and the impulse's 20 %)
    ours = _frame([_record(0, "rung", 1.5)])
    peer = _frame([_record(1, None, 1.22, sweep="peers", driver="splishsplash-wcsph")])
    misses = accuracy.spheric_misses(ours, peer)
    assert misses["shared"] == ["plateau_ratio@P1", "impulse_ratio@P1"]
    assert misses["ours"] == ["peak_ratio@P1"] and misses["theirs"] == []
    assert misses["peers"] == ["splishsplash-wcsph at dx 0.04"]
    # no judged peer: nothing to tell apart
    assert accuracy.spheric_misses(ours, pd.DataFrame())["shared"] == []


def test_the_impact_window_table_follows_the_default_across_dx():
    from analysis import accuracy
    from sph_core.study import ladder
    from sph_core.study.sweep import IMPACT_WINDOW

    def run(i, sweep, label, dx, shift, t_end):
        s = _experiment_series(shift=shift)
        keep = s["t"] <= t_end
        s = {k: v[keep] for k, v in s.items()}
        rec = _record(i, label, 1.0, sweep=sweep)
        rec["case"].update(t_end=t_end, params={"dx": dx})
        ev = spheric.evaluate(s, t_end=t_end, threshold=0.04)
        rec["metrics"] = {**ev, "series": {k: v.tolist() for k, v in s.items()}}
        return rec

    records = [
        run(0, "ladder", ladder.SPHERIC_DEFAULT_RUNG, 0.04, 0.03, 2.0),  # 30 ms late
        run(1, "ladder", "another rung", 0.04, 0.0, 2.0),  # not the default: left out
        run(2, "large", IMPACT_WINDOW["label"], 0.01, 0.01, 0.65),  # the window, 10 ms late
        run(3, "large", "another large case", 0.02, 0.0, 0.65),
    ]
    tab = accuracy.impact_window_table(_frame(records))
    assert list(tab["dx [m]"]) == [0.04, 0.01] and list(tab["run"]) == ["ladder", "impact window"]
    for (_, row), late in zip(tab.iterrows(), (0.03, 0.01)):
        for x in spheric.ARRIVAL_GAUGES:
            assert row[f"arrival x={x:g} [s]"] == pytest.approx(late, abs=2e-3)
        assert row["P1 rise [s]"] == pytest.approx(late, abs=2e-3)
        assert row["P1 peak time [s]"] == pytest.approx(late, abs=2e-3)
        assert row["P1 peak ratio"] == pytest.approx(1.0, abs=0.02)
    assert accuracy.impact_window_table(_frame(records[1:2])).empty
