"""One real benchmark through asv's runner on a tiny configuration: the suite must not rot.

Uses asv's ``existing`` environment (this interpreter, where sphbench is
installed) so no virtualenv is built; results go to a temporary folder and the
machine file to a temporary HOME.
"""

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # runs asv itself

ROOT = Path(__file__).resolve().parents[1]
ASV = shutil.which("asv", path=os.path.dirname(sys.executable)) or shutil.which("asv")


def _git_head():
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


@pytest.mark.skipif(ASV is None, reason="asv is not installed")
def test_asv_run_stores_samples_and_hardware_record(tmp_path):
    head = _git_head()
    if head is None:
        pytest.skip("not a git checkout: asv needs the repository")
    conf = {
        "version": 1,
        "project": "sphbench",
        "repo": str(ROOT),
        "branches": ["main"],
        "environment_type": "existing",
        "benchmark_dir": str(ROOT / "benchmarks"),
        "results_dir": str(tmp_path / "results"),
        "html_dir": str(tmp_path / "html"),
        "env_dir": str(tmp_path / "env"),
        "default_benchmark_timeout": 600,
    }
    (tmp_path / "asv.conf.json").write_text(json.dumps(conf))
    from sph_core.sim.drivers import numba_build

    # the temporary HOME would also move the project's Numba cache (~/.cache/sphbench):
    # the benchmark gets the session's, and loads the kernels other tests compiled
    cache = os.path.dirname(numba_build._cache_dir())
    env = {
        **os.environ,
        "HOME": str(tmp_path),
        "NUMBA_CACHE_DIR": cache,
        "SPHBENCH_N": "300",
        "SPHBENCH_STEPS": "12",
        "SPHBENCH_WARMUP": "2",
        "SPHBENCH_DRIVERS": "numba-parallel,numba-serial",
        "SPHBENCH_MACHINE": "ci-machine",
        "SPHBENCH_COMMIT": head,
        "SPHBENCH_RESULTS_DIR": str(tmp_path / "results"),
    }
    env.pop("PYTHONPATH", None)
    subprocess.run(
        [sys.executable, "-m", "benchmarks.common", "ci-machine"],
        cwd=tmp_path,
        # the asv glue is the benchmark folder's, not the installed package's
        env={**env, "PYTHONPATH": str(ROOT), "PATH": os.path.dirname(ASV) + os.pathsep + env["PATH"]},
        check=True,
        capture_output=True,
        timeout=300,
    )
    proc = subprocess.run(
        [
            ASV,
            "run",
            "--machine",
            "ci-machine",
            "-E",
            f"existing:{sys.executable}",
            "--set-commit-hash",
            head,
            "--record-samples",
            "--bench",
            r"Protocol\.track_(step_time|protocol_steps|rho_max_deviation)",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]

    machine_dir = tmp_path / "results" / "ci-machine"
    machine = json.loads((machine_dir / "machine.json").read_text())
    for key in ("gpu", "gpu_driver", "taichi_arch", "vulkan_devices", "numba_threading_layer", "cpu_model"):
        assert key in machine, key
    files = [p for p in machine_dir.glob("*.json") if p.name != "machine.json"]
    assert len(files) == 1
    text = files[0].read_text().replace("NaN", "null")  # asv writes bare NaN
    data = json.loads(text)
    cols = data["result_columns"]
    res = data["results"]["bench_protocol.Protocol.track_step_time"]
    row = dict(zip(cols, res))
    params = [[ast.literal_eval(v) for v in p] for p in row["params"]]
    assert params == [["numba-parallel", "numba-serial"], [300]]
    samples = row["samples"]
    assert len(samples) == 2 and all(len(s) == 10 for s in samples)  # 12 steps - 2 dropped
    assert all(0 < t < 10 for s in samples for t in s)
    steps = dict(zip(cols, data["results"]["bench_protocol.Protocol.track_protocol_steps"]))
    assert steps["result"] == [12, 12]
    assert data["params"]["taichi_arch"] == machine["taichi_arch"]

    # the full record of each protocol run sits next to the results
    records = sorted((machine_dir / "sphbench-records").glob("*.record"))
    assert len(records) == 2
    rec = json.loads(records[0].read_text())
    assert rec["settings"]["full_protocol"] is False and rec["settings"]["steps"] == 12
    assert rec["hardware"]["cores_logical"] >= 1 and rec["driver_info"]["driver"] in ("numba-parallel", "numba-serial")
    assert len(rec["samples_ms"]) == 10
    assert rec["samples_ms"] == pytest.approx(
        [t * 1e3 for t in samples[["numba-parallel", "numba-serial"].index(rec["driver"])]]
    )
