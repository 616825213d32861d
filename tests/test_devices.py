"""Device probing and labels: a software Vulkan device is never a GPU, and auto never picks it."""

import subprocess
import threading

import pytest

from sph_core.machine import devices, hardware
from sph_core.sim.drivers import DriverUnavailable, taichi_gpu

LAVAPIPE = {
    "index": 0,
    "name": "llvmpipe (LLVM 15.0.6, 256 bits)",
    "type": "cpu",
    "driver": "llvmpipe",
    "driver_info": "Mesa 22.3.6 (LLVM 15.0.6)",
}
DISCRETE = {"index": 1, "name": "NVIDIA H100 80GB HBM3", "type": "discrete", "driver": "NVIDIA"}
INTEGRATED = {
    "index": 0,
    "name": "Intel(R) UHD Graphics (ADL GT2)",
    "type": "integrated",
    "driver": "Intel open-source Mesa driver",
}


def test_a_software_vulkan_device_is_never_labelled_a_gpu():
    label, is_gpu = devices.arch_label("vulkan", LAVAPIPE)
    assert label == "taichi/vulkan (software: llvmpipe (LLVM 15.0.6, 256 bits))"
    assert is_gpu is False and devices.is_software_label(label)
    for real in (DISCRETE, INTEGRATED, {**DISCRETE, "type": "virtual"}):
        label, is_gpu = devices.arch_label("vulkan", real)
        assert (label, is_gpu) == ("taichi/vulkan", True) and not devices.is_software_label(label)
    # a device that was not identified, or of type other, is not claimed as a GPU
    assert devices.arch_label("vulkan", None)[1] is False
    assert devices.arch_label("vulkan", {"name": "mystery", "type": "other"})[1] is False
    assert devices.arch_label("x64") == ("taichi/x64", False)
    assert devices.arch_label("cpu") == ("taichi/x64", False)
    assert devices.arch_label("cuda", {"name": "NVIDIA H100", "type": "cuda"}) == ("taichi/cuda", True)


def test_taichi_probe_output_names_the_device_it_picked():
    log = (
        "[T 12/14/26 05:01:15.480 4739] [vulkan_device_creator.cpp:pick_physical_device@439] "
        "RHI Debug : Found Vulkan Device 0 (llvmpipe (LLVM 15.0.6, 256 bits))\n"
        "[T 12/14/26 05:01:15.485 4739] [vulkan_device_creator.cpp:create_logical_device@517] "
        'RHI Debug : Vulkan Device "llvmpipe (LLVM 15.0.6, 256 bits)" supports Vulkan 0 '
        "version 1.3.230\n"
    )
    out = devices.parse_taichi_probe("vulkan", 0, "SPHBENCH_ARCH vulkan\n", log)
    assert out["starts"] and out["device_name"] == LAVAPIPE["name"]
    failed = devices.parse_taichi_probe("vulkan", -11, "", "Segmentation fault\n\n")
    assert not failed["starts"]
    assert failed["reason"] == "unavailable: no Vulkan device (probe: killed by signal 11: Segmentation fault)"
    raised = devices.parse_taichi_probe("vulkan", 1, "", "Traceback ...\nRuntimeError: no device\n")
    assert raised["reason"] == "unavailable: no Vulkan device (probe: exit status 1: RuntimeError: no device)"
    fell_back = devices.parse_taichi_probe("cuda", 0, "SPHBENCH_ARCH x64\n", "")
    assert not fell_back["starts"] and fell_back["reason"] == "unavailable: no CUDA device (probe: started on x64)"
    # the name is matched against the loader's devices: the one Taichi picked, not the first
    probed = {"vulkan": {"devices": [LAVAPIPE, DISCRETE], "error": None}, "cuda": {"devices": [], "error": "none"}}
    assert devices.device_record("vulkan", DISCRETE["name"], probed) == DISCRETE
    assert devices.device_record("vulkan", LAVAPIPE["name"], probed) == LAVAPIPE
    assert devices.device_record("vulkan", "not there", probed) is None


def _fake_backends(vulkan_device, cuda=False):
    """taichi_backend as the probe would report it, with Vulkan on ``vulkan_device``."""

    def backend(arch):
        if arch == "cpu":
            return {
                "arch": "cpu",
                "starts": True,
                "reason": "Taichi CPU backend",
                "device": None,
                "label": "taichi/x64",
                "is_gpu": False,
            }
        starts = (arch == "vulkan" and vulkan_device is not None) or (arch == "cuda" and cuda)
        device = vulkan_device if arch == "vulkan" else {"name": "NVIDIA H100", "type": "cuda"}
        label, is_gpu = devices.arch_label(arch, device) if starts else (None, False)
        return {
            "arch": arch,
            "starts": starts,
            "device_name": device["name"] if starts else None,
            "reason": f"Taichi {arch} backend" if starts else f"unavailable: no {arch} device",
            "device": device if starts else None,
            "label": label,
            "is_gpu": is_gpu,
        }

    return backend


