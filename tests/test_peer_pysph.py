"""PySPH as a peer on its own SPHERIC Test 2 (sph_core.peers.pysph_peer): its frame mapped
into ours, our probes on its face, our gauges on its arrays, the record's fields, and a
tiny real run where the optional extra is installed."""

import numpy as np
import pytest

from sph_core import peers
from sph_core.machine import loadcheck
from sph_core.peers import pysph_peer as pp
from sph_core.peers import study
from sph_core.sim import physics, spheric
from sph_core.sim.drivers.base import State
from sph_core.sim.scenes import make_scene
from sph_core.study import sweep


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


def _their_lattice(dx):
    """Their DamBreak3DGeometry's particles at ``dx`` with one wall layer (as its
    dam_break_3d builds them), written out from its rules: a lattice of dx from one layer
    outside the tank; fluid 0 < x <= 1.228, |y| < 0.5, 0 < z <= 0.55; box 2.42 <= x <= 2.58,
    |y| <= 0.2, 0 < z <= 0.161; walls y <= -0.5, y >= 0.5, x <= 0, x >= 3.22, z <= 0."""
    e = 0.1 * dx
    x, y, z = (
        a.ravel() for a in np.mgrid[-dx : 3.22 + dx + e : dx, -0.5 - dx : 0.5 + dx + e : dx, -dx : 1.0 + dx + e : dx]
    )
    fluid = (0 < x) & (x <= 1.228) & (-0.5 < y) & (y < 0.5) & (0 < z) & (z <= 0.55)
    box = (2.42 <= x) & (x <= 2.58) & (-0.2 <= y) & (y <= 0.2) & (0 < z) & (z <= 0.161)
    walls = (y <= -0.5) | (y >= 0.5) | (x >= 3.22) | (x <= 0) | (z <= 0)
    pts = np.column_stack([x, y, z])
    return pts[fluid], pts[box], pts[walls]


def test_their_bed_lies_half_way_between_their_wall_layer_and_their_fluid():
    for dx in (0.04, 0.02):
        fluid, _, walls = _their_lattice(dx)
        # their floor's wall layer lies on z = 0, their fluid's lowest layer a spacing up
        assert fluid[:, 2].min() == pytest.approx(dx) and walls[:, 2][walls[:, 2] < dx / 2].max() == pytest.approx(0)
        assert pp.bed_height(fluid[:, 2], walls[:, 2]) == pytest.approx(dx / 2)
    with pytest.raises(ValueError, match="no wall layer"):
        pp.bed_height([0.1, 0.2], [0.3])


def test_their_box_as_their_particles_make_it_and_our_probes_on_its_face():
    lo, hi = pp.their_box(_Geom)
    assert lo == pytest.approx((0.64, 0.3, 0.0)) and hi == pytest.approx((0.80, 0.7, 0.161))
    dx = 0.04
    fluid, box, walls = _their_lattice(dx)
    bed = pp.bed_height(fluid[:, 2], walls[:, 2])
    seen = pp.box_as_seen(pp.to_our_frame(box, bed=bed), dx)
    # its particles at x = 2.44 .. 2.56, |y| <= 0.18, z = 0.04 .. 0.16 of its frame; each face
    # half a spacing beyond them, the top measured from its bed
    assert seen[0] == pytest.approx((0.64, 0.30, 0.0)) and seen[1] == pytest.approx((0.80, 0.70, 0.16))
    pos = pp.probe_positions(seen)
    assert list(pos) == list(spheric.PROBES)
    for name, (x, y, z) in pos.items():
        assert x == pytest.approx(0.80) and (y, z) == spheric.PROBES[name][1:]
    x0 = pp.to_our_frame(fluid, bed=bed)
    geo = pp.geometry(_Geom, dx, x0, box=seen, bed=bed)
    assert geo["box_face_offset_m"] == pytest.approx(0.80 - 0.8245)  # 2.45 cm upstream
    assert geo["box_named"][1] == pytest.approx([0.80, 0.7, 0.161])
    assert geo["bed_above_floor_plane_m"] == pytest.approx(0.02)
    # its water: 30 x 24 x 13 cells of dx, 0.52 m deep over its bed, its front at x = 2.00
    assert geo["fluid_volume_m3"] == pytest.approx(30 * 24 * 13 * dx**3)
    assert geo["fluid_depth_m"] == pytest.approx(0.52) and geo["fluid_front_x"] == pytest.approx(2.00)
    assert geo["support_radius_m"] == pytest.approx(2.6 * dx)
    # at dx 0.02 its box's particles start at x = 2.42: the face the fluid sees is 2.41
    fluid, box, walls = _their_lattice(0.02)
    seen = pp.box_as_seen(pp.to_our_frame(box, bed=pp.bed_height(fluid[:, 2], walls[:, 2])), 0.02)
    assert seen[1][0] == pytest.approx(3.22 - 2.41)


