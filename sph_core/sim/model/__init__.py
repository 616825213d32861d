"""The model registry: every modelling choice of a run, by name, resolved in one place.

A *concept* (kernel, EOS, density, diffusion, viscosity, boundary, wall slip, pressure
form) is a Scene field naming one of its *options*.  An option binds a few scalar
formulas to the names the pair terms of :mod:`sph_core.sim.physics` call (``kernel_w``,
``eos_pressure``, ...), sets compile-time flags (``CONTINUITY``, ``MIRROR``, ...) and
gives the scene-derived constants it needs.  :func:`resolve` turns a Scene into a
:class:`Model`; each driver compiles the physics once per model with those names bound
(:func:`namespace`), so no kernel branches on an option at run time.

Adding an option: write its formulas in the concept's module, add one ``Option`` entry
to that module's table, and a property test.  The CLI, ``sphbench models``, the Scene's
validation, the analysis vocabulary and the test matrix read the tables.  The rules an
option follows (checked by :func:`self_check`, run by the test suite):

- every option of a concept binds the same names, sets the same flags and gives the
  same coefficients and host functions, so no caller needs to know which one it has;
- the formulas an option binds under a name take the same arguments as every other
  option's: the per-pair values, then ``P``, the step's constants
  (:class:`~sph_core.sim.physics.StepParams`: its base fields and every option's
  coefficients, read as ``P.h``, ``P.k``, ``P.w_c``, ...; every field read exists), so
  a new constant reaches the formulas without a new argument;
- a formula is scalar arithmetic with no ``if`` on its arguments (it runs elementwise
  on NumPy arrays in the reference, and is compiled by Numba and Taichi);
- a formula that calls another formula calls it by a name that some option binds;
- a kernel is zero at the edge of its support, r = h.

Nothing outside this package compares an option's name: callers read its flags
(``Model.flag``), coefficients (``Model.coefficients``) and host functions
(``Model.host``).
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
    ``coefficients``: StepParams field -> function of the scene (SI units; a kernel's
    read ``scene.h`` only), so a new constant is written in its option's module alone
    (the formulas read it as ``P.<field>``);
    ``host``: name -> plain-Python function of the option that the host calls (never
    compiled), e.g. an EOS's inverse for the initial density;
    ``requires``: a flag that some other concept's option must set for this option to
    work (``boundary="dbc"`` needs ``CONTINUITY``: its wall particles carry a density
    only the continuity equation gives them); refused otherwise.
    """

    description: str
    bind: dict = field(default_factory=dict)
    flags: dict = field(default_factory=dict)
    coefficients: dict = field(default_factory=dict)
    host: dict = field(default_factory=dict)
    requires: str = ""  # a flag another concept's option must set for this option to work


from sph_core.sim.model import boundary, density, eos, kernels, pressure, viscosity  # noqa: E402


@dataclass(frozen=True)
class Concept:
    field: str  # Scene field (JSON key); CLI option --field-with-dashes
    help: str
    options: dict  # option name -> Option
    default: str  # the thesis's choice
    requires: str = ""  # a flag another concept's option must set for this concept's
    #                     non-default options to have any effect (refused otherwise)

    @property
    def cli(self) -> str:
        return "--" + self.field.replace("_", "-")


CONCEPTS: dict[str, Concept] = {
    c.field: c
    for c in (
        Concept("kernel", "smoothing kernel", kernels.OPTIONS, "muller"),
        Concept("eos", "equation of state", eos.OPTIONS, "linear"),
        Concept("density", "density: summation or continuity equation", density.DENSITY, "summation"),
        Concept(
            "diffusion", "density diffusion (with continuity density)", density.DIFFUSION, "none", requires="CONTINUITY"
        ),
        Concept("viscosity", "viscosity model", viscosity.OPTIONS, "laplacian"),
        Concept("boundary", "walls", boundary.OPTIONS, "collide"),
        Concept("wall_slip", "wall ghosts' velocity (mirror, Adami)", boundary.SLIP, "free", requires="GHOST_VELOCITY"),
        Concept("pressure_form", "pressure term (the others reproduce failures)", pressure.OPTIONS, "symmetric"),
    )
}


