"""Named scenes.  Each factory returns a validated :class:`~sph_core.sim.scene.Scene`."""

from __future__ import annotations

import math
from collections.abc import Callable

from sph_core.sim import model, physics
from sph_core.sim.scene import Scene

# Defaults of the thesis cube (thesis 4.1.1 leaves them open; reasons in the README table)
THESIS_CUBE_DEFAULTS = dict(
    h=1.0,  # m: support radius; sets the length scale
    rho0=1000.0,  # kg/m^3: water
    k=10000.0,  # m^2/s^2: c = 100 m/s, c dt / h = 0.5 at dt = 0.005 s
    mu=1000.0,  # Pa s: nu = 1 m^2/s, damps the collapse; viscous dt bound 0.03 s
    dt=0.005,  # s: the thesis's fixed time step
    gravity=(0.0, -9.81, 0.0),
    box_velocity=(0.0, 0.0, 0.0),
    damping=0.5,  # fraction of normal speed kept at a wall
    offset=0.001,  # m: the thesis's collision offset
    spacing_factor=0.95,
    jitter=0.01,  # fraction of the spacing
    seed=0,
    precision="f32",
    hash="prime",
    box_factor=2.0,  # container extent in x and z, in block widths
)


def lattice_mass(rho0: float, h: float, spacing: float, kernel: str = "muller") -> float:
    """Particle mass that gives the cubic lattice density rho0 with ``kernel`` (self term
    included)."""
    return rho0 / physics.lattice_density_sum(h, spacing, kernel)


# Scene fields a factory passes through unchanged (the rest it derives: box, block, ...):
# every model concept and parameter of the registry among them
TUNABLE = {"mass", "table_size", "gravity_ramp_s", "dt_mode", "cfl", "skin", *model.CONCEPTS, *model.PARAMS}