def test_auto_picks_a_real_gpu_never_a_software_device(monkeypatch):
    monkeypatch.setattr(devices, "taichi_backend", _fake_backends(LAVAPIPE))
    assert taichi_gpu.resolve_arch("auto") == "cpu"
    assert taichi_gpu.resolve_arch("vulkan") == "vulkan"  # asked for: it runs, labelled
    ok, why = taichi_gpu.TaichiDevice.available("auto")
    assert ok and "taichi/x64" in why and "software device llvmpipe" in why
    ok, why = taichi_gpu.TaichiDevice.available("vulkan")
    assert ok and why.endswith("not a GPU") and "(software: llvmpipe" in why
    with pytest.raises(DriverUnavailable, match="no cuda device"):
        taichi_gpu.resolve_arch("cuda")

    monkeypatch.setattr(devices, "taichi_backend", _fake_backends(DISCRETE))
    assert taichi_gpu.resolve_arch("auto") == "vulkan"
    ok, why = taichi_gpu.TaichiDevice.available("auto")
    assert ok and why == f"available on taichi/vulkan ({DISCRETE['name']})"

    monkeypatch.setattr(devices, "taichi_backend", _fake_backends(LAVAPIPE, cuda=True))
    assert taichi_gpu.resolve_arch("auto") == "cuda"
    monkeypatch.setattr(devices, "taichi_backend", _fake_backends(None))
    assert taichi_gpu.resolve_arch("auto") == "cpu"


def test_probe_on_this_machine_is_consistent():
    probed = devices.probe()
    assert set(probed) == {"vulkan", "cuda"}
    vk = probed["vulkan"]
    for d in vk["devices"]:
        assert d["name"] and d["type"] in devices.VK_DEVICE_TYPES.values()
    backend = devices.taichi_backend("vulkan")
    if backend["starts"]:  # Taichi's device is one the loader reports, and labelled by its type
        assert backend["device_name"] in [d["name"] for d in vk["devices"]]
        assert backend["is_gpu"] is (not devices.is_software(backend["device"]))
    else:
        assert backend["is_gpu"] is False and backend["label"] is None
    rec = hardware.record()
    assert rec["vulkan_devices"] == vk["devices"] and rec["cuda_devices"] == probed["cuda"]["devices"]


def _scripted_probes(monkeypatch, outcomes, loader_devices):
    """Make every Taichi probe subprocess answer the next of ``outcomes`` (returncode,
    stdout) with the loader reporting ``loader_devices``; returns the list of calls."""
    calls = []

    def fake_run(args, timeout=None):
        code, out = outcomes[len(calls)]
        calls.append(args)
        return subprocess.CompletedProcess(args, code, out, "RuntimeError: busy" if code else "")

    monkeypatch.setattr(devices, "_run", fake_run)
    probed = {"vulkan": {"devices": loader_devices, "error": None}, "cuda": {"devices": [], "error": None}}
    monkeypatch.setattr(devices, "probe", lambda: probed)
    devices.taichi_backend.cache_clear()
    return calls


def test_a_failed_probe_is_retried_only_where_the_loader_sees_a_device(monkeypatch):
    # the loader reports lavapipe, the first probe crashes, the second starts: Vulkan runs
    calls = _scripted_probes(monkeypatch, [(1, ""), (0, "SPHBENCH_ARCH vulkan\n")], [LAVAPIPE])
    try:
        b = devices.taichi_backend("vulkan")
        assert b["starts"] and len(calls) == 2
        # no device at the loader: one probe, refused, and the reason says how it failed
        devices.taichi_backend.cache_clear()
        calls = _scripted_probes(monkeypatch, [(1, ""), (0, "SPHBENCH_ARCH vulkan\n")], [])
        b = devices.taichi_backend("vulkan")
        assert not b["starts"] and len(calls) == 1
        assert b["reason"] == "unavailable: no Vulkan device (probe: exit status 1: RuntimeError: busy)"
        # two failures with a device there: refused after the second
        devices.taichi_backend.cache_clear()
        calls = _scripted_probes(monkeypatch, [(-11, ""), (1, "")], [LAVAPIPE])
        b = devices.taichi_backend("vulkan")
        assert not b["starts"] and len(calls) == 2 and "exit status 1" in b["reason"]
    finally:
        devices.taichi_backend.cache_clear()


def test_probes_run_one_at_a_time():
    # a second holder of the machine-wide probe lock waits for the first to let go
    events = []

    def second():
        with devices._one_probe_at_a_time():
            events.append("second")

    with devices._one_probe_at_a_time():
        t = threading.Thread(target=second)
        t.start()
        t.join(0.3)
        assert t.is_alive() and events == []
        events.append("first done")
    t.join(5)
    assert events == ["first done", "second"]