@dataclass(frozen=True)
class Param:
    """A numeric model parameter (Scene field): default and admissible range."""

    field: str
    default: float
    low: float
    high: float
    help: str
    requires: str = ""  # the flag without which a non-default value has no effect

    @property
    def cli(self) -> str:
        return "--" + self.field.replace("_", "-")


PARAMS: dict[str, Param] = {
    p.field: p
    for p in (
        Param("delta", 0.1, 0.0, 1.0, "density diffusion coefficient delta (diffusion != none)", requires="DIFFUSION"),
        Param(
            "alpha",
            0.02,
            0.0,
            1.0,
            "artificial viscosity alpha (viscosity = artificial)",
            requires="ARTIFICIAL_VISCOSITY",
        ),
    )
}

# Presets: named complete models.  "thesis" is Moraitou (2026) / Müller et al. (2003).
PRESETS: dict[str, dict] = {
    "thesis": {name: c.default for name, c in CONCEPTS.items()},
}


def setters(flag: str) -> str:
    """The options that set ``flag``, in words: "density='continuity'",
    "boundary in ['mirror', 'mirror-hydrostatic']"."""
    parts = []
    for name, concept in CONCEPTS.items():
        names = [o for o, opt in concept.options.items() if opt.flags.get(flag)]
        if names:
            parts.append(f"{name}={names[0]!r}" if len(names) == 1 else f"{name} in {names}")
    return " or ".join(parts) or f"an option that sets {flag}"


def _flags(choice: dict) -> dict:
    out = {}
    for name, concept in CONCEPTS.items():
        out.update(concept.options[choice.get(name, concept.default)].flags)
    return out


def check(choice: dict, params: dict | None = None) -> None:
    """ValueError for an unknown option, or for an option or a parameter value (in
    ``params``: PARAMS field -> value) that has no effect in this model: a non-default
    option of a concept whose ``requires`` flag no chosen option sets (diffusion with
    summation density, no-slip without mirror or Adami walls), or a non-default
    parameter likewise; or an option whose own ``requires`` flag no chosen option sets
    (DBC walls with summation density)."""
    for name, concept in CONCEPTS.items():
        value = choice.get(name, concept.default)
        if value not in concept.options:
            raise ValueError(f"{name} must be one of {list(concept.options)}, got {value!r}")
    flags = _flags(choice)
    for name, concept in CONCEPTS.items():
        value = choice.get(name, concept.default)
        if concept.requires and value != concept.default and not flags.get(concept.requires):
            raise ValueError(f"{name}={value!r} needs {setters(concept.requires)} (it has no effect otherwise)")
        needs = concept.options[value].requires
        if needs and not flags.get(needs):
            raise ValueError(f"{name}={value!r} needs {setters(needs)}")
    for name, value in (params or {}).items():
        par = PARAMS[name]
        if not par.low <= value <= par.high:
            raise ValueError(f"{name} must be in [{par.low:g}, {par.high:g}], got {value}")
        if par.requires and value != par.default and not flags.get(par.requires):
            raise ValueError(
                f"{name}={value:g} needs {setters(par.requires)} "
                f"(it has no effect otherwise; the default is {par.default:g})"
            )


def _setter(flag: str, exclude: str) -> tuple[str, str] | None:
    """(concept, option): the first option of a concept other than ``exclude`` that sets ``flag``."""
    for name, c in CONCEPTS.items():
        setter = next((o for o, opt in c.options.items() if opt.flags.get(flag)), None)
        if setter is not None and name != exclude:
            return name, setter
    return None


