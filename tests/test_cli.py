"""The command line: outputs with their records, and one-line errors for bad input."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sph_core.cli import main
from sph_core.sim import reference, scenes
from sph_core.sim.scene import Scene


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "sph_core", *args], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def test_run_saves_state_with_scene_and_driver(tmp_path):
    out = tmp_path / "final.npz"
    assert (
        main(
            [
                "run",
                "--driver",
                "numba-serial",
                "--n",
                "300",
                "--steps",
                "20",
                "--seed",
                "3",
                "--precision",
                "f64",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    with np.load(out) as f:
        assert f["x"].shape == (300, 3) and f["v"].shape == (300, 3)
        assert f["rho"].shape == (300,) and f["p"].shape == (300,)
        scene = Scene.from_json(str(f["scene"]))
        info = json.loads(str(f["driver"]))
        x, rho = f["x"], f["rho"]
    assert scene.n == 300 and scene.seed == 3 and scene.precision == "f64"
    assert scene.boundary == "collide"  # the thesis cube's walls
    assert info["driver"] == "numba-serial"
    # rho and p are those of the saved positions
    rho_ref, _ = reference.density(x, scene)
    np.testing.assert_allclose(rho, rho_ref, rtol=1e-9)


def test_bench_json_has_protocol_fields():
    code, out, err = run_cli(
        "bench", "--driver", "numba-parallel", "--n", "500", "--steps", "30", "--warmup", "5", "--json", "--samples"
    )
    assert code == 0, err
    d = json.loads(out)
    for key in (
        "driver",
        "n",
        "steps",
        "warmup",
        "mean_ms",
        "min_ms",
        "max_ms",
        "median_ms",
        "neighbours_mean",
        "diverged",
        "hardware",
        "scene",
        "driver_info",
        "stages_ms",
    ):
        assert key in d
    assert d["steps"] == 30 and d["warmup"] == 5 and len(d["samples_ms"]) == 25
    assert d["min_ms"] <= d["median_ms"] <= d["max_ms"] and d["diverged"] is False
    assert d["hardware"]["cores_logical"] >= 1 and d["driver_info"]["threads"] >= 1


@pytest.mark.parametrize(
    "args,needle",
    [
        (["run", "--driver", "cuda-magic", "--n", "10", "--steps", "1", "--out", "OUT"], "--driver"),
        (
            ["run", "--driver", "numba-serial", "--scene", "pond", "--n", "10", "--steps", "1", "--out", "OUT"],
            "--scene",
        ),
        (["run", "--driver", "numba-serial", "--n", "0", "--steps", "1", "--out", "OUT"], "--n"),
        (["run", "--driver", "numba-serial", "--n", "-5", "--steps", "1", "--out", "OUT"], "--n"),
        (["run", "--driver", "numba-serial", "--n", "10", "--steps", "1", "--dt", "0", "--out", "OUT"], "--dt"),
        (["run", "--driver", "numba-serial", "--n", "10", "--steps", "1", "--dt", "-1", "--out", "OUT"], "--dt"),
        (
            ["run", "--driver", "numba-serial", "--n", "10", "--steps", "1", "--out", "/nonexistent-dir/x.npz"],
            "does not exist",
        ),
        (["run", "--driver", "numba-serial", "--n", "10", "--steps", "1", "--out", "OUT.txt"], ".npz"),
        (["bench", "--driver", "numba-serial", "--n", "10", "--steps", "10", "--warmup", "10"], "warmup"),
        (
            [
                "run",
                "--driver",
                "numba-serial",
                "--scene",
                "hydrostatic",
                "--n",
                "8",
                "--steps",
                "1",
                "--boundary",
                "mirror",
                "--out",
                "OUT",
            ],
            "at least 2 h",
        ),
        # the tank's default (h = 3 spacings) needs 6 particles across: 125 is 5
        (
            ["run", "--driver", "numba-serial", "--scene", "hydrostatic", "--n", "125", "--steps", "1", "--out", "OUT"],
            "'mirror-hydrostatic' needs a box at least 2 h",
        ),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(tmp_path, args, needle):
    args = [a.replace("OUT", str(tmp_path / "o.npz")) if a.startswith("OUT") else a for a in args]
    code, out, err = run_cli(*args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0]
    assert os.listdir(tmp_path) == []  # nothing partially written


def test_unwritable_out_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        code, _, err = run_cli(
            "run", "--driver", "numba-serial", "--n", "10", "--steps", "1", "--out", str(ro / "x.npz")
        )
        assert code == 2 and "not writable" in err
    finally:
        ro.chmod(0o700)


def test_drivers_and_info_commands():
    code, out, _ = run_cli("drivers", "--json")
    assert code == 0
    rows = {r["driver"]: r for r in json.loads(out)}
    assert rows["numba-serial"]["available"] and rows["numba-parallel"]["available"]
    code, out, _ = run_cli("info")
    info = json.loads(out)
    assert code == 0 and info["packages"]["numba"] and "threads" in info["numba"]


@pytest.mark.slow
def test_run_takes_the_wall_model(tmp_path):
    out = tmp_path / "tank.npz"
    # the tank's default walls are mirror walls; the Müller kernel makes it the thesis model
    # with the tank's geometry, whose kernels other tests compile
    assert (
        main(
            [
                "run",
                "--driver",
                "numba-parallel",
                "--scene",
                "hydrostatic",
                "--n",
                "1000",
                "--boundary",
                "collide",
                "--kernel",
                "muller",
                "--steps",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    with np.load(out) as f:
        scene = Scene.from_json(str(f["scene"]))
    assert scene.boundary == "collide" and scene.name == "hydrostatic"
    assert scenes.hydrostatic().boundary != "collide"


@pytest.mark.slow
def test_drivers_and_run_label_a_software_vulkan_device(tmp_path):
    from sph_core.machine import devices

    b = devices.taichi_backend("vulkan")
    code, out, _ = run_cli("drivers", "--json", "--arch", "vulkan")
    assert code == 0
    row = {r["driver"]: r for r in json.loads(out)}["taichi"]
    agree = f"this process's probe: {b['reason']!r}; the CLI's: {row['reason']!r}"
    if not b["starts"]:
        assert not row["available"] and "no Vulkan device" in row["reason"], agree
        pytest.skip(f"no Vulkan device here ({b['reason']}): the rest needs one")
    assert row["available"] and row["reason"].startswith(f"available on {b['label']}"), agree
    assert row["reason"].endswith("not a GPU") is (not b["is_gpu"])
    code, out, _ = run_cli("drivers", "--json")
    auto = {r["driver"]: r for r in json.loads(out)}["taichi"]["reason"]
    assert ("taichi/x64" in auto) is (not b["is_gpu"])  # auto takes Vulkan only on a GPU
    npz = tmp_path / "vk.npz"
    code, out, err = run_cli(
        "run", "--driver", "taichi", "--arch", "vulkan", "--n", "200", "--steps", "2", "--out", str(npz)
    )
    assert code == 0, err
    assert f"on {b['label']}" in out
    with np.load(npz) as f:
        info = json.loads(str(f["driver"]))
    assert info["arch"] == b["label"] and info["is_gpu"] is b["is_gpu"]
    assert info["device"] == b["device"]["name"] and info["device_type"] == b["device"]["type"]
