"""What ran: CPU, cores, RAM, OS, GPU, versions, Numba threading - recorded with every result."""
from __future__ import annotations

import functools
import os
import platform
import shutil
import subprocess
import sys
from importlib import metadata

PACKAGES = ("numpy", "numba", "llvmlite", "taichi", "scipy", "pandas", "asv", "asv_runner")


def _version(pkg: str) -> str | None:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def cpu_model() -> str:
    try:
        import cpuinfo

        info = cpuinfo.get_cpu_info()
        return info.get("brand_raw") or platform.processor() or "unknown"
    except Exception:  # py-cpuinfo can fail on exotic platforms: fall back
        return platform.processor() or "unknown"


@functools.lru_cache(maxsize=1)
def gpus() -> list[dict]:
    """NVIDIA GPUs from ``nvidia-smi`` (name, memory, driver), or [] where there is none."""
    exe = shutil.which("nvidia-smi")
    if not exe:
        return []
    try:
        out = subprocess.run(
            [exe, "--query-gpu=name,memory.total,driver_version", "--format=csv,noheader"],
            capture_output=True, text=True, timeout=20, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    rows = []
    for line in out.strip().splitlines():
        parts = [p.strip() for p in line.split(",")]
        if len(parts) == 3:
            rows.append({"name": parts[0], "memory": parts[1], "driver_version": parts[2]})
    return rows


def numba_threads() -> dict:
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # decided on first parallel call
        layer = None
    return {"threads": numba.get_num_threads(), "threading_layer": layer,
            "NUMBA_NUM_THREADS": numba.config.NUMBA_NUM_THREADS}


def taichi_backends() -> dict:
    """Which Taichi GPU backends start here and on what (each probed in a subprocess):
    per arch ``starts``, ``reason``, ``device`` (the probed record of the
    device Taichi picked), ``label`` and ``is_gpu`` (see :mod:`sph_core.devices`)."""
    from . import devices

    return {arch: devices.taichi_backend(arch) for arch in ("cuda", "vulkan", "metal")}


def record(probe_taichi: bool = False) -> dict:
    """The hardware and software record (JSON-serialisable).

    Lists the Vulkan and CUDA devices the loaders report (a subprocess, once per
    process); ``probe_taichi`` adds which Taichi GPU backends start here and on which
    device (slow: a subprocess per backend).
    """
    import psutil

    from . import devices

    rec = {
        "cpu": cpu_model(),
        "cores_physical": psutil.cpu_count(logical=False),
        "cores_logical": psutil.cpu_count(logical=True),
        "ram_gib": round(psutil.virtual_memory().total / 2**30, 2),
        "os": platform.platform(),
        "machine": platform.machine(),
        "hostname": platform.node(),
        "python": sys.version.split()[0],
        "packages": {p: _version(p) for p in PACKAGES},
        "numba": numba_threads(),
        "gpus": gpus(),
        "vulkan_devices": devices.vulkan_devices(),
        "cuda_devices": devices.cuda_devices(),
        "env": {k: os.environ[k] for k in sorted(os.environ)
                if k.startswith(("NUMBA_", "OMP_", "TI_", "SPHBENCH_"))},
    }
    if probe_taichi:
        rec["taichi_backends"] = taichi_backends()
    return rec