def thesis_cube(n: int = 5000, **overrides) -> Scene:
    """The thesis's timing scene (4.1.1): a cube of fluid resting on the container floor.

    ``m = ceil(n^(1/3))`` lattice sites per axis at ``spacing_factor * h``,
    centred in x and z; the lowest layer half a spacing above the floor.  The
    container grows with n: in x and z it spans ``box_factor`` block widths,
    in y twice the block height, so the block always fits and has room to
    spread.  The mass is calibrated so the lattice density is rho0.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    p = dict(THESIS_CUBE_DEFAULTS)
    unknown = sorted(set(overrides) - set(p) - TUNABLE)
    if unknown:
        raise ValueError(f"unknown thesis-cube parameter(s): {unknown}")
    p.update(overrides)
    box_factor = float(p.pop("box_factor"))
    if not box_factor >= 1.0:
        raise ValueError(f"box_factor must be >= 1, got {box_factor}")
    h = float(p["h"])
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    spacing = float(p["spacing_factor"]) * h
    m = math.ceil(round(n ** (1.0 / 3.0), 9))
    while m**3 < n:
        m += 1
    width = m * spacing  # block width incl. half a spacing each side
    side = box_factor * width
    height = 2.0 * width
    block_lo = (0.5 * (side - width) + 0.5 * spacing, 0.5 * spacing, 0.5 * (side - width) + 0.5 * spacing)
    mass = p.pop("mass", None)
    if mass is None:
        mass = lattice_mass(float(p["rho0"]), h, spacing, p.get("kernel", "muller"))
    return Scene(
        name="thesis-cube",
        n=n,
        mass=mass,
        box_min=(0.0, 0.0, 0.0),
        box_max=(side, height, side),
        block_min=block_lo,
        block_counts=(m, m, m),
        **p,
    )


def _lattice_counts(n: int, nx: int, nz: int) -> int:
    """Layers needed to hold n particles at nx * nz per layer."""
    return -(-n // (nx * nz))


# The still tank's default model: the cheapest rung of the ladder sweep that meets both
# of its tolerances (sph_core.study.ladder.ladder_rungs; the report's cheapest-model table)
HYDROSTATIC_MODEL = dict(
    kernel="wendland-c2",
    spacing_factor=1.0 / 3.0,
    density="continuity",
    diffusion="fourtakas",
    boundary="mirror-hydrostatic",
    gravity_ramp_s=0.0,
)


# The still tank's stiffness follows its depth: k = 10^4 m^2/s^2 (the thesis's) up to this
# many layers of water, k proportional to the layers beyond, and the fixed dt shrinking as
# 1/c, so that c dt / h and the compression rho0 g H / (rho0 c^2) of the bottom layer stay
# those of the N = 1000 tank at every N (c >= 10 sqrt(2 g H) for h/dx >= 2)
HYDROSTATIC_LAYERS = 10


def hydrostatic(n: int = 1000, **overrides) -> Scene:
    """Water at rest in a tank (validation: analytic pressure p = rho0 g depth).

    A cubic lattice of ``m = ceil(n^(1/3))`` sites per side fills the tank's
    floor from wall to wall (x and z walls half a spacing from the outer
    particles), so the water cannot spread; the tank is twice as high as the
    water.  The default model is :data:`HYDROSTATIC_MODEL`: the Wendland C2 kernel at
    h = 3 spacings, continuity density from the hydrostatic initial density with
    Fourtakas diffusion, hydrostatic mirror ghosts, full gravity from the start, the
    thesis's fixed dt.  Beyond :data:`HYDROSTATIC_LAYERS` layers of water the stiffness
    k grows with the layers and dt shrinks as 1 / sqrt(k) (where neither is given).
    Other parameters as the thesis cube; any of them can be overridden.
    """
    for key, value in HYDROSTATIC_MODEL.items():
        overrides.setdefault(key, value)
    cube = thesis_cube(n, **overrides)
    spacing = cube.spacing
    m = cube.block_counts[0]
    width = m * spacing
    layers = _lattice_counts(n, m, m)
    depth = layers * spacing
    scale = {}
    if "k" not in overrides:
        stiffer = max(1.0, layers / HYDROSTATIC_LAYERS)
        scale["k"] = cube.k * stiffer
        if "dt" not in overrides:
            scale["dt"] = cube.dt / math.sqrt(stiffer)
    return cube.replace(
        **scale,
        name="hydrostatic",
        box_max=(width, 2.0 * depth + spacing, width),
        block_min=(0.5 * spacing, 0.5 * spacing, 0.5 * spacing),
        extra={"depth": depth},
    )


MARTIN_MOYCE_A = 0.05715  # m: column width of Martin & Moyce (1952)


def dam_break(n: int | None = None, resolution: int = 20, **overrides) -> Scene:
    """The Martin & Moyce (1952) collapse of a water column a wide and 2a high.

    ``resolution`` particles across the width a = 0.05715 m, 2 x resolution up,
    ``slab`` (default 8) layers in z between two walls: a thick slab with walls
    standing in for the 2D experiment.  The column rests against the wall at
    x = 0 (``wall_x``); the flow runs towards +x, y is up with the bed at y = 0;
    the tank is 6a long and 3a high.  Spacing a / resolution, h = spacing /
    spacing_factor.  Defaults differ from the thesis cube where the scene needs it:
    spacing_factor 0.5 (h = 2 spacings, ~30 neighbours); ``eos="clamped"``
    (p >= 0: with the linear EOS the kernel deficit at the walls and the free
    surface puts the column's corners in tension); k such that
    c = 10 sqrt(2 g 2a) (compression (v/c)^2 ~ 1 % at the collapse speed);
    mu = 0.1 Pa s; adaptive time step (the fixed 0.005 s is far above the CFL
    bound at this h); mirror walls (ghost particles, ``boundary="mirror"``).
    ``n`` follows from the resolution (resolution * 2 resolution * slab) and may not
    be given.
    """
    if n is not None:
        raise ValueError("dam-break: the particle count follows from --resolution; do not give n")
    if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 2:
        raise ValueError(f"resolution must be an integer >= 2, got {resolution!r}")
    slab = overrides.pop("slab", 8)
    if not isinstance(slab, int) or slab < 1:
        raise ValueError(f"slab must be a positive integer, got {slab!r}")
    a = MARTIN_MOYCE_A
    g = 9.81
    p = dict(THESIS_CUBE_DEFAULTS)
    p.pop("box_factor")
    p.update(
        k=(10.0 * math.sqrt(2.0 * g * 2.0 * a)) ** 2,
        mu=0.1,
        dt_mode="adaptive",
        spacing_factor=0.5,
        eos="clamped",
        boundary="mirror",
    )
    unknown = sorted(set(overrides) - set(p) - TUNABLE - {"h"})
    if unknown:
        raise ValueError(f"unknown dam-break parameter(s): {unknown}")
    p.update(overrides)
    spacing = a / resolution
    h = spacing / float(p["spacing_factor"])
    p["h"] = h
    counts = (resolution, 2 * resolution, slab)
    n = counts[0] * counts[1] * counts[2]
    mass = p.pop("mass", None)
    if mass is None:
        mass = lattice_mass(float(p["rho0"]), h, spacing, p.get("kernel", "muller"))
    return Scene(
        name="dam-break",
        n=n,
        mass=mass,
        box_min=(0.0, 0.0, 0.0),
        box_max=(6.0 * a, 3.0 * a, slab * spacing),
        block_min=(0.5 * spacing, 0.5 * spacing, 0.5 * spacing),
        block_counts=counts,
        extra={"a": a, "wall_x": 0.0, "resolution": resolution},
        **p,
    )


# SPHERIC Test 2's default model (Kleefsman et al. 2005; the case's constants and
# measurements: sph_core.sim.spheric): walls and the box as DBC wall particles, which
# need continuity density; Wendland C2 at h = 2 spacings, Tait's EOS, artificial
# viscosity, Fourtakas density diffusion
SPHERIC_MODEL = dict(
    kernel="wendland-c2",
    spacing_factor=0.5,
    eos="tait",
    density="continuity",
    diffusion="fourtakas",
    viscosity="artificial",
    boundary="dbc",
)
SPHERIC_DX = 0.02  # m: the test's usual resolution (about 80,000 fluid particles)
# numba-parallel's Verlet-list skin for it, in h: the list of pairs within 1.2 h is rebuilt
# when a particle has moved 0.1 h, every few tens of adaptive steps (the same pairs within h
# as a search every step; docs/drivers.md has the measured saving)
SPHERIC_SKIN = 0.2
# its cell keys: linear (cells in row order, the particle data sorted along x, y, z, the
# Verlet list built cell by cell), not the thesis's prime hash, which scatters neighbouring
# cells through memory (docs/drivers.md has the measured step of each)
SPHERIC_HASH = "linear"


def spheric_column(dx: float) -> tuple[tuple[int, int, int], tuple[float, float, float]]:
    """The lattice that fills SPHERIC Test 2's water column exactly at spacing about ``dx``
    (m): per axis of the project's frame (x along the tank, y up, z across) the sites
    ``max(1, round(L / dx))`` and their spacing ``L / sites`` for the column's extent L
    (1.228, 0.55 and 1.0 m), so the sites' cells tile the column: its depth, front face
    (x = 1.992 m) and volume are the experiment's at every dx, and no spacing differs
    from dx by more than dx / (2 L) of it (1.8 % at dx 0.04 m).  Returns (counts,
    spacings)."""
    from sph_core.sim import spheric

    lo, hi = (spheric.to_scene(c) for c in spheric.COLUMN)
    extent = [b - a for a, b in zip(lo, hi)]
    counts = tuple(max(1, round(e / dx)) for e in extent)
    return counts, tuple(e / c for e, c in zip(extent, counts))


def spheric_test2(n: int | None = None, dx: float = SPHERIC_DX, **overrides) -> Scene:
    """SPHERIC benchmark Test 2, the MARIN dam break with a box obstacle (Kleefsman et
    al. 2005), in the project's y-up frame (x along the tank, y up, z across).

    A 3.22 x 1 x 1 m tank (open top: its walls are particles up to y = 1 m, the box
    collisions hold the lid); the water column at rest against the far wall x = 3.22,
    1.228 m long, 0.55 m deep (``depth``) and 1 m across, filled exactly by the lattice of
    :func:`spheric_column` (spacing ``dx`` m, adjusted per axis by at most dx / (2 L));
    the box obstacle x in [0.6635, 0.8245], y up to 0.161, z in [0.2955, 0.6985] m,
    filled with wall particles aligned with its own faces (:mod:`sph_core.sim.walls`).
    h = dx / spacing_factor; the sound speed c0 = 10 sqrt(2 g H) with H = 0.55 m (ten
    times the fastest free-fall speed of the column: density changes of about 1 %), so k =
    c0^2; water's viscosity mu = 1e-3 Pa s and rho0 = 1000 kg/m^3; the adaptive time step
    under dt = 1 ms; numba-parallel's Verlet-list skin :data:`SPHERIC_SKIN` h (the other
    drivers search every step); linear cell keys (:data:`SPHERIC_HASH`).  Each particle
    carries rho0 times its lattice cell's volume, so the fluid is the experiment's 675.4
    kg of water (the box needs wall particles, and they need continuity density, which
    starts from the hydrostatic density: no kernel-calibrated mass is needed to start at
    rest).  The model defaults to :data:`SPHERIC_MODEL`; any of it can be overridden.
    ``n`` follows from ``dx`` and may not be given.
    """
    from sph_core.sim import spheric

    if n is not None:
        raise ValueError("spheric-test2: the particle count follows from --dx; do not give n")
    if isinstance(dx, bool) or not isinstance(dx, (int, float)) or not math.isfinite(dx) or not 0.002 <= dx <= 0.1:
        raise ValueError(f"dx must be a number of metres in [0.002, 0.1], got {dx!r}")
    dx = float(dx)
    p = dict(THESIS_CUBE_DEFAULTS)
    p.pop("box_factor")
    depth_nominal = spheric.COLUMN[1][2]
    c0 = 10.0 * math.sqrt(2.0 * spheric.G * depth_nominal)
    p.update(
        SPHERIC_MODEL,
        k=c0 * c0,
        mu=1.0e-3,
        dt=1.0e-3,
        dt_mode="adaptive",
        jitter=0.0,
        rho0=spheric.RHO0,
        hash=SPHERIC_HASH,
    )
    unknown = sorted(set(overrides) - set(p) - TUNABLE)
    if unknown:
        raise ValueError(f"unknown spheric-test2 parameter(s): {unknown}")
    p.update(overrides)
    p["h"] = dx / float(p["spacing_factor"])
    p.setdefault("skin", SPHERIC_SKIN * p["h"])
    tank = spheric.to_scene(spheric.TANK)
    counts, spacings = spheric_column(dx)
    lo_col = spheric.to_scene(spheric.COLUMN[0])
    mass = p.pop("mass", None)
    if mass is None:
        mass = float(p["rho0"]) * math.prod(spacings)
    lo, hi = spheric.BOX
    return Scene(
        name="spheric-test2",
        n=math.prod(counts),
        mass=mass,
        box_min=(0.0, 0.0, 0.0),
        box_max=tank,
        block_min=tuple(c + 0.5 * d for c, d in zip(lo_col, spacings)),
        block_counts=counts,
        block_spacing=spacings,
        obstacles=((spheric.to_scene(lo), spheric.to_scene(hi)),),
        extra={"depth": counts[1] * spacings[1]},
        **p,
    )


SCENES: dict[str, Callable[..., Scene]] = {
    "thesis-cube": thesis_cube,
    "hydrostatic": hydrostatic,
    "dam-break": dam_break,
    "spheric-test2": spheric_test2,
}
# the scenes whose particle count follows from a size option instead of n (CLI --<option>)
SIZE_OPTIONS = {"dam-break": "resolution", "spheric-test2": "dx"}


def make_scene(name: str, n: int | None = None, **overrides) -> Scene:
    """Build scene ``name``; ``ValueError`` for an unknown name or parameter."""
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; choose from {', '.join(SCENES)}")
    if n is None:
        return SCENES[name](**overrides)
    return SCENES[name](n, **overrides)


def scene_models() -> dict[str, dict]:
    """Each named scene's default model: scene -> {concept or parameter: value}."""
    keys = (*model.CONCEPTS, *model.PARAMS)
    return {name: {k: getattr(factory(), k) for k in keys} for name, factory in SCENES.items()}
