"""The model registry: every option's own property, and every option in every driver
agreeing with the brute-force reference (the matrix is generated from the registry)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import integrate

from sph_core.sim import model, physics, reference
from sph_core.sim.drivers import make_driver
from sph_core.sim.model import boundary, eos, kernels, viscosity
from sph_core.sim.scenes import thesis_cube

from helpers import rel_err

KERNELS = list(model.CONCEPTS["kernel"].options)
DRIVERS = ["numba-serial", "numba-parallel", "taichi-hostsort", "taichi"]


def xdist_group(item):
    """The Taichi tests here run on cpu/float64: in the pytest-xdist group of
    tests/test_taichi.py's cpu/float64 tests, which step the same covering models."""
    params = getattr(getattr(item, "callspec", None), "params", {})
    return "taichi-cpu-f64" if str(params.get("driver", "")).startswith("taichi") else None


def _numpy(f):
    return model.copy_function(f, {"sqrt": np.sqrt, **vars(kernels)})


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("h", [0.5, 1.0, 2.0])
def test_every_kernel_integrates_to_one(name, h):
    opt = model.CONCEPTS["kernel"].options[name]
    w = _numpy(opt.bind["kernel_w"])
    P = physics.kernel_params(name, h)
    total, _ = integrate.quad(lambda r: 4 * math.pi * r * r * w(r * r, P), 0, h)
    assert total == pytest.approx(1.0, rel=1e-10)
    assert w(h * h, P) == pytest.approx(0.0, abs=1e-15)  # zero at the support


@pytest.mark.parametrize("name", KERNELS)
def test_every_density_kernel_gradient_matches_finite_difference(name):
    # the gradient used for pressure is that of the density kernel (Wendland), or
    # Müller's Spiky kernel (muller: checked against W_spiky itself)
    h = 1.3
    opt = model.CONCEPTS["kernel"].options[name]
    grad = _numpy(opt.bind["kernel_grad"])
    P = physics.kernel_params(name, h)
    cg = P.grad_c
    if name == "muller":
        cw = kernels.spiky_coefficient(h)
        w = lambda r: kernels.spiky(r, h, cw)  # noqa: E731
    else:
        fw = _numpy(opt.bind["kernel_w"])
        w = lambda r: fw(r * r, P)  # noqa: E731
    eps = 1e-6
    for r_vec in (np.array([0.3, -0.2, 0.5]), np.array([0.05, 0.9, -0.1])):
        r = np.linalg.norm(r_vec)
        analytic = grad(r, r * r, P) * r_vec
        fd = np.array(
            [(w(np.linalg.norm(r_vec + eps * e)) - w(np.linalg.norm(r_vec - eps * e))) / (2 * eps) for e in np.eye(3)]
        )
        np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-9 * abs(cg))


def test_wendland_lattice_gradient_moment_approaches_one_with_wider_support():
    # with the lattice-calibrated mass (rho = rho0 on the lattice) the symmetric pressure
    # term sees S of a linear field's gradient; S -> 1 as the support widens
    s2 = physics.lattice_gradient_sum(1.0, 0.5, "wendland-c2")
    s3 = physics.lattice_gradient_sum(1.0, 1 / 3, "wendland-c2")
    m3 = physics.lattice_gradient_sum(1.0, 1 / 3, "muller")
    assert s2 < s3 < 1.0
    assert abs(1 - s3) < 0.005 < abs(1 - m3)  # Wendland at h = 3 spacings: < 0.5 %


def _eos_params(rho0=1000.0, k=1.0e4, p_min=eos.NO_PRESSURE_FLOOR):
    # the StepParams fields an EOS reads: rho0, k and every EOS option's coefficients
    at = SimpleNamespace(rho0=rho0, k=k)
    fields = {f: c(at) for f, c in model.CONCEPTS["eos"].options["linear"].coefficients.items()}
    return SimpleNamespace(**{**fields, "rho0": rho0, "k": k, "p_min": p_min})


def test_tait_reduces_to_linear_for_small_compression():
    rho0, k = 1000.0, 1.0e4
    P = _eos_params(rho0, k)
    assert P.tait_b == rho0 * k / eos.TAIT_GAMMA
    for d in (1e-3, 1e-4, 1e-5):
        rho = rho0 * (1 + d)
        lin = eos.linear(rho, P)
        tait = eos.tait(rho, P)
        # p_tait = p_lin (1 + (gamma - 1) d / 2 + O(d^2))
        assert tait / lin - 1 == pytest.approx(3 * d, rel=0.01)
    assert eos.tait(rho0, _eos_params(rho0, k, p_min=0.0)) == 0.0


