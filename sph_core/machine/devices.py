"""What each Taichi GPU backend would run on, and honest labels for it.

* :func:`vulkan_devices`: the Vulkan physical devices the loader reports (name,
  type: discrete / integrated / virtual / cpu / other, driver, API version),
  read through ``libvulkan`` with ctypes (``vkCreateInstance``,
  ``vkEnumeratePhysicalDevices``, ``vkGetPhysicalDeviceProperties[2]``);
* :func:`cuda_devices`: the CUDA devices the driver reports (``libcuda``:
  ``cuDeviceGetName``, ``cuDeviceTotalMem``);
* :func:`taichi_backend`: whether Taichi starts on an arch here and, for
  Vulkan, the device it picked (its own log line ``Vulkan Device "<name>"``),
  joined with the probed record of that device;
* :func:`arch_label`: the label of a run from the arch Taichi used and the
  device record: ``taichi/cuda``, ``taichi/vulkan``, ``taichi/x64``, or
  ``taichi/vulkan (software: <device name>)`` with ``is_gpu`` False for a
  Vulkan device of type cpu (Mesa's lavapipe/llvmpipe, SwiftShader).

Every probe runs in a subprocess (a broken driver can crash the process that
loads it; ``ti.init(arch=ti.gpu)`` segfaults without a GPU), once per process.
This module imports neither Taichi nor the drivers: the drivers and the
hardware record depend on it, never the other way round.  The probes of a
machine run one at a time (a lock file in the temp folder).  Run as a script
(``python devices.py``) it prints the device probe as JSON.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import json
import os
import re
import subprocess
import sys
import tempfile

# VkPhysicalDeviceType
VK_DEVICE_TYPES = {0: "other", 1: "integrated", 2: "discrete", 3: "virtual", 4: "cpu"}
SOFTWARE_TYPES = frozenset({"cpu"})
CPU_ARCHES = ("x64", "arm64")
PROBE_TIMEOUT_S = 60


# ----------------------------------------------------------------------------
# Vulkan through the loader (ctypes); only called inside the probe subprocess
# ----------------------------------------------------------------------------
def _load(names):
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError:
            pass
    raise OSError(f"none of {', '.join(names)} could be loaded")


class _AppInfo(ctypes.Structure):
    _fields_ = [
        ("sType", ctypes.c_uint32),
        ("pNext", ctypes.c_void_p),
        ("pApplicationName", ctypes.c_char_p),
        ("applicationVersion", ctypes.c_uint32),
        ("pEngineName", ctypes.c_char_p),
        ("engineVersion", ctypes.c_uint32),
        ("apiVersion", ctypes.c_uint32),
    ]


class _InstanceInfo(ctypes.Structure):
    _fields_ = [
        ("sType", ctypes.c_uint32),
        ("pNext", ctypes.c_void_p),
        ("flags", ctypes.c_uint32),
        ("pApplicationInfo", ctypes.POINTER(_AppInfo)),
        ("enabledLayerCount", ctypes.c_uint32),
        ("ppEnabledLayerNames", ctypes.c_void_p),
        ("enabledExtensionCount", ctypes.c_uint32),
        ("ppEnabledExtensionNames", ctypes.c_void_p),
    ]


class _PropsHead(ctypes.Structure):
    """The leading fields of VkPhysicalDeviceProperties (the rest is read into padding)."""

    _fields_ = [
        ("apiVersion", ctypes.c_uint32),
        ("driverVersion", ctypes.c_uint32),
        ("vendorID", ctypes.c_uint32),
        ("deviceID", ctypes.c_uint32),
        ("deviceType", ctypes.c_uint32),
        ("deviceName", ctypes.c_char * 256),
    ]


class _Props(ctypes.Structure):
    # sizeof(VkPhysicalDeviceProperties) is 824 on 64-bit platforms: room to spare
    _fields_ = [("head", _PropsHead), ("_rest", ctypes.c_uint64 * 256)]


class _DriverProps(ctypes.Structure):  # VkPhysicalDeviceDriverProperties (Vulkan 1.2)
    _fields_ = [
        ("sType", ctypes.c_uint32),
        ("pNext", ctypes.c_void_p),
        ("driverID", ctypes.c_uint32),
        ("driverName", ctypes.c_char * 256),
        ("driverInfo", ctypes.c_char * 256),
        ("conformanceVersion", ctypes.c_uint8 * 4),
    ]


class _Props2(ctypes.Structure):  # VkPhysicalDeviceProperties2
    _fields_ = [("sType", ctypes.c_uint32), ("pNext", ctypes.c_void_p), ("properties", _Props)]


_VK_STRUCTURE_TYPE_APPLICATION_INFO = 0
_VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO = 1
_VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2 = 1000059001
_VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES = 1000196000
_VK_ERROR_INCOMPATIBLE_DRIVER = -9
_VK_RESULTS = {
    -1: "VK_ERROR_OUT_OF_HOST_MEMORY",
    -3: "VK_ERROR_INITIALIZATION_FAILED",
    -7: "VK_ERROR_EXTENSION_NOT_PRESENT",
    -9: "VK_ERROR_INCOMPATIBLE_DRIVER: no Vulkan driver (ICD) found",
}


def _vk_version(v: int) -> str:
    return f"{(v >> 22) & 0x7F}.{(v >> 12) & 0x3FF}.{v & 0xFFF}"


def _make_version(major, minor):
    return (major << 22) | (minor << 12)


def _enumerate_vulkan() -> list[dict]:
    """Physical devices in the loader's order (the index is Taichi's TI_VISIBLE_DEVICE)."""
    vk = _load(["libvulkan.so.1", "libvulkan.so", "libvulkan.1.dylib", "vulkan-1.dll"])
    vk.vkCreateInstance.restype = ctypes.c_int32
    vk.vkCreateInstance.argtypes = [ctypes.POINTER(_InstanceInfo), ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)]
    vk.vkEnumeratePhysicalDevices.restype = ctypes.c_int32
    vk.vkEnumeratePhysicalDevices.argtypes = [
        ctypes.c_void_p,
        ctypes.POINTER(ctypes.c_uint32),
        ctypes.POINTER(ctypes.c_void_p),
    ]
    vk.vkGetPhysicalDeviceProperties.restype = None
    vk.vkGetPhysicalDeviceProperties.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Props)]
    vk.vkGetInstanceProcAddr.restype = ctypes.c_void_p
    vk.vkGetInstanceProcAddr.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
    vk.vkDestroyInstance.restype = None
    vk.vkDestroyInstance.argtypes = [ctypes.c_void_p, ctypes.c_void_p]

    instance = ctypes.c_void_p()
    app = _AppInfo(
        _VK_STRUCTURE_TYPE_APPLICATION_INFO, None, b"sphbench device probe", 1, b"sphbench", 1, _make_version(1, 2)
    )
    info = _InstanceInfo(_VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO, None, 0, ctypes.pointer(app), 0, None, 0, None)
    res = vk.vkCreateInstance(ctypes.byref(info), None, ctypes.byref(instance))
    if res == _VK_ERROR_INCOMPATIBLE_DRIVER:  # a Vulkan 1.0 loader: ask for 1.0
        app.apiVersion = _make_version(1, 0)
        res = vk.vkCreateInstance(ctypes.byref(info), None, ctypes.byref(instance))
    if res != 0:
        raise RuntimeError(f"vkCreateInstance failed ({res}, {_VK_RESULTS.get(res, 'VkResult')})")
    try:
        count = ctypes.c_uint32(0)
        res = vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), None)
        if res != 0:
            raise RuntimeError(f"vkEnumeratePhysicalDevices failed (VkResult {res})")
        handles = (ctypes.c_void_p * max(count.value, 1))()
        res = vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), handles)
        if res not in (0, 5):  # VK_INCOMPLETE (5): a device appeared in between
            raise RuntimeError(f"vkEnumeratePhysicalDevices failed (VkResult {res})")
        props2_fn = None
        if app.apiVersion >= _make_version(1, 1):
            addr = vk.vkGetInstanceProcAddr(instance, b"vkGetPhysicalDeviceProperties2")
            if addr:
                props2_fn = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.POINTER(_Props2))(addr)
        out = []
        for i in range(count.value):
            props = _Props()
            vk.vkGetPhysicalDeviceProperties(handles[i], ctypes.byref(props))
            h = props.head
            dev = {
                "index": i,
                "name": h.deviceName.decode(errors="replace"),
                "type": VK_DEVICE_TYPES.get(h.deviceType, "other"),
                "vendor_id": f"0x{h.vendorID:04x}",
                "device_id": f"0x{h.deviceID:04x}",
                "api_version": _vk_version(h.apiVersion),
                "driver_version": h.driverVersion,
                "driver": None,
                "driver_info": None,
            }
            if props2_fn is not None and h.apiVersion >= _make_version(1, 2):
                drv = _DriverProps(_VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES, None)
                p2 = _Props2(
                    _VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2, ctypes.cast(ctypes.pointer(drv), ctypes.c_void_p)
                )
                props2_fn(handles[i], ctypes.byref(p2))
                dev["driver"] = drv.driverName.decode(errors="replace") or None
                dev["driver_info"] = drv.driverInfo.decode(errors="replace") or None
            out.append(dev)
        return out
    finally:
        vk.vkDestroyInstance(instance, None)


def _enumerate_cuda() -> list[dict]:
    """CUDA devices in the driver's order (Taichi uses device 0)."""
    cu = _load(["libcuda.so.1", "libcuda.so", "nvcuda.dll"])
    res = cu.cuInit(0)
    if res != 0:
        raise RuntimeError(f"cuInit failed (CUresult {res})")
    count = ctypes.c_int(0)
    if cu.cuDeviceGetCount(ctypes.byref(count)) != 0:
        raise RuntimeError("cuDeviceGetCount failed")
    out = []
    for i in range(count.value):
        dev = ctypes.c_int(0)
        name = ctypes.create_string_buffer(256)
        mem = ctypes.c_size_t(0)
        if cu.cuDeviceGet(ctypes.byref(dev), i) != 0:
            continue
        cu.cuDeviceGetName(name, 256, dev)
        total = getattr(cu, "cuDeviceTotalMem_v2", None) or getattr(cu, "cuDeviceTotalMem", None)
        if total is not None:
            total(ctypes.byref(mem), dev)
        out.append(
            {
                "index": i,
                "name": name.value.decode(errors="replace"),
                "type": "cuda",
                "memory_mib": mem.value // 2**20 or None,
            }
        )
    return out