def prerequisites(concept: str, option: str) -> dict:
    """The smallest choice in which ``option`` of ``concept`` has an effect: the option
    plus, where the concept or the option ``requires`` a flag, the first option of
    another concept that sets it."""
    choice = {concept: option}
    flags = []
    if CONCEPTS[concept].requires and option != CONCEPTS[concept].default:
        flags.append(CONCEPTS[concept].requires)
    if CONCEPTS[concept].options[option].requires:
        flags.append(CONCEPTS[concept].options[option].requires)
    for flag in flags:
        found = _setter(flag, concept)
        if found is not None:
            choice[found[0]] = found[1]
    return choice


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

    def flag(self, name: str) -> bool:
        """Whether the model's options set compile-time flag ``name`` (KeyError for a
        flag no concept has)."""
        flags = self.flags()
        if name not in flags:
            raise KeyError(f"no option sets a flag {name!r}; flags: {sorted(flags)}")
        return bool(flags[name])

    def coefficients(self, scene) -> dict:
        """StepParams field -> value (SI) of every coefficient the model's options give."""
        out = {}
        for concept, name in self.choice:
            for field_, f in CONCEPTS[concept].options[name].coefficients.items():
                out[field_] = f(scene)
        return out

    def host(self, name: str) -> Callable:
        """The host function ``name`` of the model's options (KeyError if none has it)."""
        for concept, option in self.choice:
            fn = CONCEPTS[concept].options[option].host.get(name)
            if fn is not None:
                return fn
        raise KeyError(f"no option of the model gives a host function {name!r}")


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
    density where its diffusion or its boundary needs it.  A concept that needs a flag
    which only replacing another non-default option of the row would give (no slip
    beside DBC walls) falls back to its default.  The test matrix of the registry."""
    out = []
    for i in range(max(len(c.options) for c in CONCEPTS.values())):
        choice = {name: list(c.options)[i % len(c.options)] for name, c in CONCEPTS.items()}
        for name, c in CONCEPTS.items():  # an option's own needed flag first
            needs = c.options[choice[name]].requires
            if needs and not _flags(choice).get(needs):
                choice.update(prerequisites(name, choice[name]))
        for name, c in CONCEPTS.items():  # a needed flag: the first option that sets it,
            if c.requires and choice[name] != c.default and not _flags(choice).get(c.requires):
                found = _setter(c.requires, name)  # unless that replaces a chosen option
                if found is not None and choice[found[0]] != CONCEPTS[found[0]].default:
                    choice[name] = c.default
                else:
                    choice.update(prerequisites(name, choice[name]))
        check(choice)
        out.append(choice)
    return out


def describe(scene_defaults: dict | None = None) -> list[dict]:
    """Every concept and parameter with its options and descriptions (``sphbench models``);
    ``scene_defaults``: scene name -> {concept: option} to show each scene's default."""
    rows = []
    for name, c in CONCEPTS.items():
        rows.append(
            {
                "concept": name,
                "cli": c.cli,
                "help": c.help,
                "thesis": c.default,
                "defaults": {s: d.get(name) for s, d in (scene_defaults or {}).items()},
                "options": [{"name": o, "description": opt.description} for o, opt in c.options.items()],
            }
        )
    for name, p in PARAMS.items():
        rows.append(
            {
                "parameter": name,
                "cli": p.cli,
                "help": p.help,
                "default": p.default,
                "range": [p.low, p.high],
                "defaults": {s: d.get(name) for s, d in (scene_defaults or {}).items()},
            }
        )
    return rows


# host-side names a formula may read besides the names the options bind
BACKEND_NAMES = frozenset({"sqrt"})


def _arguments(f: Callable) -> tuple:
    """The names of ``f``'s arguments, in order."""
    return f.__code__.co_varnames[: f.__code__.co_argcount]


def _globals_read(f: Callable) -> set:
    """The global names ``f`` reads (the formulas it calls; ``P.h`` is an attribute)."""
    import dis

    return {i.argval for i in dis.get_instructions(f) if i.opname in ("LOAD_GLOBAL", "LOAD_NAME")}


def _params_read(f: Callable) -> set:
    """The fields ``f`` reads of its argument ``P`` (``P.h`` -> "h")."""
    import dis

    ins = list(dis.get_instructions(f))
    return {
        b.argval
        for a, b in zip(ins, ins[1:])
        if a.opname == "LOAD_FAST" and a.argval == "P" and b.opname == "LOAD_ATTR"
    }


def _branches(f: Callable) -> list[str]:
    """The jump instructions of ``f``'s bytecode (an ``if``, ``and``/``or``, a loop)."""
    import dis

    return [i.opname for i in dis.get_instructions(f) if "JUMP" in i.opname]


# The fields every model has (scene geometry and base constants); the options add theirs
# (``Option.coefficients``, e.g. a kernel's w_c and grad_c), so an option's new constant
# is written in its own module only.
BASE_FIELDS = (
    "h",
    "h2",
    "mass",
    "rho0",
    "k",
    "dt",
    "gx",
    "gy",
    "gz",
    "lo_x",
    "lo_y",
    "lo_z",
    "hi_x",
    "hi_y",
    "hi_z",
    "vb_x",
    "vb_y",
    "vb_z",
    "damping",
    "offset",
    "eta2",
)  # (0.1 h')^2, regularises the 1/r^2 terms