def test_our_gauge_reads_their_still_column_from_their_bed():
    # their column at rest, its bed our datum: our gauge reads the depth of its 13 layers
    # (0.52 m at dx 0.04) where, from its floor's plane, it would read a spacing's half more
    dx = 0.04
    scene = make_scene("spheric-test2", dx=dx)
    fluid, _, walls = _their_lattice(dx)
    gauge = spheric.to_scene((2.638, spheric.GAUGE_Y, 0.0))
    rho = np.full(len(fluid), 1000.0)
    depths = {}
    for bed in (0.0, pp.bed_height(fluid[:, 2], walls[:, 2])):
        x = pp.to_our_frame(fluid, bed=bed)
        depths[bed] = spheric.gauge_height(x, rho, 1000.0 * dx**3, scene, (gauge[0], gauge[2]))
    assert depths[0.02] == pytest.approx(0.52, abs=0.25 * dx)
    assert depths[0.0] - depths[0.02] == pytest.approx(0.02, abs=1e-9)


def test_our_gauges_read_their_arrays_as_they_read_ours():
    # the still column in their frame, mapped back and sampled by our probes, reads what
    # our own gauge reads on our state: the frame mapping loses nothing
    scene = make_scene("spheric-test2", dx=0.04)
    x, v = scene.initial_state()
    rho = physics.initial_density(scene, x)
    theirs = _their_frame(x)
    state = State(pp.to_our_frame(theirs), v, rho, np.zeros(len(x)))
    empty = State(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    probes = spheric.Probes(scene, positions=pp.probe_positions(pp.their_box(_Geom)))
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
    geo = rec["peer"]["geometry"]
    # the box its particles make at dx 0.08 (sites from x = 2.48 of its frame): its face 0.78 m
    _, box, _ = _their_lattice(0.08)
    face = 3.22 - (box[:, 0].min() - 0.04)
    assert face == pytest.approx(0.78) and geo["box_face_x"] == pytest.approx(face)
    assert geo["box_face_offset_m"] == pytest.approx(face - 0.8245) and geo["bed_above_floor_plane_m"] == pytest.approx(
        0.04
    )
    assert rec["id"] == study.case_id(case) and rec["adapter_version"] == study.adapter_version("pysph-wcsph")
    assert rec["peer"]["steps_s"] <= rec["peer"]["wall_s"]  # set-up and compilation left out
    # the load around its whole run, its child process counted as the run's own
    assert rec["load"]["rule"] and rec["load"]["own"] == loadcheck.OWN and rec["load"]["during"]["wall_s"] > 0


def test_a_peer_records_id_follows_its_adapters_code(monkeypatch):
    # a record made by another adapter is never taken for a finished case: the id hashes
    # the peer's adapter, its worker and the study's computing functions
    case = next(c for c in study.cases() if c["driver"] == "pysph-wcsph")
    first = study.case_id(case)
    assert first == study.case_id(case) and first.startswith("peers-") and first != sweep.case_id(case)
    other = next(c for c in study.cases() if c["driver"] == "splishsplash-wcsph" and c["scene"] == "spheric-test2")
    assert study.adapter_version("pysph-wcsph") != study.adapter_version("splishsplash-wcsph")
    before = study.adapter_version("splishsplash-wcsph")
    monkeypatch.setattr(pp, "TANK_LENGTH", 3.2)  # an edit of what the adapter computes
    assert study.case_id(case) != first
    assert study.adapter_version("splishsplash-wcsph") == before and study.case_id(other) == study.case_id(other)
