"""Taichi drivers cross-checked against numba-serial (the thesis's numerical verification, 3.2).

Run on Taichi's CPU backend (``SPHBENCH_TAICHI_ARCH``, default ``cpu``; on a GPU
machine ``SPHBENCH_TAICHI_ARCH=cuda`` runs every check on the device) and, where a
Vulkan device is present, the float32 cross-checks also on Taichi's Vulkan backend:
on Mesa's lavapipe (``apt-get install mesa-vulkan-drivers libvulkan1``, as ``.ci/run``
does) that is the GPU code path (SPIR-V, the Vulkan runtime, device-side scans) run
on the CPU.
"""

import os

import numpy as np
import pytest

from sph_core.machine import devices
from sph_core.sim import model
from sph_core.sim.diagnostics import divergence
from sph_core.sim.drivers import DriverUnavailable, make_driver, taichi_gpu
from sph_core.sim.scenes import thesis_cube

pytestmark = pytest.mark.slow  # every Taichi runtime (arch, precision) compiles the kernels afresh

ARCH = os.environ.get("SPHBENCH_TAICHI_ARCH", "cpu")
TAICHI = ["taichi-hostsort", "taichi"]


def _vulkan_skip_reason():
    b = devices.taichi_backend("vulkan")
    if b["starts"]:
        return None
    loader = devices.probe()["vulkan"]
    found = ", ".join(f"{d['name']} ({d['type']})" for d in loader["devices"]) or "no devices"
    return (
        f"no Vulkan device for Taichi ({b['reason']}; loader: "
        f"{loader['error'] or found}); apt-get install mesa-vulkan-drivers libvulkan1 gives one"
    )


VULKAN_SKIP = _vulkan_skip_reason()
ON_VULKAN = pytest.mark.skipif(VULKAN_SKIP is not None, reason=str(VULKAN_SKIP))
# the arch under test, plus Vulkan where it runs here (skipped, with the reason, where not)
EXTRA = [] if ARCH == "vulkan" else ["vulkan"]
ARCHS = [ARCH] + [pytest.param(a, marks=ON_VULKAN) for a in EXTRA]


# The runtime each test needs, in the order they run (tests/conftest.py sorts by
# order_key): Taichi has one runtime per process, and a test on another arch or precision
# re-initialises it and loads every kernel again (seconds per driver even from Taichi's
# offline cache, the full compile on a cold one).  ARCH's float64 first: tests/test_model.py
# leaves Taichi on cpu/float64.  Tests of another precision than float32, by name:
PRECISION = {"test_model_variants_agree_with_numba_serial": "f64"}
RUNTIMES = [(ARCH, "f64"), (ARCH, "f32"), "switches", ("vulkan", "f32")]


def order_key(item):
    if item.originalname == "test_reinitialising_for_another_precision_invalidates_old_drivers":
        return RUNTIMES.index("switches")  # float32, then float64: after the float32 tests
    params = item.callspec.params if hasattr(item, "callspec") else {}
    runtime = (params.get("arch", ARCH), params.get("precision", PRECISION.get(item.originalname, "f32")))
    return RUNTIMES.index(runtime) if runtime in RUNTIMES else len(RUNTIMES)


def xdist_group(item):
    """One pytest-xdist group per runtime (tests/conftest.py); tests/test_model.py puts its
    cpu/float64 Taichi tests in the same group as the float64 tests here."""
    runtime = RUNTIMES[order_key(item)] if order_key(item) < len(RUNTIMES) else "other"
    return "taichi-" + ("-".join(runtime) if isinstance(runtime, tuple) else runtime)


def dense_scene(n=2000, precision="f32", **kw):
    # spacing 0.6 h: ~16 neighbours per particle, unlike the sparse 0.95 h thesis lattice
    return thesis_cube(n, precision=precision, spacing_factor=0.6, **kw)