def step_fields() -> tuple:
    """The fields of :class:`~sph_core.sim.physics.StepParams`: :data:`BASE_FIELDS`, then
    every coefficient the options give, in the registry's order."""
    names = []
    for concept in CONCEPTS.values():
        for option in concept.options.values():
            names += [f for f in option.coefficients if f not in names and f not in BASE_FIELDS]
    return BASE_FIELDS + tuple(names)


def self_check() -> list[str]:
    """The rules every option follows (see the module docstring); returns the breaches
    in words (empty when all hold).  Run by the test suite."""
    import math

    fields = set(step_fields())
    out = []
    for cname, concept in CONCEPTS.items():
        opts = concept.options
        if concept.default not in opts:
            out.append(f"{cname}: default {concept.default!r} is not an option")
        for part in ("flags", "coefficients", "host"):
            shapes = {o: sorted(getattr(opt, part)) for o, opt in opts.items()}
            if len({tuple(v) for v in shapes.values()}) > 1:
                out.append(f"{cname}: its options give different {part}: {shapes}")
        common = set.intersection(*(set(opt.bind) for opt in opts.values()))
        if not common:
            out.append(f"{cname}: its options bind no name in common")
        for bname in sorted(common):
            args = {o: _arguments(opt.bind[bname]) for o, opt in opts.items()}
            if len(set(args.values())) > 1:
                out.append(f"{cname}: its options' {bname} take different arguments: {args}")
        if concept.requires and not any(
            opt.flags.get(concept.requires) for c in CONCEPTS.values() for opt in c.options.values()
        ):
            out.append(f"{cname}: requires flag {concept.requires!r}, which no option sets")
        for oname, opt in opts.items():
            where = f"{cname}={oname}"
            if opt.requires and not any(
                o.flags.get(opt.requires) for c in CONCEPTS.values() if c is not concept for o in c.options.values()
            ):
                out.append(f"{where}: requires flag {opt.requires!r}, which no other concept's option sets")
            called = set()
            for bname, f in opt.bind.items():
                if _branches(f):
                    out.append(f"{where}: formula {bname} ({f.__name__}) branches: {sorted(set(_branches(f)))}")
                called |= _globals_read(f)
                unknown = _globals_read(f) - set(opt.bind) - BACKEND_NAMES
                if unknown:
                    out.append(f"{where}: formula {bname} calls {sorted(unknown)}, which the option does not bind")
                missing = _params_read(f) - fields
                if missing:
                    out.append(f"{where}: formula {bname} reads P.{', P.'.join(sorted(missing))}: no StepParams field")
            helpers = set(opt.bind) - common - called
            if helpers:
                out.append(
                    f"{where}: binds {sorted(helpers)}, which no formula of it calls "
                    f"and its concept's other options do not bind"
                )
    for oname, opt in CONCEPTS["kernel"].options.items():
        if not {"w_c", "grad_c"} <= set(opt.coefficients):
            out.append(f"kernel={oname}: needs the coefficients w_c and grad_c")
            continue
        ns = {"sqrt": math.sqrt}
        h = 0.7
        at = types.SimpleNamespace(h=h)
        P = types.SimpleNamespace(h=h, h2=h * h, **{f: c(at) for f, c in opt.coefficients.items()})
        w = g = 0.0
        try:
            w = copy_function(opt.bind["kernel_w"], ns)(h * h, P)
            g = copy_function(opt.bind["kernel_grad"], ns)(h, h * h, P)
        except (NameError, TypeError, AttributeError) as exc:  # a breach named above
            out.append(f"kernel={oname}: cannot be evaluated ({exc})")
        if abs(w) > 1e-12 or abs(g) > 1e-12:
            out.append(f"kernel={oname}: not zero at r = h (W = {w:g}, grad factor = {g:g})")
    for pname, par in PARAMS.items():
        if not par.low <= par.default <= par.high:
            out.append(f"parameter {pname}: default {par.default} outside [{par.low}, {par.high}]")
        if par.requires and not any(
            opt.flags.get(par.requires) for c in CONCEPTS.values() for opt in c.options.values()
        ):
            out.append(f"parameter {pname}: requires flag {par.requires!r}, which no option sets")
    return out