def test_clamped_eos_has_no_tension():
    assert eos.linear(990.0, _eos_params(1000.0, 50.0, p_min=0.0)) == 0.0
    assert eos.linear(990.0, _eos_params(1000.0, 50.0)) == pytest.approx(-500.0)


def test_background_pressure_changes_the_pressure_but_not_the_force_inside_a_lattice():
    # linear-background: p = k (rho - rho0) + p_b, p_b = 0.05 rho0 k.  A uniform background
    # has no gradient: inside a uniform lattice (every neighbour's neighbourhood full, more
    # than 2 h from the block's faces) it adds no force, while the outer layer, with no
    # pressure outside, is pushed out (why the option is for confined flows)
    base = dict(precision="f64", jitter=0.0, gravity=(0.0, 0.0, 0.0), spacing_factor=0.6)
    linear, background = thesis_cube(1000, **base), thesis_cube(1000, eos="linear-background", **base)
    P = physics.step_params(background, np.float64)
    assert P.p_background == 0.05 * background.rho0 * background.k
    assert eos.linear_background(background.rho0, P) == P.p_background  # p(rho0) = p_b
    x, _ = background.initial_state()
    v = np.zeros_like(x)
    rho, p = reference.density(x, background)
    rho_l, p_l = reference.density(x, linear)
    np.testing.assert_array_equal(rho, rho_l)
    np.testing.assert_allclose(p - p_l, P.p_background, rtol=1e-12)
    extra = reference.accelerations(x, v, rho, p, background) - reference.accelerations(x, v, rho_l, p_l, linear)
    lo, hi = x.min(axis=0), x.max(axis=0)
    inner = np.all((x - lo > 2 * background.h) & (hi - x > 2 * background.h), axis=1)
    outer = np.any(np.isclose(x, lo) | np.isclose(x, hi), axis=1)
    scale = P.p_background / (background.rho0 * background.h)  # a pressure p_b over h
    assert inner.sum() == 8
    assert np.linalg.norm(extra[inner], axis=1).max() < 1e-12 * scale
    assert np.all(np.einsum("ak,ak->a", extra, x - x.mean(axis=0))[outer] > 0)  # outwards
    assert np.linalg.norm(extra[outer], axis=1).max() > scale


def test_artificial_viscosity_is_zero_for_separating_pairs():
    P = SimpleNamespace(h=1.0, visc_c=1.0, mu=0.0, avc=5.0, eta2=0.0025)
    args = dict(m_b=2.0, rho_a=1000.0, rho_b=1010.0, r=0.4, r2=0.16, g=-3.0, P=P)
    fr, fv = viscosity.artificial(vr=+0.3, **args)
    assert fr == 0.0 and fv == 0.0
    fr, fv = viscosity.artificial(vr=-0.3, **args)
    assert fr > 0 and fv == 0.0  # approaching: pushes a away from b (along r_ab)


def _still_lattice(**kw):
    # a jitter-free column at rest, continuity density from its hydrostatic start
    from sph_core.sim.scenes import hydrostatic

    return hydrostatic(
        1000, spacing_factor=0.5, jitter=0.0, precision="f64", gravity_ramp_s=0.0, density="continuity", **kw
    )


def test_continuity_density_is_exact_for_a_rigid_translation():
    scene = thesis_cube(1000, precision="f64", spacing_factor=0.6, density="continuity", gravity=(0.0, 0.0, 0.0))
    x, _ = scene.initial_state()
    v = np.tile([0.3, -0.1, 0.2], (scene.n, 1))
    rho = physics.initial_density(scene, x)
    p = reference.pressure(rho, scene)
    assert np.all(reference.continuity_rate(x, v, rho, p, scene) == 0.0)  # v_ab = 0: exactly
    v2 = v.copy()
    v2[0] += 1.0  # one particle moving relative to the others: it does change
    assert np.abs(reference.continuity_rate(x, v2, rho, p, scene)).max() > 0


