"""Peers (sph_core.peers): the scene translation, the state reader, the log parser, and a
small real SPlisHSPlasH run where the optional extra is installed."""

import json
import struct

import numpy as np
import pytest

from sph_core import peers
from sph_core.peers import splishsplash as ss
from sph_core.sim.scenes import make_scene
from sph_core.study.ladder import HYDRO_FOOT


def _obj_vertices(path):
    with open(path) as f:
        return np.array([[float(c) for c in line.split()[1:]] for line in f if line.startswith("v ")])


@pytest.mark.parametrize(
    "name,kw",
    [("hydrostatic", {"n": 1000}), ("dam-break", {"resolution": 6}), ("thesis-cube", {"n": 500, "eos": "tait"})],
)
def test_scene_file_round_trip_keeps_every_particle_and_parameter(tmp_path, name, kw):
    n = kw.pop("n", None)
    scene = make_scene(name, n, **kw)
    fluid, box = str(tmp_path / "fluid.geo"), str(tmp_path / "box.obj")
    x0, _ = scene.initial_state()
    ss.write_geo(fluid, x0)
    ss.write_box_obj(box, *ss.wall_box(scene))
    doc, unmatched = ss.scene_config(scene, "wcsph", fluid, box, 10.0)
    doc = json.loads(json.dumps(doc))  # what the simulator reads
    back = ss.read_geo(doc["FluidModels"][0]["particleFile"])
    assert back.shape == (scene.n, 3)  # particle counts equal
    np.testing.assert_allclose(back, x0, rtol=1e-8, atol=1e-12)  # jitter included
    c = doc["Configuration"]
    assert c["particleRadius"] == pytest.approx(scene.spacing / 2)
    assert c["gravitation"] == list(scene.gravity)
    mat = doc["Materials"][0]
    assert mat["density0"] == scene.rho0
    assert mat["Standard viscosity"]["viscosity"] == pytest.approx(scene.mu / scene.rho0)
    # c^2 = k either way: B gamma / rho0 = k
    w = c["WCSPH"]
    assert w["stiffness"] * w["exponent"] / scene.rho0 == pytest.approx(scene.k)
    assert w["exponent"] == (7 if scene.eos == "tait" else 1)
    # the walls: our box, every face WALL_SHIFT spacings further out
    v = _obj_vertices(doc["RigidBodies"][0]["geometryFile"])
    pad = ss.WALL_SHIFT * scene.spacing
    np.testing.assert_allclose(v.min(axis=0), np.array(scene.box_min) - pad)
    np.testing.assert_allclose(v.max(axis=0), np.array(scene.box_max) + pad)
    # h = 2 spacings matches their support radius 4 r; the thesis's 0.95 spacing does not
    assert any(u.startswith("support radius") for u in unmatched) == (scene.spacing_factor != 0.5)
    assert c["cflMethod"] == ss.CFL_NONE and c["timeStepSize"] == pytest.approx(ss.fixed_dt(scene))


def test_fixed_dt_of_an_adaptive_scene_is_within_its_bounds():
    scene = make_scene("dam-break", resolution=8)
    assert scene.dt_mode == "adaptive"
    assert 0 < ss.fixed_dt(scene) < scene.dt
    dfsph, notes = ss.scene_config(scene, "dfsph", "f.geo", "b.obj", 10.0)
    assert dfsph["Configuration"]["cflMethod"] == ss.CFL_STANDARD
    assert any("no EOS" in u for u in notes)
    with pytest.raises(ValueError, match="method"):
        ss.scene_config(scene, "sph", "f.geo", "b.obj", 10.0)