def _safe(fn) -> dict:
    try:
        return {"devices": fn(), "error": None}
    except Exception as exc:  # noqa: BLE001 - any failure means: no such device here
        return {"devices": [], "error": f"{type(exc).__name__}: {exc}"}


def _probe_here() -> dict:
    return {"vulkan": _safe(_enumerate_vulkan), "cuda": _safe(_enumerate_cuda)}


# ----------------------------------------------------------------------------
# the probes, each in a subprocess, cached per process
# ----------------------------------------------------------------------------
@contextlib.contextmanager
def _one_probe_at_a_time():
    """Hold a machine-wide lock (``flock`` on a file in the temp folder) while a Taichi
    probe runs: the workers of a parallel test run each probe when they start, and a
    software Vulkan device (lavapipe) started by several processes at once is the
    suspected cause of a probe that failed where the next one, alone, started.  Where
    ``fcntl`` is missing (Windows) the probes are not serialised."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    path = os.path.join(tempfile.gettempdir(), "sphbench-taichi-probe.lock")
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:  # an unwritable temp folder: probe unserialised
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _run(args, timeout=PROBE_TIMEOUT_S):
    return subprocess.run(
        [sys.executable, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "TI_LOG_LEVEL": "error"},
    )


@functools.lru_cache(maxsize=1)
def probe() -> dict:
    """``{"vulkan": {"devices": [...], "error": ...}, "cuda": {...}}`` (subprocess)."""
    try:
        with _one_probe_at_a_time():
            proc = _run([os.path.abspath(__file__)])
        data = json.loads(proc.stdout.strip().splitlines()[-1])
        if set(data) >= {"vulkan", "cuda"}:
            return data
        raise ValueError("unexpected probe output")
    except (OSError, subprocess.SubprocessError, ValueError, IndexError) as exc:
        why = f"device probe failed ({type(exc).__name__}: {exc})"
        return {"vulkan": {"devices": [], "error": why}, "cuda": {"devices": [], "error": why}}


def vulkan_devices() -> list[dict]:
    return probe()["vulkan"]["devices"]


def cuda_devices() -> list[dict]:
    return probe()["cuda"]["devices"]


_TAICHI_PROBE = (
    "import taichi as ti, json\n"
    "ti.init(arch=[ti.{arch}], enable_fallback=False, log_level=ti.TRACE)\n"
    "print('SPHBENCH_ARCH ' + ti.lang.impl.current_cfg().arch.name)\n"
)
_VK_PICKED = re.compile(r'Vulkan Device "(.*?)" supports Vulkan')


def parse_taichi_probe(arch: str, returncode: int, stdout: str, stderr: str) -> dict:
    """The outcome of one Taichi probe subprocess: started on ``arch``? which device?

    A failed probe's reason says how it failed (exit status or signal, and the last line
    it wrote), so that a log tells a missing device from a crash."""
    used = None
    for line in stdout.splitlines():
        if line.startswith("SPHBENCH_ARCH "):
            used = line.split(None, 1)[1].strip()
    if returncode != 0 or used != arch:
        name = arch.upper() if arch == "cuda" else arch.capitalize()
        if returncode < 0:
            how = f"killed by signal {-returncode}"
        elif returncode:
            how = f"exit status {returncode}"
        else:
            how = f"started on {used}" if used else "no arch reported"
        last = next((ln.strip() for ln in reversed(stderr.splitlines()) if ln.strip()), "")
        detail = f"{how}: {last[:160]}" if last else how
        return {
            "arch": arch,
            "starts": False,
            "reason": f"unavailable: no {name} device (probe: {detail})",
            "device_name": None,
        }
    picked = _VK_PICKED.findall(stderr + stdout) if arch == "vulkan" else []
    return {
        "arch": arch,
        "starts": True,
        "reason": f"Taichi {arch} backend",
        "device_name": picked[-1] if picked else None,
    }


def device_record(arch: str, device_name: str | None, probed: dict | None = None) -> dict | None:
    """The probed device record behind what Taichi runs on for ``arch`` (None: unknown)."""
    probed = probe() if probed is None else probed
    if arch == "vulkan":
        devs = probed["vulkan"]["devices"]
        match = [d for d in devs if d["name"] == device_name]
        if match:
            return match[0]
        return None
    if arch == "cuda":
        devs = probed["cuda"]["devices"]  # after CUDA_VISIBLE_DEVICES; Taichi takes the first
        return devs[0] if devs else {"name": "CUDA device", "type": "cuda"}
    if arch == "metal":
        return {"name": "Metal device", "type": "metal"}
    return None


def _probe_taichi(arch: str) -> dict:
    """One Taichi probe subprocess for ``arch`` (machine-wide one at a time), parsed."""
    try:
        with _one_probe_at_a_time():
            proc = _run(["-c", _TAICHI_PROBE.format(arch=arch)], timeout=120)
        return parse_taichi_probe(arch, proc.returncode, proc.stdout, proc.stderr)
    except (OSError, subprocess.SubprocessError) as exc:
        return {
            "arch": arch,
            "starts": False,
            "reason": f"unavailable: probe of {arch} failed ({exc})",
            "device_name": None,
        }


def _loader_sees(arch: str) -> bool:
    """Does the Vulkan loader or the CUDA driver report a device for ``arch``?"""
    return arch in ("vulkan", "cuda") and bool(probe()[arch]["devices"])


@functools.cache
def taichi_backend(arch: str) -> dict:
    """Can Taichi start on ``arch`` here, and on which device?  A subprocess per arch.

    Returns ``{"arch", "starts", "reason", "device_name", "device", "label", "is_gpu"}``
    where ``device`` is the probed record of the device Taichi picked (for Vulkan: the
    one its log names; for CUDA: device 0) and ``label``/``is_gpu`` come from
    :func:`arch_label`.  A probe that fails although the Vulkan loader (or the CUDA
    driver) reports a device is tried once more before the arch is refused, and the
    reason of a refusal says how the last probe failed.
    """
    if arch == "cpu":
        label, is_gpu = arch_label("x64")
        return {
            "arch": "cpu",
            "starts": True,
            "reason": "Taichi CPU backend",
            "device_name": None,
            "device": None,
            "label": label,
            "is_gpu": is_gpu,
        }
    out = _probe_taichi(arch)
    if not out["starts"] and _loader_sees(arch):  # a device is there: one more try, alone
        out = _probe_taichi(arch)
    device = device_record(arch, out["device_name"]) if out["starts"] else None
    label, is_gpu = arch_label(arch, device) if out["starts"] else (None, False)
    return {**out, "device": device, "label": label, "is_gpu": is_gpu}


# ----------------------------------------------------------------------------
# labels
# ----------------------------------------------------------------------------
def is_software(device: dict | None) -> bool:
    """A device that is the CPU (Vulkan type cpu: lavapipe/llvmpipe, SwiftShader)."""
    return bool(device) and device.get("type") in SOFTWARE_TYPES


def arch_label(arch: str, device: dict | None = None) -> tuple[str, bool]:
    """``(label, is_gpu)`` of a run on Taichi arch ``arch`` (Taichi's name: ``x64``,
    ``cuda``, ``vulkan``, ...) on the probed ``device`` record.

    A Vulkan run counts as a GPU run only on a device probed as a GPU (type discrete,
    integrated or virtual); a device of type cpu is labelled software, and one that
    could not be identified is not claimed as a GPU either.
    """
    if arch in ("cpu",) + CPU_ARCHES:
        return f"taichi/{'x64' if arch == 'cpu' else arch}", False
    if arch == "vulkan":
        if device is None:
            return "taichi/vulkan (device not identified)", False
        if is_software(device):
            return f"taichi/vulkan (software: {device.get('name') or 'unnamed device'})", False
        if device.get("type") in ("discrete", "integrated", "virtual"):
            return "taichi/vulkan", True
        return f"taichi/vulkan ({device.get('type', 'unknown')} device: {device.get('name')})", False
    # CUDA and Metal have no software devices; any other arch (OpenGL, DirectX: Mesa
    # and WARP have software ones) is not claimed as a GPU
    return f"taichi/{arch}", arch in ("cuda", "metal", "amdgpu")


def is_software_label(label) -> bool:
    """Does an arch label (as recorded) say the GPU code ran on a CPU?"""
    return isinstance(label, str) and label.startswith("taichi/") and "(software:" in label


if __name__ == "__main__":
    print(json.dumps(_probe_here()))