def test_fourtakas_diffusion_vanishes_on_a_hydrostatic_column_and_molteni_does_not():
    out = {}
    for name in ("fourtakas", "molteni"):
        scene = _still_lattice(diffusion=name, eos="linear", boundary="mirror-hydrostatic")
        x, v = scene.initial_state()
        rho = physics.initial_density(scene, x)
        _, drho = reference.rates(x, v, rho, reference.pressure(rho, scene), scene)
        lo, hi = np.array(scene.box_min), np.array(scene.box_max)
        inner = np.all((x - lo > scene.h) & (hi - x > scene.h), axis=1)  # no ghosts
        scale = rho.max() - rho.min()  # the rate in units of the density range per second
        out[name] = (np.abs(drho[inner]).max() / scale, np.abs(drho).max() / scale)
    assert out["fourtakas"][0] < 1e-9 < 1e-3 < out["molteni"][0]
    # at the walls the hydrostatic ghosts match it to first order in g H / k (0.5 % here)
    assert out["fourtakas"][1] < 0.01 * out["molteni"][1]


def test_hydrostatic_ghosts_continue_the_pressure_field_below_the_floor():
    rho_b, p_b, g = 1000.0, 500.0, 9.81
    y_b, y_ghost = 0.3, -0.3  # b above the floor at y = 0, its image below
    dp = rho_b * (0.0 * 0 + (-g) * (y_ghost - y_b))  # rho_b g . (x_ghost - x_b)
    P = SimpleNamespace(k=1.0e4, gx=0.0, gy=-g, gz=0.0)
    rho_g, p_g = boundary.hydrostatic_state(rho_b, p_b, dp, P)
    assert p_g == pytest.approx(p_b + rho_b * g * 0.6)  # deeper: more pressure
    assert rho_g == pytest.approx(rho_b + rho_b * g * 0.6 / 1.0e4)
    assert boundary.same_state(rho_b, p_b, dp, P) == (rho_b, p_b)
    # the drivers' form: c = x_a + T(x_a) - 2 x_b on the mirrored axis (x_a = 0.2)
    assert physics.ghost_dp(rho_b, 1.0, -1.0, 1.0, 7.0, 0.2 - 0.2 - 2 * y_b, 5.0, P) == pytest.approx(dp)


def test_no_slip_ghosts_reverse_the_whole_velocity():
    s = np.array([1.0, -1.0, 1.0])  # the floor's image
    vb = np.array([0.5, -0.2, 0.1])
    assert np.array_equal(s * boundary.no_slip(vb, s), -vb)
    assert np.array_equal(s * boundary.free_slip(vb, s), [0.5, 0.2, 0.1])


def test_every_option_follows_the_registry_rules():
    # uniform flags/coefficients/host per concept, branch-free formulas, helpers bound,
    # kernels zero at r = h: what every driver and caller relies on
    assert model.self_check() == []


def test_the_registry_self_check_names_a_broken_option(monkeypatch):
    def bumpy(r2, P):  # branches, and not zero at r = h
        if r2 < P.h2:
            return P.w_c
        return P.w_c * 0.5

    def uses_unbound(r, r2, P):
        return P.grad_c * undefined_helper(r) * P.grad_cc  # noqa: F821 - the breaches under test

    def other_arguments(r, r2, h, c):
        return c * (h - r)

    bad = model.Option(
        "broken",
        bind=dict(kernel_w=bumpy, kernel_grad=uses_unbound),
        coefficients=dict(w_c=lambda s: 1.0, grad_c=lambda s: 1.0, extra=lambda s: 0),
    )
    monkeypatch.setitem(model.CONCEPTS["kernel"].options, "broken", bad)
    found = "\n".join(model.self_check())
    assert "kernel=broken: formula kernel_w (bumpy) branches" in found
    assert "calls ['undefined_helper']" in found
    assert "kernel=broken: formula kernel_grad reads P.grad_cc: no StepParams field" in found
    assert "kernel: its options give different coefficients" in found
    assert "kernel=broken: not zero at r = h" in found
    # a formula with another signature than its concept's (constants not through P)
    other = model.Option(
        "positional",
        bind=dict(kernel_w=model.CONCEPTS["kernel"].options["muller"].bind["kernel_w"], kernel_grad=other_arguments),
        coefficients=dict(model.CONCEPTS["kernel"].options["muller"].coefficients),
    )
    monkeypatch.delitem(model.CONCEPTS["kernel"].options, "broken")
    monkeypatch.setitem(model.CONCEPTS["kernel"].options, "positional", other)
    found = "\n".join(model.self_check())
    assert "kernel: its options' kernel_grad take different arguments" in found