def test_obstacles_become_boxes_of_their_own_closed_at_the_floor(tmp_path):
    scene = make_scene("spheric-test2", dx=0.08)
    (lo, hi), pad = scene.obstacles[0], ss.WALL_SHIFT * scene.spacing
    ((mlo, mhi),) = ss.obstacle_boxes(scene)
    # the box stands on the floor: that face goes down to the floor's mesh, the free
    # faces move in by as much as the container's move out
    assert lo[1] == scene.box_min[1] and mlo[1] == pytest.approx(ss.wall_box(scene)[0][1])
    np.testing.assert_allclose([mlo[0], mlo[2]], [lo[0] + pad, lo[2] + pad])
    np.testing.assert_allclose(mhi, np.array(hi) - pad)
    files = (str(tmp_path / "obstacle0.obj"),)
    ss.write_box_obj(files[0], mlo, mhi)
    doc, notes = ss.scene_config(scene, "wcsph", "f.geo", "b.obj", 10.0, obstacle_files=files)
    container, obstacle = doc["RigidBodies"]
    assert container["isWall"] and container["mapInvert"]
    assert not obstacle["isWall"] and not obstacle["mapInvert"] and not obstacle["isDynamic"]
    np.testing.assert_allclose(_obj_vertices(obstacle["geometryFile"]).min(axis=0), mlo)
    assert any(u.startswith("obstacles") for u in notes)
    with pytest.raises(ValueError, match="obstacle_files"):
        ss.scene_config(scene, "wcsph", "f.geo", "b.obj", 10.0)
    thin = scene.replace(obstacles=(((1.0, 0.0, 0.2), (1.0 + scene.spacing, 0.1, 0.5)),))
    with pytest.raises(ValueError, match="thinner"):
        ss.obstacle_boxes(thin)


def test_a_fixed_step_gives_dfsph_the_scenes_largest_step():
    scene = make_scene("spheric-test2", dx=0.08)
    assert scene.dt_mode == "adaptive"
    files = ("o.obj",)
    adaptive, _ = ss.scene_config(scene, "dfsph", "f.geo", "b.obj", 10.0, obstacle_files=files)
    fixed, notes = ss.scene_config(scene, "dfsph", "f.geo", "b.obj", 10.0, obstacle_files=files, fixed_step=True)
    assert adaptive["Configuration"]["cflMethod"] == ss.CFL_STANDARD
    assert fixed["Configuration"]["cflMethod"] == ss.CFL_NONE
    assert fixed["Configuration"]["timeStepSize"] == scene.dt
    assert any(u.startswith("time step: theirs fixed at") for u in notes)
    # WCSPH's step is fixed (its acoustic bound) with or without the option
    w0, _ = ss.scene_config(scene, "wcsph", "f.geo", "b.obj", 10.0, obstacle_files=files)
    w1, _ = ss.scene_config(scene, "wcsph", "f.geo", "b.obj", 10.0, obstacle_files=files, fixed_step=True)
    assert w0["Configuration"] == w1["Configuration"]


def test_the_peer_study_probes_test2_every_exported_millisecond():
    from sph_core.peers import study

    test2 = [c for c in study.cases() if c["scene"] == "spheric-test2"]
    assert {c["driver"] for c in test2} == set(peers.PEERS)
    ours = [c for c in test2 if not peers.PEERS[c["driver"]].own_case]  # on our scene: its frames probed
    assert ours and all(c["export_fps"] >= 1000 and c["peer_options"] == {"fixed_step": True} for c in ours)
    # the other scenes' cases (and so their record ids) carry no peer options
    assert all("peer_options" not in c for c in study.cases() if c["scene"] != "spheric-test2")


def _vtk_bytes(x, ids, v, rho, p, k):
    n = len(x)
    out = [
        b"# vtk DataFile Version 4.1\nSPlisHSPlasH particle data\nBINARY\nDATASET UNSTRUCTURED_GRID\n",
        f"POINTS {n} float\n".encode(),
        np.asarray(x, ">f4").tobytes(),
        b"\n",
        f"CELLS {n} {2 * n}\n".encode(),
        b"".join(struct.pack(">ii", 1, i) for i in range(n)),
        b"\n",
        f"CELL_TYPES {n}\n".encode(),
        struct.pack(f">{n}i", *([1] * n)),
        b"\n",
        f"POINT_DATA {n}\nSCALARS id unsigned_int 1\nLOOKUP_TABLE id_table\n".encode(),
        np.asarray(ids, ">u4").tobytes(),
        b"\n",
        b"FIELD FieldData 4\n",
    ]
    for name, a in (("velocity", v), ("density", rho), ("pressure", p), ("p_/_rho^2", k)):
        a = np.asarray(a, ">f4")
        comps = 3 if a.ndim == 2 else 1
        out += [f"{name} {comps} {n} float\n".encode(), a.tobytes(), b"\n"]
    return b"".join(out)