def stepped(name, scene, steps, x=None, v=None, arch=ARCH):
    opts = {"arch": arch} if name in TAICHI else {}
    d = make_driver(name, scene, **opts)
    if x is not None:
        d.set_state(x, v)
    d.step(steps)
    d.sync()
    return d, d.state()


# float64 on Vulkan is left to SPHBENCH_TAICHI_ARCH=vulkan: a second cold compile
# of every kernel for lavapipe costs more than the rest of this module
@pytest.mark.parametrize(
    "arch,precision", [(ARCH, "f32"), (ARCH, "f64")] + [pytest.param(a, "f32", marks=ON_VULKAN) for a in EXTRA]
)
@pytest.mark.parametrize("name", TAICHI)
def test_one_step_agrees_with_numba_serial(name, arch, precision):
    scene = dense_scene(precision=precision)
    x, _ = scene.initial_state()
    v = np.random.default_rng(3).normal(scale=0.5, size=x.shape)
    _, ref = stepped("numba-serial", scene, 1, x, v)
    _, got = stepped(name, scene, 1, x, v, arch=arch)
    bound = 1e-4 if precision == "f32" else 1e-9  # the thesis's 0.01 %; f64 round-off
    # density: every particle within 0.01 % relative
    assert np.max(np.abs(got.rho - ref.rho) / ref.rho) < bound
    # pressure is affine in rho (p = k (rho - rho0)) and crosses zero, where a
    # relative error is undefined: the same bound relative to k rho per particle
    assert np.max(np.abs(got.p - ref.p) / (scene.k * ref.rho)) < bound
    # positions: a few roundings of one step: 8 ulps of the largest coordinate
    ulp = np.spacing(np.abs(ref.x).max().astype(scene.dtype))
    assert np.max(np.abs(got.x - ref.x)) <= 8 * ulp
    assert got.x.dtype == scene.dtype


@pytest.mark.parametrize("arch", ARCHS)
@pytest.mark.parametrize("name", TAICHI)
def test_every_particle_agrees_after_20_steps(name, arch):
    # The thesis scene (N = 2000, float32) after 20 steps, particle by particle.
    # Measured on the 2-core VM: both drivers on taichi/x64 and on Vulkan (lavapipe)
    # agree with numba-serial to 6.1e-8 relative in every density and 9.5e-7 m in
    # every coordinate, while another seed (an equally valid flow) differs by 2.4e-3
    # and 2.2e-2 m.  The bounds sit between the two.
    scene = thesis_cube(2000)
    _, ref = stepped("numba-serial", scene, 20)
    d, got = stepped(name, scene, 20, arch=arch)
    assert d.info()["arch_backend"] == f"taichi/{'x64' if arch == 'cpu' else arch}"
    assert np.max(np.abs(got.rho - ref.rho) / ref.rho) < 1e-5
    assert np.max(np.abs(got.x - ref.x)) < 1e-4


@pytest.mark.parametrize("name", TAICHI)
def test_statistics_agree_after_100_steps(name):
    # The thesis scene (N = 2000, float32) after 100 steps.  Measured on this
    # machine: the drivers' kinetic energy agrees with numba-serial to ~1e-6 relative
    # and the mean density to ~1e-7, while another seed (an equally valid flow)
    # differs by 3.5e-3 in kinetic energy and 1.5e-4 in mean density.  The bounds
    # sit between the two: round-off passes, a different flow fails.
    # (The dense 0.6 h lattice is no use here: with the default k it blows up within
    # 100 steps, and f64 trajectories of any two drivers then differ by O(h).)
    scene = thesis_cube(2000)
    _, ref = stepped("numba-serial", scene, 100)
    _, got = stepped(name, scene, 100)
    assert divergence(got, scene) is None
    assert got.rho.mean() == pytest.approx(ref.rho.mean(), rel=2e-5)
    assert got.rho.max() == pytest.approx(ref.rho.max(), rel=1e-4)
    ke = lambda s: float(np.sum(s.v.astype(np.float64) ** 2))  # noqa: E731
    assert ke(got) == pytest.approx(ke(ref), rel=1e-4)


