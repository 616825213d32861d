"""Named scenes.  Each factory returns a validated :class:`~sph_core.scene.Scene`."""
from __future__ import annotations

import math
from typing import Callable

from . import physics
from .scene import Scene

# Defaults of the thesis cube (thesis 4.1.1 leaves them open; reasons in the README table)
THESIS_CUBE_DEFAULTS = dict(
    h=1.0,              # m: support radius; sets the length scale
    rho0=1000.0,        # kg/m^3: water
    k=10000.0,          # m^2/s^2: c = 100 m/s, c dt / h = 0.5 at dt = 0.005 s
    mu=1000.0,          # Pa s: nu = 1 m^2/s, damps the collapse; viscous dt bound 0.03 s
    dt=0.005,           # s: the thesis's fixed time step
    gravity=(0.0, -9.81, 0.0),
    box_velocity=(0.0, 0.0, 0.0),
    damping=0.5,        # fraction of normal speed kept at a wall
    offset=0.001,       # m: the thesis's collision offset
    spacing_factor=0.95,
    jitter=0.01,        # fraction of the spacing
    seed=0,
    precision="f32",
    hash="prime",
    box_factor=2.0,     # container extent in x and z, in block widths
)


def lattice_mass(rho0: float, h: float, spacing: float) -> float:
    """Particle mass that gives the cubic lattice density rho0 (self term included)."""
    return rho0 / physics.lattice_density_sum(h, spacing)


# Scene fields a factory passes through unchanged (the rest it derives: box, block, ...)
TUNABLE = {"mass", "table_size", "gravity_ramp_s", "dt_mode", "cfl", "pressure_form"}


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
        mass = lattice_mass(float(p["rho0"]), h, spacing)
    return Scene(name="thesis-cube", n=n, mass=mass, box_min=(0.0, 0.0, 0.0),
                 box_max=(side, height, side), block_min=block_lo, block_counts=(m, m, m), **p)


SCENES: dict[str, Callable[..., Scene]] = {
    "thesis-cube": thesis_cube,
}


def make_scene(name: str, n: int, **overrides) -> Scene:
    """Build scene ``name`` with ``n`` particles; ``ValueError`` for an unknown name."""
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; choose from {', '.join(SCENES)}")
    return SCENES[name](n, **overrides)