def test_vtk_reader_and_particle_order(tmp_path):
    rng = np.random.default_rng(1)
    n = 7
    x, v = rng.random((n, 3)), rng.random((n, 3))
    rho, p = 1000 + rng.random(n), rng.random(n) * 1e3
    k = rng.random(n) * 1e-3  # DFSPH's warm-start value rho0 p dt^2 / rho^2
    perm = rng.permutation(n)  # their storage order: particle perm[s] in slot s
    path = tmp_path / "ParticleData_Fluid_1.vtk"
    path.write_bytes(_vtk_bytes(x[perm], perm, v[perm], rho[perm], p[perm], k[perm]))
    arrays = ss.read_vtk(str(path))
    assert set(arrays) == {"x", "id", "velocity", "density", "pressure", "p_/_rho^2"}
    state = ss.to_state(arrays, "wcsph", n)
    np.testing.assert_allclose(state.x, x, rtol=1e-6)
    np.testing.assert_allclose(state.v, v, rtol=1e-6)
    np.testing.assert_allclose(state.rho, rho, rtol=1e-6)
    np.testing.assert_allclose(state.p, p, rtol=1e-6)
    assert np.isnan(ss.to_state(arrays, "dfsph", n).p).all()  # DFSPH without a fixed step
    dfsph = ss.to_state(arrays, "dfsph", n, np.float64, rho0=1000.0, dt=0.004)
    np.testing.assert_allclose(dfsph.p, k * rho.astype(np.float32) ** 2 / (1000.0 * 0.004**2), rtol=1e-5)
    with pytest.raises(ValueError, match="particles"):
        ss.to_state(arrays, "wcsph", n + 1)
    path.write_bytes(b"not a vtk file\n")
    with pytest.raises(ValueError, match="legacy VTK"):
        ss.read_vtk(str(path))


def test_log_parser_reads_the_timers():
    log = (
        "SPlisHSPlasH version: 2.19.0\nNumber of fluid particles: 216\n"
        "Average time: SimStep: 1.15833 ms\nAverage time: neighborhood_search: 0.5 ms\n"
        "Time sum: SimStep: 4.6333 ms\nAverage number: Time step size: 0.001\n"
        "Total number: Time step size: 0.004\n"
    )
    got = ss.parse_log(log)
    assert got["particles"] == 216 and got["version"] == "2.19.0"
    assert got["timers_ms"] == {"SimStep": 1.15833, "neighborhood_search": 0.5}
    assert got["sums_ms"]["SimStep"] == 4.6333
    assert got["dt_mean"] == 0.001 and got["t_sim"] == 0.004


def test_a_missing_peer_is_unavailable_not_a_crash(monkeypatch, capsys):
    import importlib.util

    from sph_core import cli

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == ss.PACKAGE else real(name, *a))
    ss.availability.cache_clear()
    try:
        ok, why = peers.availability("splishsplash-wcsph")
        assert not ok and "not installed" in why
        with pytest.raises(peers.PeerUnavailable, match="not installed"):
            peers.run_peer("splishsplash-wcsph", make_scene("hydrostatic", 125, **HYDRO_FOOT), steps=2)
        assert cli.main(["drivers"]) == 0
        out = capsys.readouterr().out
        assert "splishsplash-dfsph" in out and "unavailable:" in out
    finally:
        ss.availability.cache_clear()
    with pytest.raises(ValueError, match="unknown peer"):
        peers.availability("nope")