def test_same_seed_same_result_on_device_driver():
    runs = [stepped("taichi", thesis_cube(1000, seed=s), 20)[1] for s in (2, 2)]
    np.testing.assert_array_equal(runs[0].x, runs[1].x)


def test_several_particle_counts_in_one_process():
    for n in (300, 1200, 500):
        d, s = stepped("taichi", thesis_cube(n), 5)
        assert s.x.shape == (n, 3) and divergence(s, d.scene) is None


def test_reinitialising_for_another_precision_invalidates_old_drivers():
    d32, _ = stepped("taichi", thesis_cube(200, precision="f32"), 1)
    d64, s64 = stepped("taichi", thesis_cube(200, precision="f64"), 1)
    assert s64.x.dtype == np.float64
    with pytest.raises(RuntimeError, match="re-initialised"):
        d32.step(1)


@pytest.mark.parametrize("arch", ARCHS)
def test_info_records_the_arch_really_used(arch):
    d, _ = stepped("taichi-hostsort", thesis_cube(100), 1, arch=arch)
    info = d.info()
    assert info["arch"].startswith("taichi/") and info["taichi_version"]
    if arch == "cpu":
        assert info["arch"] == "taichi/x64" and info["is_gpu"] is False
        assert info["device_type"] == "cpu"
    else:  # the label and device of the probe, which names the device Taichi picked
        backend = devices.taichi_backend(arch)
        assert info["arch"] == backend["label"] and info["is_gpu"] is backend["is_gpu"]
        assert info["device"] == (backend["device"] or {}).get("name")
        if devices.is_software(backend["device"]):
            assert "(software: " in info["arch"] and info["is_gpu"] is False


@pytest.mark.skipif(taichi_gpu.probe_arch("cuda")[0], reason="a CUDA device is present")
def test_missing_gpu_is_unavailable_not_a_crash():
    with pytest.raises(DriverUnavailable, match="unavailable: no CUDA device"):
        make_driver("taichi", thesis_cube(100), arch="cuda")
    auto = taichi_gpu.resolve_arch("auto")
    assert auto in ("vulkan", "metal", "cpu")
    if auto == "vulkan":  # auto takes Vulkan only on a real GPU
        assert devices.taichi_backend("vulkan")["is_gpu"] is True


def test_unknown_arch_is_a_value_error():
    with pytest.raises(ValueError, match="arch must be one of"):
        make_driver("taichi", thesis_cube(100), arch="tpu")


@pytest.mark.parametrize("name", TAICHI)
@pytest.mark.parametrize(
    "variant",
    [
        dict(dt_mode="adaptive"),
        dict(gravity_ramp_s=0.5),
        # the ramp with the covering models of tests/test_model.py (compiled there already):
        # mirror walls and clamped EOS, and the hydrostatic ghosts and the diffusion term,
        # which see the ramped gravity
        *(dict(choice, gravity_ramp_s=0.5) for choice in model.covering_choices()[1:]),
    ],
)
def test_model_variants_agree_with_numba_serial(name, variant):
    # the time-step policy and the gravity ramp; every model option is checked against
    # the reference in all drivers by tests/test_model.py
    scene = dense_scene(n=1000, precision="f64", **variant)
    x, _ = scene.initial_state()
    v = np.random.default_rng(5).normal(scale=0.5, size=x.shape)
    ref, got = (stepped(d, scene, 3, x, v) for d in ("numba-serial", name))
    assert got[0].last_dt == pytest.approx(ref[0].last_dt, rel=1e-12)
    assert got[0].time == pytest.approx(ref[0].time, rel=1e-12)
    assert np.max(np.abs(got[1].x - ref[1].x)) < 1e-9 * np.abs(ref[1].x).max()