@pytest.mark.parametrize(
    "options, message, with_effect",
    [
        (dict(wall_slip="no-slip"), "wall_slip='no-slip' needs boundary in", dict(boundary="mirror")),
        (dict(alpha=0.5), "alpha=0.5 needs viscosity='artificial'", dict(viscosity="artificial")),
        (dict(density="continuity", delta=0.3), "delta=0.3 needs diffusion in", dict(diffusion="molteni")),
        (dict(diffusion="fourtakas"), "diffusion='fourtakas' needs density='continuity'", dict(density="continuity")),
    ],
)
def test_an_option_or_parameter_that_has_no_effect_is_refused(options, message, with_effect):
    # derived from the registry (Concept.requires, Param.requires): a no-slip ghost
    # velocity without ghosts would be recorded as the model that ran, yet change nothing
    import re

    with pytest.raises(ValueError, match=re.escape(message)):
        thesis_cube(100, **options)
    thesis_cube(100, **options, **with_effect)  # with the flag set, accepted
    thesis_cube(100, wall_slip="free", alpha=model.PARAMS["alpha"].default)  # defaults: always


def test_option_properties_reach_callers_through_the_registry():
    # the initial density inverts each EOS: hydrostatic above its pressure at rho0 (a
    # background pressure's); the self term is W(0) of the scene's kernel
    for eos_name in model.CONCEPTS["eos"].options:
        scene = thesis_cube(100, eos=eos_name, density="continuity", precision="f64")
        x, _ = scene.initial_state()
        rho = physics.initial_density(scene, x)
        p = reference.pressure(rho, scene) - reference.pressure(np.array([scene.rho0]), scene)
        depth = x[:, 1].max() + 0.5 * scene.spacing - x[:, 1]
        assert np.allclose(p, scene.rho0 * 9.81 * depth, rtol=1e-9, atol=1e-6), eos_name
    for kernel in model.CONCEPTS["kernel"].options:
        scene = thesis_cube(100, kernel=kernel)
        w0 = reference.density(np.zeros((1, 3)), scene)[0][0]  # a lone particle: m W(0)
        assert physics.self_density(scene) == pytest.approx(w0, rel=1e-12), kernel


OPTION_FIELDS = tuple(model.CONCEPTS)


def test_no_option_name_is_compared_outside_the_registry():
    # callers read flags, coefficients and host functions: a string test on an option
    # name outside sph_core/sim/model/ would mishandle the next option of that concept
    import re
    from pathlib import Path

    names = "|".join(OPTION_FIELDS)
    pattern = re.compile(rf"\.({names})\s*(==|!=|\bin\b|\.startswith)|\[[\"']({names})[\"']\]\s*(==|!=)")
    root = Path(__file__).resolve().parents[1]
    hits = []
    for folder in ("sph_core", "analysis", "benchmarks", "scripts"):
        for path in (root / folder).rglob("*.py"):
            if "model" in path.relative_to(root).parts[1:-1]:
                continue
            for i, line in enumerate(path.read_text().splitlines(), 1):
                if pattern.search(line) and ".default" not in line:
                    hits.append(f"{path.relative_to(root)}:{i}: {line.strip()}")
    assert hits == []


def test_diffusion_without_continuity_is_refused():
    with pytest.raises(ValueError, match="continuity"):
        thesis_cube(100, diffusion="fourtakas")
    with pytest.raises(ValueError, match="kernel must be one of"):
        thesis_cube(100, kernel="gauss")
    with pytest.raises(ValueError, match="delta must be in"):
        thesis_cube(100, delta=-1.0)


# ---------------------------------------------------------------------------
# every option in every driver against the reference: a covering set of models
# ---------------------------------------------------------------------------
# plus Adami's walls with no slip: the covering rows pair no-slip with the mirror walls,
# and the extrapolated walls' ghost velocity is a code path of its own in every driver
COVER = model.covering_choices() + [
    {**model.PRESETS["thesis"], "boundary": "adami", "density": "continuity", "wall_slip": "no-slip"}
]


def test_the_covering_models_contain_every_option():
    for name, concept in model.CONCEPTS.items():
        assert {c[name] for c in COVER} == set(concept.options), name


