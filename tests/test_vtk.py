"""`sphbench run --vtk DIR`: a ParaView time series (run.pvd + one .vtu per saved frame)
that holds exactly the run's saved states, written whole or not at all."""

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sph_core import vtkio
from sph_core.cli import main

RUN = ["run", "--driver", "numba-serial", "--n", "64", "--seed", "1"]


def run(tmp_path, *extra, out="run.npz"):
    return main([*RUN, *extra, "--out", str(tmp_path / out)])


def leftovers(folder):
    """Hidden temporary files or folders that a write left behind."""
    return [n for n in os.listdir(folder) if n.startswith(".")]


def test_a_series_holds_every_saved_frame(tmp_path, capsys):
    vtk = tmp_path / "series"
    assert run(tmp_path, "--steps", "6", "--save-every", "2", "--vtk", str(vtk)) == 0
    assert f"wrote {vtk} (run.pvd and 4 .vtu frames)" in capsys.readouterr().out
    with np.load(tmp_path / "run.npz") as f:
        saved = {k: f[k] for k in ("t", "x", "v", "rho", "p")}
    # the .pvd: a Collection naming every frame file, with its simulated time
    pvd = vtk / "run.pvd"
    assert pvd.read_text().startswith(vtkio.MARKER)
    root = ET.parse(pvd).getroot()
    assert root.get("type") == "Collection"
    frames = vtkio.read_pvd(str(pvd))
    assert [os.path.basename(f) for _, f in frames] == [f"frame_000{i}.vtu" for i in range(4)]
    assert sorted(os.listdir(vtk)) == sorted(["run.pvd", *(os.path.basename(f) for _, f in frames)])
    np.testing.assert_array_equal([t for t, _ in frames], saved["t"])
    for i, (t, path) in enumerate(frames):
        head = open(path, "rb").read(200)
        assert head.startswith(b'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid"')
        frame = vtkio.read_vtu(path)
        assert frame["n_points"] == 64 and frame["points"].shape == (64, 3)
        # the run's saved state, bit for bit, in its precision (f32)
        assert frame["density"].dtype == saved["rho"].dtype == np.float32
        np.testing.assert_array_equal(frame["density"], saved["rho"][i])
        np.testing.assert_array_equal(frame["pressure"], saved["p"][i])
        np.testing.assert_array_equal(frame["points"], saved["x"][i])
        np.testing.assert_array_equal(frame["velocity"], saved["v"][i])
        np.testing.assert_array_equal(frame["kind"], np.zeros(64))  # all fluid: no walls yet
        assert frame["TimeValue"][0] == t
    assert not leftovers(tmp_path)


def test_without_save_every_the_series_is_the_final_state(tmp_path):
    vtk = tmp_path / "final"
    assert run(tmp_path, "--steps", "3", "--vtk", str(vtk)) == 0
    with np.load(tmp_path / "run.npz") as f:
        rho, t = f["rho"], float(f["t"])
    ((time, path),) = vtkio.read_pvd(str(vtk / "run.pvd"))
    assert time == t > 0
    np.testing.assert_array_equal(vtkio.read_vtu(path)["density"], rho)


def test_a_rerun_replaces_its_own_series_whole(tmp_path):
    vtk = tmp_path / "series"
    assert run(tmp_path, "--steps", "4", "--save-every", "1", "--vtk", str(vtk)) == 0
    assert len(os.listdir(vtk)) == 1 + 5
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 0
    assert sorted(os.listdir(vtk)) == ["frame_0000.vtu", "run.pvd"]  # no stale frames
    assert not leftovers(tmp_path)


def test_a_folder_of_other_files_is_refused_in_one_line(tmp_path, capsys):
    vtk = tmp_path / "mine"
    vtk.mkdir()
    (vtk / "notes.txt").write_text("keep me")
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sphbench: error: --vtk ")
    assert "holds files but no run.pvd of this tool" in err
    assert os.listdir(vtk) == ["notes.txt"] and not (tmp_path / "run.npz").exists()
    # a run.pvd some other tool wrote is not ours either
    (vtk / "run.pvd").write_text('<?xml version="1.0"?>\n<VTKFile type="Collection"/>')
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 2
    assert sorted(os.listdir(vtk)) == ["notes.txt", "run.pvd"]