def test_run_arguments_are_checked():
    scene = make_scene("hydrostatic", 125, **HYDRO_FOOT)
    with pytest.raises(ValueError, match="exactly one"):
        peers.run_peer("splishsplash-wcsph", scene)
    with pytest.raises(ValueError, match="threads"):
        peers.run_peer("splishsplash-wcsph", scene, steps=2, threads=0)


@pytest.fixture(scope="module")
def installed():
    ok, why = peers.availability("splishsplash-wcsph")
    if not ok:
        pytest.skip(f"peer unavailable: {why}")


@pytest.mark.parametrize("peer", ["splishsplash-wcsph", "splishsplash-dfsph"])
def test_a_real_run_reads_back_our_particles(installed, peer):
    scene = make_scene("hydrostatic", 125, **HYDRO_FOOT)
    run = peers.run_peer(peer, scene, steps=4, threads=1, export_fps=1e9)
    assert run.n == scene.n and run.steps == 4 and run.version == ss.PINNED
    assert run.dt_mean == pytest.approx(scene.dt) and run.ms_per_step > 0
    assert len(run.frames) >= 2
    x0, _ = scene.initial_state()
    x = run.final.x.astype(np.float64)
    # in our particle order: 4 steps of 5 ms move nobody more than a tenth of a spacing
    assert np.abs(x - x0).max() < 0.1 * scene.spacing
    assert np.all(np.isfinite(run.final.v)) and np.all(run.final.rho > 0)
    assert np.all(np.isfinite(run.final.p))  # a fixed step: DFSPH's pressure too
    if peer.endswith("wcsph"):
        assert np.all(run.final.p >= 0)  # their WCSPH clamps the density at rho0
    assert 5 < run.neighbours_mean() < 40


@pytest.mark.parametrize("peer", ["splishsplash-wcsph", "splishsplash-dfsph"])
def test_a_real_test2_run_streams_its_frames_and_the_obstacle_holds(installed, peer):
    scene = make_scene("spheric-test2", dx=0.08)
    ((lo, hi),) = ss.obstacle_boxes(scene)
    seen = []

    def on_frame(t, state):
        x = state.x.astype(np.float64)
        inside = np.all((x > np.array(lo)) & (x < np.array(hi)), axis=1)
        seen.append((t, int(inside.sum()), float(x[:, 0].min()), bool(np.isfinite(state.p).all())))

    run = peers.run_peer(peer, scene, t_end=0.8, export_fps=100.0, threads=1, fixed_step=True, on_frame=on_frame)
    times = [t for t, *_ in seen]
    assert len(seen) >= 80 and times == sorted(times) and times[-1] == run.t_sim
    assert len(run.frames) == 1  # streamed: only the last kept
    # the surge (from the column at x > 1.99 m) passes the box (x = 0.66-0.82 m) by 0.8 s
    # and no particle enters its mesh
    assert seen[0][2] > 1.9 and seen[-1][2] < scene.obstacles[0][0][0]
    assert all(n == 0 for _, n, _, _ in seen)
    assert all(ok for *_, ok in seen)  # a fixed step: a pressure in every frame, DFSPH's too


def test_our_best_driver_meets_the_peers_without_its_skin():
    from benchmarks.common import OUR_BEST_CPU, PEER_SCENE, PEER_SKIN_H
    from sph_core.bench.protocol import BEST_CONFIG, best_scene

    best = best_scene(OUR_BEST_CPU, 1000, **PEER_SCENE)
    assert best.skin == pytest.approx(BEST_CONFIG[OUR_BEST_CPU]["skin_h"] * best.h) and best.skin > 0
    peer = best_scene(OUR_BEST_CPU, 1000, skin_h=PEER_SKIN_H, **PEER_SCENE)
    assert peer.skin == 0.0 and peer.hash == best.hash == "linear" and peer.dt == PEER_SCENE["dt"]
