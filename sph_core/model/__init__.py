"""The model registry: every modelling choice of a run, by name, resolved in one place.

A *concept* (kernel, EOS, density, diffusion, viscosity, boundary, wall slip, pressure
form) is a Scene field naming one of its *options*.  An option binds a few scalar
formulas to the names the pair terms of :mod:`sph_core.physics` call (``kernel_w``,
``eos_pressure``, ...), sets compile-time flags (``CONTINUITY``, ``MIRROR``, ...) and
gives the scene-derived constants it needs.  :func:`resolve` turns a Scene into a
:class:`Model`; each driver compiles the physics once per model with those names bound
(:func:`namespace`), so no kernel branches on an option at run time.

Adding an option: write its formulas in the concept's module, add one ``Option`` entry
to that module's table, and a property test.  The CLI, ``sphbench models``, the Scene's
validation and the test matrix read the tables.
"""
from __future__ import annotations

import types
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Option:
    """One option of a concept: description, bound formulas, flags, derived constants.

    ``bind``: name -> scalar formula the physics calls under that name;
    ``flags``: name -> int, compile-time constants of the step;
    ``coefficients``: StepParams field -> function of h (kernels) or of the scene (EOS).
    """

    description: str
    bind: dict = field(default_factory=dict)
    flags: dict = field(default_factory=dict)
    coefficients: dict = field(default_factory=dict)


from . import boundary, density, eos, kernels, pressure, viscosity  # noqa: E402


@dataclass(frozen=True)
class Concept:
    field: str          # Scene field (JSON key); CLI option --field-with-dashes
    help: str
    options: dict       # option name -> Option
    default: str        # the thesis's choice

    @property
    def cli(self) -> str:
        return "--" + self.field.replace("_", "-")


CONCEPTS: dict[str, Concept] = {c.field: c for c in (
    Concept("kernel", "smoothing kernel", kernels.OPTIONS, "muller"),
    Concept("eos", "equation of state", eos.OPTIONS, "linear"),
    Concept("density", "density: summation or continuity equation", density.DENSITY,
            "summation"),
    Concept("diffusion", "density diffusion (with continuity density)", density.DIFFUSION,
            "none"),
    Concept("viscosity", "viscosity model", viscosity.OPTIONS, "laplacian"),
    Concept("boundary", "walls", boundary.OPTIONS, "collide"),
    Concept("wall_slip", "velocity of mirror-wall ghosts", boundary.SLIP, "free"),
    Concept("pressure_form", "pressure term (the others reproduce failures)",
            pressure.OPTIONS, "symmetric"),
)}


@dataclass(frozen=True)
class Param:
    """A numeric model parameter (Scene field): default and admissible range."""

    field: str
    default: float
    low: float
    high: float
    help: str

    @property
    def cli(self) -> str:
        return "--" + self.field.replace("_", "-")


PARAMS: dict[str, Param] = {p.field: p for p in (
    Param("delta", 0.1, 0.0, 1.0, "density diffusion coefficient delta (diffusion != none)"),
    Param("alpha", 0.02, 0.0, 1.0, "artificial viscosity alpha (viscosity = artificial)"),
)}

# Presets: named complete models.  "thesis" is Moraitou (2026) / Müller et al. (2003).
PRESETS: dict[str, dict] = {
    "thesis": {name: c.default for name, c in CONCEPTS.items()},
}


def check(choice: dict) -> None:
    """ValueError for an unknown option or a combination that has no meaning."""
    for name, concept in CONCEPTS.items():
        value = choice.get(name, concept.default)
        if value not in concept.options:
            raise ValueError(f"{name} must be one of {list(concept.options)}, got {value!r}")
    if choice.get("diffusion", "none") != "none" and choice.get("density") != "continuity":
        raise ValueError(f"diffusion={choice['diffusion']!r} needs density='continuity' "
                         f"(summation density does not diffuse)")


@dataclass(frozen=True)
class Model:
    """The resolved model of a scene: one option per concept."""

    choice: tuple  # ((concept, option), ...) in CONCEPTS order

    @property
    def key(self) -> str:
        """A stable name of the model, e.g. for cache folders and records."""
        return ",".join(f"{c}={o}" for c, o in self.choice)

    def option(self, concept: str) -> Option:
        return CONCEPTS[concept].options[dict(self.choice)[concept]]

    def bindings(self) -> dict:
        out = {}
        for concept, name in self.choice:
            out.update(CONCEPTS[concept].options[name].bind)
        return out

    def flags(self) -> dict:
        out = {}
        for concept, name in self.choice:
            out.update(CONCEPTS[concept].options[name].flags)
        return out


def resolve(scene) -> Model:
    """The :class:`Model` named by a Scene's concept fields (validated)."""
    choice = {name: getattr(scene, name) for name in CONCEPTS}
    check(choice)
    return Model(tuple(choice.items()))


def copy_function(f: Callable, ns: dict) -> Callable:
    """A copy of ``f`` whose globals are ``ns`` (annotations and names kept: Taichi
    reads them, and its source is found through the unchanged code object)."""
    g = types.FunctionType(f.__code__, ns, f.__name__, f.__defaults__, f.__closure__)
    g.__annotations__ = dict(getattr(f, "__annotations__", {}))
    g.__kwdefaults__ = f.__kwdefaults__
    g.__qualname__ = f.__qualname__
    g.__module__ = f.__module__
    g.__doc__ = f.__doc__
    return g


def namespace(model: Model, functions: dict, wrap: Callable, base: dict) -> dict:
    """Compile ``functions`` (name -> plain function) and the model's formulas into one
    namespace: each copy's globals are the namespace itself, so a call by name reaches
    the wrapped (compiled) version; the model's flags are constants in it.

    ``wrap(name, function)`` compiles one function for a backend (``njit``, ``ti.func``,
    or identity for NumPy); ``base`` supplies the other globals (``math``, ``sqrt``, ...).
    Wrapping happens before any call, and backends resolve names when they compile.
    """
    ns = dict(base)
    ns.update(model.flags())
    plain = dict(model.bindings())
    plain.update(functions)
    for name, f in plain.items():
        ns[name] = wrap(name, copy_function(f, ns))
    return ns


def covering_choices() -> list[dict]:
    """A few complete models that together use every option of every concept (each
    valid): the i-th takes the i-th option of each concept (cycling), and continuity
    density where its diffusion needs it.  The test matrix of the registry."""
    out = []
    for i in range(max(len(c.options) for c in CONCEPTS.values())):
        choice = {name: list(c.options)[i % len(c.options)] for name, c in CONCEPTS.items()}
        if choice["diffusion"] != "none":
            choice["density"] = "continuity"
        check(choice)
        out.append(choice)
    return out


def describe(scene_defaults: dict | None = None) -> list[dict]:
    """Every concept and parameter with its options and descriptions (``sphbench models``);
    ``scene_defaults``: scene name -> {concept: option} to show each scene's default."""
    rows = []
    for name, c in CONCEPTS.items():
        rows.append({
            "concept": name, "cli": c.cli, "help": c.help, "thesis": c.default,
            "defaults": {s: d.get(name) for s, d in (scene_defaults or {}).items()},
            "options": [{"name": o, "description": opt.description}
                        for o, opt in c.options.items()]})
    for name, p in PARAMS.items():
        rows.append({"parameter": name, "cli": p.cli, "help": p.help, "default": p.default,
                     "range": [p.low, p.high],
                     "defaults": {s: d.get(name) for s, d in (scene_defaults or {}).items()}})
    return rows