@pytest.mark.parametrize(
    "where,needle",
    [
        ("a-file", "--vtk is a file, not a folder"),
        ("missing/series", "--vtk: the folder it goes in does not exist"),
        ("series/run.npz", "lies in the --vtk folder"),
    ],
)
def test_bad_vtk_folders_are_one_line_and_exit_2(tmp_path, capsys, where, needle):
    (tmp_path / "a-file").write_text("x")
    if where.endswith(".npz"):  # --out inside the folder that is replaced whole
        (tmp_path / "series").mkdir()
        code = main([*RUN, "--steps", "1", "--vtk", str(tmp_path / "series"), "--out", str(tmp_path / where)])
    else:
        code = run(tmp_path, "--steps", "1", "--vtk", str(tmp_path / where))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and needle in err, err
    assert sorted(os.listdir(tmp_path)) == ["a-file"] + (["series"] if where.endswith(".npz") else [])
    assert not (tmp_path / "series").exists() or os.listdir(tmp_path / "series") == []


@pytest.mark.parametrize("failure", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_write_leaves_nothing_half_written(tmp_path, monkeypatch, capsys, failure):
    vtk = tmp_path / "series"
    assert run(tmp_path, "--steps", "2", "--save-every", "1", "--vtk", str(vtk)) == 0
    before = {n: (vtk / n).read_bytes() for n in os.listdir(vtk)}
    npz = (tmp_path / "run.npz").read_bytes()
    real, calls = vtkio.write_frame, []

    def fail_on_the_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise failure
        return real(*args, **kwargs)

    monkeypatch.setattr(vtkio, "write_frame", fail_on_the_third)
    code = run(tmp_path, "--steps", "4", "--save-every", "1", "--vtk", str(vtk))
    err = capsys.readouterr().err
    assert code == (2 if isinstance(failure, OSError) else 130)
    assert err.count("\n") == 1 and "nothing written" in err
    # the earlier series and .npz as they were, no temporary folder or file left
    assert {n: (vtk / n).read_bytes() for n in os.listdir(vtk)} == before
    assert (tmp_path / "run.npz").read_bytes() == npz
    assert not leftovers(tmp_path)


def test_a_file_put_into_an_earlier_series_is_never_deleted(tmp_path, capsys):
    vtk = tmp_path / "vtkA"
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 0
    (vtk / "mynotes.txt").write_text("keep me")
    (vtk / "extra").mkdir()  # a folder, even under a name a frame could have, is not ours
    npz = (tmp_path / "run.npz").read_bytes()
    capsys.readouterr()
    assert run(tmp_path, "--steps", "3", "--vtk", str(vtk)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did not write (extra, mynotes.txt)" in err, err
    assert (vtk / "mynotes.txt").read_text() == "keep me"
    assert sorted(os.listdir(vtk)) == ["extra", "frame_0000.vtu", "mynotes.txt", "run.pvd"]
    assert (tmp_path / "run.npz").read_bytes() == npz  # nothing written
    (vtk / "mynotes.txt").unlink()
    (vtk / "extra").rmdir()
    assert run(tmp_path, "--steps", "3", "--vtk", str(vtk)) == 0  # its own series alone: replaced


def test_a_series_folder_that_cannot_be_moved_fails_before_the_npz_is_written(tmp_path, monkeypatch, capsys):
    """A mount point or an immutable folder (EBUSY, EPERM on its rename): exit 2 and
    nothing written, the .npz included, the old series as it was."""
    vtk = tmp_path / "series"
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 0
    (tmp_path / "run.npz").unlink()
    before = {n: (vtk / n).read_bytes() for n in os.listdir(vtk)}
    real = os.rename

    def busy(src, dst, *a, **kw):
        if os.path.abspath(src) == str(vtk):
            raise OSError(16, "Device or resource busy", str(vtk))
        return real(src, dst, *a, **kw)

    monkeypatch.setattr(os, "rename", busy)
    capsys.readouterr()
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Device or resource busy" in err and "nothing written" in err, err
    assert not (tmp_path / "run.npz").exists()
    assert {n: (vtk / n).read_bytes() for n in os.listdir(vtk)} == before
    assert not leftovers(tmp_path)


def test_a_mount_point_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    vtk = tmp_path / "mnt"
    vtk.mkdir()
    monkeypatch.setattr(os.path, "ismount", lambda p: os.fspath(p) == str(vtk))
    assert run(tmp_path, "--steps", "2", "--vtk", str(vtk)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a mount point" in err, err
    assert not (tmp_path / "run.npz").exists()