@pytest.mark.slow  # compiles every covering model in every driver
@pytest.mark.parametrize(
    "choice", COVER, ids=lambda c: "+".join(v for k, v in c.items() if v != model.CONCEPTS[k].default) or "thesis"
)
@pytest.mark.parametrize("driver", DRIVERS)
def test_every_option_matches_the_reference_in_every_driver(choice, driver):
    # one step, f64, the floor within h of the lowest layer (wall contact for the mirror
    # walls), random velocities (viscosity, continuity and the no-slip ghosts see them)
    scene = thesis_cube(1000, precision="f64", spacing_factor=0.6, **choice)
    if model.resolve(scene).flag("PARTICLE_WALLS"):  # a tight tank: fewer wall particles
        scene = scene.replace(box_min=(3.0, 0.0, 3.0), box_max=(9.0, 8.0, 9.0))
    x, _ = scene.initial_state()
    v = np.random.default_rng(3).normal(scale=0.5, size=x.shape)
    rho0 = physics.initial_density(scene, x) * (1 + 0.01 * np.sin(np.arange(scene.n)))
    xa, va = reference.all_particles(x, v, scene)  # the walls after the fluid, if any
    n = scene.n
    rho_all = np.concatenate(
        [rho0, physics.wall_density(scene, x, xa[n:]) * (1 + 0.01 * np.cos(np.arange(len(xa) - n)))]
    )
    opts = {"arch": "cpu"} if driver.startswith("taichi") else {}
    d = make_driver(driver, scene, **opts)
    continuity = scene.density == "continuity"
    d.set_state(x, v, rho0 if continuity else None, rho_all[n:] if continuity else None)
    d.step(1)
    s, w = d.state(), d.wall_state()
    xr, vr, _, _, _, rho_new = reference.step_state(xa, va, scene, rho=rho_all)
    assert rel_err(s.x, xr[:n]) < 1e-9 and rel_err(s.v, vr[:n]) < 1e-9
    rho_r = rho_new if continuity else reference.density(xr, scene)[0]
    assert rel_err(s.rho, rho_r[:n]) < 1e-9
    assert len(w.x) == len(xa) - n
    if len(w.x):  # the walls stayed where they were; their densities moved as the reference's
        assert np.array_equal(w.x, xa[n:]) and not w.v.any()
        assert rel_err(w.rho, rho_r[n:]) < 1e-9 and rel_err(w.rho, rho_all[n:]) > 1e-6


def test_models_command_lists_every_concept_option_and_scene_default(capsys):
    import json

    from sph_core.cli import main

    assert main(["models", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    concepts = {r["concept"]: r for r in rows if "concept" in r}
    assert set(concepts) == set(model.CONCEPTS)
    for name, c in model.CONCEPTS.items():
        assert [o["name"] for o in concepts[name]["options"]] == list(c.options)
        assert all(o["description"] for o in concepts[name]["options"])
    assert concepts["kernel"]["defaults"]["hydrostatic"] == "wendland-c2"
    assert concepts["kernel"]["defaults"]["thesis-cube"] == "muller"
    assert {r["parameter"] for r in rows if "parameter" in r} == set(model.PARAMS)


@pytest.mark.slow
def test_cli_model_options_come_from_the_registry(tmp_path):
    from sph_core.cli import main

    out = tmp_path / "s.npz"
    # an option of every concept by its registry name (a covering model: float64, so the
    # kernels are those the matrix above compiled)
    choice = COVER[1]
    options = [a for name, c in model.CONCEPTS.items() for a in (c.cli, choice[name])]
    assert (
        main(
            [
                "run",
                "--driver",
                "numba-serial",
                "--n",
                "64",
                "--steps",
                "1",
                *options,
                "--alpha",
                "0.05",
                "--precision",
                "f64",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    scene = __import__("json").loads(str(np.load(out)["scene"]))
    assert {k: scene[k] for k in choice} == choice and scene["alpha"] == 0.05
    assert all(choice[k] != c.default for k, c in model.CONCEPTS.items())
    assert (
        main(
            [
                "run",
                "--driver",
                "numba-serial",
                "--scene",
                "hydrostatic",
                "--n",
                "1000",
                "--preset",
                "thesis",
                "--steps",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    scene = __import__("json").loads(str(np.load(out)["scene"]))
    assert all(scene[k] == c.default for k, c in model.CONCEPTS.items())
    assert (
        main(["run", "--driver", "numba-serial", "--n", "64", "--steps", "1", "--kernel", "gauss", "--out", str(out)])
        == 2
    )


def test_the_flag_placeholders_are_the_registry_flags():
    # the drivers import sph_core.sim.model.placeholders so the linter can check their other
    # names; a flag missing there, or one no option sets, would hide a misspelt name
    from sph_core.sim.model import placeholders

    registry = {f for c in model.CONCEPTS.values() for o in c.options.values() for f in o.flags}
    assert {n for n in vars(placeholders) if n.isupper()} == registry
