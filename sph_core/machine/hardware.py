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
            capture_output=True,
            text=True,
            timeout=20,
            check=True,
        ).stdout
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
    return {
        "threads": numba.get_num_threads(),
        "threading_layer": layer,
        "NUMBA_NUM_THREADS": numba.config.NUMBA_NUM_THREADS,
    }


def taichi_backends() -> dict:
    """Which Taichi GPU backends start here and on what (each probed in a subprocess):
    per arch ``starts``, ``reason``, ``device`` (the probed record of the
    device Taichi picked), ``label`` and ``is_gpu`` (see :mod:`sph_core.machine.devices`)."""
    from sph_core.machine import devices

    return {arch: devices.taichi_backend(arch) for arch in ("cuda", "vulkan", "metal")}


def record(probe_taichi: bool = False) -> dict:
    """The hardware and software record (JSON-serialisable).

    Lists the Vulkan and CUDA devices the loaders report (a subprocess, once per
    process); ``probe_taichi`` adds which Taichi GPU backends start here and on which
    device (slow: a subprocess per backend).
    """
    import psutil

    from sph_core.machine import devices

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
        "env": {k: os.environ[k] for k in sorted(os.environ) if k.startswith(("NUMBA_", "OMP_", "TI_", "SPHBENCH_"))},
    }
    if probe_taichi:
        rec["taichi_backends"] = taichi_backends()
    return rec


# ------------------------------------------------------------------ machine identity
# What tells one machine from another: results stored under one machine name must come
# from one machine. RAM totals drift a little between probes (kernel reservations,
# ballooning), so they match within RAM_TOLERANCE.
RAM_TOLERANCE = 0.05
IDENTITY_FIELDS = {"cpu": "CPU model", "cores": "core count", "ram_gib": "RAM", "gpu": "GPU"}


def _int(value) -> int | None:
    try:
        return int(str(value).strip())
    except (TypeError, ValueError):
        return None


def _number(value) -> float | None:
    try:
        out = float(str(value).strip())
    except (TypeError, ValueError):
        return None
    return out if out == out and out > 0 else None  # not NaN, positive


def cpu_key(name) -> str:
    """A CPU model as compared: trademark signs, spacing and case ignored."""
    text = str(name).replace("(R)", " ").replace("(r)", " ").replace("(TM)", " ").replace("(tm)", " ")
    return " ".join(text.split()).casefold()


def _gpu_key(names) -> tuple:
    parts = [" ".join(p.split()).casefold() for p in str(names).split(";")]
    return tuple(sorted(p for p in parts if p and p != "none"))


def identity(rec: dict) -> dict:
    """The identity in a hardware record (:func:`record`): CPU model, logical cores,
    RAM in GiB, GPU names (``"none"``); None where the record lacks one."""
    gpus = rec.get("gpus")
    gpu = None
    if isinstance(gpus, list):
        gpu = "; ".join(str(g.get("name", "?")) if isinstance(g, dict) else str(g) for g in gpus) or "none"
    return {
        "cpu": str(rec["cpu"]) if rec.get("cpu") else None,
        "cores": _int(rec.get("cores_logical")),
        "ram_gib": _number(rec.get("ram_gib")),
        "gpu": gpu,
    }


def machine_identity(entry: dict) -> dict:
    """The same from an asv machine entry (``machine.json``, ``~/.asv-machine.json``):
    ``cpu_model`` (sphbench's) or else ``cpu`` (asv's), ``num_cpu``, ``ram`` (bytes),
    ``gpu`` (sphbench's)."""
    ram = _number(entry.get("ram"))
    cpu = entry.get("cpu_model") or entry.get("cpu")
    return {
        "cpu": str(cpu) if cpu else None,
        "cores": _int(entry.get("num_cpu")),
        "ram_gib": ram / 2**30 if ram else None,
        "gpu": str(entry["gpu"]) if entry.get("gpu") else None,
    }


def current_identity() -> dict:
    """This machine's identity (as :func:`identity`), without :func:`record`'s device probes."""
    import psutil

    return {
        "cpu": cpu_model(),
        "cores": psutil.cpu_count(logical=True),
        "ram_gib": psutil.virtual_memory().total / 2**30,
        "gpu": "; ".join(g["name"] for g in gpus()) or "none",
    }


def identity_differences(a: dict, b: dict, fields=tuple(IDENTITY_FIELDS)) -> list[str]:
    """The fields (of ``fields``) in which two identities differ, each compared only where
    both know it: the CPU model up to :func:`cpu_key`, RAM within :data:`RAM_TOLERANCE`,
    the GPUs as a set of names."""
    out = []
    for f in fields:
        x, y = a.get(f), b.get(f)
        if x is None or y is None:
            continue
        if f == "cpu":
            same = cpu_key(x) == cpu_key(y)
        elif f == "ram_gib":
            same = abs(x - y) <= RAM_TOLERANCE * max(x, y)
        elif f == "gpu":
            same = _gpu_key(x) == _gpu_key(y)
        else:
            same = x == y
        if not same:
            out.append(f)
    return out


def describe(ident: dict) -> str:
    """An identity in words: ``Intel(R) Xeon(R) Processor, 2 cores, 23.6 GiB RAM, GPU none``
    (what is known of it)."""
    parts = [ident.get("cpu") or "CPU not recorded"]
    if ident.get("cores") is not None:
        parts.append(f"{ident['cores']} cores")
    if ident.get("ram_gib") is not None:
        parts.append(f"{ident['ram_gib']:.1f} GiB RAM")
    if ident.get("gpu") is not None:
        parts.append(f"GPU {ident['gpu']}")
    return ", ".join(parts)
