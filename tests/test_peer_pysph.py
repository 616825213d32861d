"""PySPH as a peer on its own SPHERIC Test 2 (sph_core.peers.pysph_peer): its frame mapped
into ours, our probes on its face, our gauges on its arrays, the record's fields, and a
tiny real run where the optional extra is installed."""

import numpy as np
import pytest

from sph_core import peers
from sph_core.peers import pysph_peer as pp
from sph_core.peers import study
from sph_core.sim import physics, spheric
from sph_core.sim.drivers.base import State
from sph_core.sim.scenes import make_scene


def _their_frame(x_ours):
    """The inverse of pp.to_our_frame, written out: ours (x, y up, z across) -> the
    experiment's (x, z, y) -> PySPH's (3.22 - x, y - 0.5, z)."""
    exp = np.asarray(x_ours)[:, [0, 2, 1]]
    return np.column_stack([3.22 - exp[:, 0], exp[:, 1] - 0.5, exp[:, 2]])


def test_their_frame_maps_onto_ours_points_and_velocities():
    # their far wall (x = 0, z up) is our x = 3.22; their middle y = 0 our z = 0.5
    pts = np.array([[0.0, 0.0, 0.0], [1.228, -0.5, 0.55], [2.42, 0.2, 0.161]])
    ours = pp.to_our_frame(pts)
    np.testing.assert_allclose(ours[0], [3.22, 0.0, 0.5])
    np.testing.assert_allclose(ours[1], [1.992, 0.55, 0.0])
    np.testing.assert_allclose(ours[2], [0.80, 0.161, 0.7])
    np.testing.assert_allclose(_their_frame(ours), pts, atol=1e-12)
    # a velocity toward the box (their +x) is ours -x; their w (up) our y
    np.testing.assert_allclose(pp.to_our_frame(np.array([[1.0, 2.0, 3.0]]), vector=True), [[-1.0, 3.0, 2.0]])


class _Geom:  # their DamBreak3DGeometry's defaults (pysph.examples._db_geometry)
    obstacle_center_x, obstacle_center_y = 2.5, 0.0
    obstacle_length, obstacle_width, obstacle_height = 0.16, 0.4, 0.161


def test_their_box_and_our_probes_on_its_face():
    lo, hi = pp.their_box(_Geom)
    assert lo == pytest.approx((0.64, 0.3, 0.0)) and hi == pytest.approx((0.80, 0.7, 0.161))
    pos = pp.probe_positions(_Geom)
    assert list(pos) == list(spheric.PROBES)
    for name, (x, y, z) in pos.items():
        assert x == pytest.approx(0.80) and (y, z) == spheric.PROBES[name][1:]
    x0 = make_scene("spheric-test2", dx=0.04).initial_state()[0]
    geo = pp.geometry(_Geom, 0.04, x0)
    assert geo["box_face_offset_m"] == pytest.approx(0.80 - 0.8245)  # 2.45 cm upstream
    assert geo["fluid_volume_m3"] == pytest.approx(len(x0) * 0.04**3)
    assert geo["support_radius_m"] == pytest.approx(2.6 * 0.04)


def test_our_gauges_read_their_arrays_as_they_read_ours():
    # the still column in their frame, mapped back and sampled by our probes, reads what
    # our own gauge reads on our state: the frame mapping loses nothing
    scene = make_scene("spheric-test2", dx=0.04)
    x, v = scene.initial_state()
    rho = physics.initial_density(scene, x)
    theirs = _their_frame(x)
    state = State(pp.to_our_frame(theirs), v, rho, np.zeros(len(x)))
    empty = State(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    probes = spheric.Probes(scene, positions=pp.probe_positions(_Geom))
    probes.sample(0.0, state, empty)
    s = probes.series()
    gauge = spheric.to_scene((2.638, spheric.GAUGE_Y, 0.0))
    direct = spheric.gauge_height(x, rho, scene.mass, scene, (gauge[0], gauge[2]))
    assert s["height@2.638"][0] == pytest.approx(direct, abs=1e-9)
    assert s["height@2.638"][0] == pytest.approx(0.55, abs=scene.spacing / 2)
    # the probes stand on their face, 2.45 cm upstream of ours
    assert probes.face[:, 0] == pytest.approx(np.full(4, 0.80))
    with pytest.raises(ValueError, match="must name the probes"):
        spheric.Probes(scene, positions={"P1": (0.8, 0.5, 0.02)})


def test_pysph_runs_only_its_own_test2_and_its_cases_carry_no_options_of_ours():
    assert peers.PEERS["pysph-wcsph"].own_case and not peers.PEERS["splishsplash-wcsph"].own_case
    mine = [c for c in study.cases() if c["driver"] == "pysph-wcsph"]
    assert [c["scene"] for c in mine] == ["spheric-test2"]
    assert "export_fps" not in mine[0] and "peer_options" not in mine[0]
    with pytest.raises(ValueError, match="its own SPHERIC Test 2 only"):
        pp.run(make_scene("hydrostatic", 1000), t_end=0.1)


@pytest.mark.slow
def test_a_tiny_pysph_run_is_judged_by_our_probes_and_recorded():
    ok, why = pp.availability()
    if not ok:
        pytest.skip(f"PySPH unavailable: {why}")
    case = {"sweep": "peers", "scene": "spheric-test2", "driver": "pysph-wcsph", "t_end": 0.01, "params": {"dx": 0.08}}
    rec = study.compute_case(case, threads=1)
    assert rec["status"] == "ok", rec.get("error_message") or rec.get("reason")
    info, m = rec["driver_info"], rec["metrics"]
    assert info["backend"].startswith("PySPH ") and info["threads"] == 1 and info["n_fluid"] > 0
    assert rec["steps"] > 1 and rec["t_sim"] == pytest.approx(0.01) and rec["cost_ms_per_sim_s"] > 0
    assert m["tolerance_count"] == len(spheric.judged_keys()) and m["arrival_threshold_m"] > 0
    assert rec["peer"]["geometry"]["box_face_offset_m"] == pytest.approx(-0.0245)
    assert rec["peer"]["steps_s"] <= rec["peer"]["wall_s"]  # set-up and compilation left out
    assert rec["load"]["rule"]
