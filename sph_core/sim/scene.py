"""`Scene`: every parameter of a run, in SI units, validated and JSON-serialisable."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sph_core.sim import model as _model
from sph_core.sim.grid import HASHES, default_table_size

PRECISIONS = {"f32": np.float32, "f64": np.float64}
DT_MODES = ("fixed", "adaptive")
# scene-specific metadata, stored at the top level of the JSON (e.g. the dam-break column)
EXTRA_KEYS = {
    "a": "column width (m)",
    "wall_x": "x of the wall the column rests on (m)",
    "depth": "initial water depth (m)",
    "resolution": "particles across the column",
}

Vec3 = tuple[float, float, float]
Box = tuple[Vec3, Vec3]  # (min corner, max corner)
MAX_N = 2**31 - 1  # particle indices are 32-bit in the Taichi drivers


def _is_number(value: Any) -> bool:
    """A real number as JSON or NumPy gives it: not a bool, not a string."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _is_integer(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _vec3(name: str, value: Any) -> Vec3:
    if not isinstance(value, (tuple, list, np.ndarray)) or not all(_is_number(c) for c in value):
        raise ValueError(f"{name} must be a 3-vector of numbers, got {value!r}")
    if len(value) != 3:
        raise ValueError(f"{name} must have 3 components, got {value!r}")
    vec = tuple(float(c) for c in value)
    if not all(math.isfinite(c) for c in vec):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return vec  # type: ignore[return-value]


def _boxes(name: str, value: Any) -> tuple[Box, ...]:
    """``value`` as a tuple of boxes ((x0, y0, z0), (x1, y1, z1)) of floats, each with
    min < max on every axis; ``ValueError`` naming ``name`` (and the box) otherwise."""
    shape = "a list of boxes [[x0, y0, z0], [x1, y1, z1]]"
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (tuple, list)):
        raise ValueError(f"{name} must be {shape}, got {value!r}")
    boxes = []
    for i, box in enumerate(value):
        if isinstance(box, np.ndarray):
            box = box.tolist()
        if not isinstance(box, (tuple, list)) or len(box) != 2:
            raise ValueError(f"{name}[{i}] must be a box [[x0, y0, z0], [x1, y1, z1]], got {box!r}")
        lo, hi = _vec3(f"{name}[{i}] min corner", box[0]), _vec3(f"{name}[{i}] max corner", box[1])
        if not all(a < b for a, b in zip(lo, hi)):
            raise ValueError(f"{name}[{i}] must have min < max on every axis, got {[list(lo), list(hi)]}")
        boxes.append((lo, hi))
    return tuple(boxes)


@dataclass(frozen=True)
class Scene:
    """A complete, validated description of one simulation.

    Units are SI: metres, kilograms, seconds; ``k`` in m^2/s^2 (p = k (rho - rho0)
    in Pa), ``mu`` in Pa s.  The initial state is a lattice of ``n`` particles with
    ``spacing_factor * h`` between sites (cubic; or ``block_spacing``, one spacing per
    axis in m, for a block that must fill a given box exactly), filled x first, then z,
    then y (bottom layer first), starting at ``block_min``, with ``block_counts``
    sites per axis and a seeded uniform jitter of ``jitter * spacing`` per
    coordinate.  Particles start at rest.

    Model options (defaults = the thesis's algorithm): ``hash`` (cell key),
    ``table_size``, ``skin`` (numba-parallel's Verlet-list skin, m; 0 = a new
    neighbour list every step), ``gravity_ramp_s``, ``dt_mode``/``cfl`` (adaptive time step),
    and one option per concept of the model registry (:mod:`sph_core.sim.model`:
    ``kernel``, ``eos``, ``density``, ``diffusion``, ``viscosity``, ``boundary``,
    ``wall_slip``, ``pressure_form``) with its parameters ``delta`` (density
    diffusion) and ``alpha`` (artificial viscosity).
    ``extra`` holds scene metadata (``a``, ``wall_x``, ...) stored at the top
    level of the JSON.

    ``obstacles``: solid axis-aligned boxes ((x0, y0, z0), (x1, y1, z1)) in the
    container (m, the scene's y-up frame), each inside it and clear of the initial
    fluid block (its lattice cells: every site with half a spacing around it); default
    none.  Only a boundary option made of particles can hold them (its registry flag
    ``PARTICLE_WALLS``; :mod:`sph_core.sim.walls` places the particles), so any other
    boundary with obstacles is refused.

    Construction validates every field and raises ``ValueError`` naming the
    field and the offending value.
    """

    name: str
    n: int
    h: float
    mass: float
    rho0: float
    k: float
    mu: float
    dt: float
    gravity: Vec3
    box_min: Vec3
    box_max: Vec3
    box_velocity: Vec3
    damping: float
    offset: float
    spacing_factor: float
    jitter: float
    seed: int
    block_min: Vec3
    block_counts: tuple[int, int, int]
    # the lattice's spacing per axis (m); () = the cubic spacing_factor * h on every axis
    block_spacing: tuple = ()
    precision: str = "f32"
    hash: str = "prime"
    table_size: int = 0  # 0: default_table_size(n), resolved on construction
    gravity_ramp_s: float = 0.0  # gravity grows linearly from 0 over this time (0: at once)
    dt_mode: str = "fixed"  # "adaptive": min(dt, CFL, viscous, force bounds) every step
    cfl: float = 1.0  # multiplies the three time-step bounds in adaptive mode
    # numba-parallel: Verlet-list skin in m (pairs within h + skin, the list rebuilt only when
    # a particle has moved more than skin / 2 since the last build); 0: rebuilt every step
    skin: float = 0.0
    # the model (sph_core.sim.model.CONCEPTS; `sphbench models` lists the options)
    pressure_form: str = "symmetric"
    eos: str = "linear"
    boundary: str = "collide"
    kernel: str = "muller"
    density: str = "summation"
    diffusion: str = "none"
    viscosity: str = "laplacian"
    wall_slip: str = "free"
    delta: float = 0.1  # density diffusion coefficient
    alpha: float = 0.02  # artificial viscosity coefficient
    # solid boxes ((x0, y0, z0), (x1, y1, z1)) in the container, m; need PARTICLE_WALLS
    obstacles: tuple[Box, ...] = ()
    extra: dict = field(default_factory=dict)  # EXTRA_KEYS, flattened into the JSON

    # ------------------------------------------------------------------ checks
    def __post_init__(self) -> None:
        def put(name, value):
            object.__setattr__(self, name, value)

        for name in ("name", "precision", "hash", "dt_mode", "pressure_form", "eos", "boundary"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name} must be a string, got {getattr(self, name)!r}")
        for name in ("gravity", "box_min", "box_max", "box_velocity", "block_min"):
            put(name, _vec3(name, getattr(self, name)))
        for name in (
            "h",
            "mass",
            "rho0",
            "k",
            "mu",
            "dt",
            "damping",
            "offset",
            "spacing_factor",
            "jitter",
            "gravity_ramp_s",
            "cfl",
            "skin",
            "delta",
            "alpha",
        ):
            value = getattr(self, name)
            if not _is_number(value):  # strictly: "0.1" or True is not a number
                raise ValueError(f"{name} must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
            put(name, value)
        for name in ("n", "seed", "table_size"):
            value = getattr(self, name)
            if not _is_integer(value):
                raise ValueError(f"{name} must be an integer, got {value!r}")
            put(name, int(value))
        counts = self.block_counts
        if (
            not isinstance(counts, (tuple, list))
            or len(counts) != 3
            or not all(_is_integer(c) and c >= 1 for c in counts)
        ):
            raise ValueError(f"block_counts must be 3 positive integers, got {counts!r}")
        put("block_counts", tuple(int(c) for c in counts))
        bs = self.block_spacing
        if not isinstance(bs, (tuple, list)) or len(bs) not in (0, 3):
            raise ValueError(f"block_spacing must be empty or 3 spacings in m, got {bs!r}")
        if bs and not all(_is_number(v) and math.isfinite(v) and v > 0 for v in bs):
            raise ValueError(f"block_spacing must be 3 finite numbers > 0 (m), got {bs!r}")
        put("block_spacing", tuple(float(v) for v in bs))

        if self.n < 1:
            raise ValueError(f"n must be >= 1, got {self.n}")
        if self.n > MAX_N:
            raise ValueError(f"n must be <= {MAX_N}, got {self.n}")
        for name in ("h", "mass", "rho0", "dt", "spacing_factor"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("k", "mu", "offset", "gravity_ramp_s", "skin"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.damping <= 1.0:
            raise ValueError(f"damping must be in [0, 1], got {self.damping}")
        if not 0.0 <= self.jitter < 0.5:
            raise ValueError(f"jitter must be in [0, 0.5) (fraction of the spacing), got {self.jitter}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {sorted(PRECISIONS)}, got {self.precision!r}")
        if self.dt_mode not in DT_MODES:
            raise ValueError(f"dt_mode must be one of {list(DT_MODES)}, got {self.dt_mode!r}")
        if self.cfl <= 0:
            raise ValueError(f"cfl must be > 0, got {self.cfl}")
        for name in _model.CONCEPTS:
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name} must be a string, got {getattr(self, name)!r}")
        _model.check(
            {name: getattr(self, name) for name in _model.CONCEPTS},
            {name: getattr(self, name) for name in _model.PARAMS},
        )
        model = _model.resolve(self)
        if model.flag("HYDRO_GHOST") and self.k <= 0:
            raise ValueError(f"boundary={self.boundary!r} needs k > 0, got {self.k}")
        if model.flag("MIRROR"):
            extent = min(hi - lo for lo, hi in zip(self.box_min, self.box_max))
            if extent < 2 * self.h:
                raise ValueError(
                    f"boundary={self.boundary!r} needs a box at least 2 h = {2 * self.h:g} m "
                    f"wide on every axis, got {extent:g} m"
                )
            if any(self.box_velocity):
                raise ValueError(
                    f"boundary={self.boundary!r} needs a static box (box_velocity = 0), got {self.box_velocity}"
                )
        if not isinstance(self.extra, dict):
            raise ValueError(f"extra must be an object, got {self.extra!r}")
        unknown = sorted(set(self.extra) - set(EXTRA_KEYS))
        if unknown:
            raise ValueError(f"unknown scene metadata {unknown}; known: {sorted(EXTRA_KEYS)}")
        for name, value in self.extra.items():
            whole = name == "resolution"
            if not (_is_integer(value) if whole else _is_number(value)) or not math.isfinite(value):
                raise ValueError(f"{name} must be {'an integer' if whole else 'a finite number'}, got {value!r}")
        if self.hash not in HASHES:
            raise ValueError(f"hash must be one of {list(HASHES)}, got {self.hash!r}")
        if self.table_size == 0:
            put("table_size", default_table_size(self.n))
        ts = self.table_size
        if ts < 1 or ts & (ts - 1):
            raise ValueError(f"table_size must be a power of two >= 1 (or 0 for the default), got {ts}")
        for axis in range(3):
            lo, hi = self.box_min[axis], self.box_max[axis]
            if hi <= lo:
                raise ValueError(f"box_max[{axis}] must exceed box_min[{axis}], got {hi} <= {lo}")
            if 2 * self.offset >= hi - lo:
                raise ValueError(f"offset {self.offset} does not fit the box (extent {hi - lo} on axis {axis})")
        # the support radius h within the container on every axis: a larger one makes every
        # particle (fluid and wall) a neighbour of every other, O(N^2) per step with no
        # grid left to sort into (one cell across), which is no SPH discretisation
        extent, axis = min((hi - lo, a) for a, (lo, hi) in enumerate(zip(self.box_min, self.box_max)))
        if self.h > extent:
            raise ValueError(
                f"h = {self.h:.6g} m (the spacing over spacing_factor {self.spacing_factor:.6g}) is larger than "
                f"the container, {extent:.6g} m across on axis {axis}: the support radius must fit the domain"
            )
        if math.prod(self.block_counts) < self.n:
            raise ValueError(
                f"block_counts {self.block_counts} hold {math.prod(self.block_counts)} sites, fewer than n={self.n}"
            )
        lo, hi = self.block_extent()
        for axis in range(3):
            if lo[axis] < self.box_min[axis] or hi[axis] > self.box_max[axis]:
                raise ValueError(
                    f"the initial block [{lo[axis]:.6g}, {hi[axis]:.6g}] does not fit the box "
                    f"[{self.box_min[axis]:.6g}, {self.box_max[axis]:.6g}] on axis {axis}"
                )
        put("obstacles", _boxes("obstacles", self.obstacles))
        self._check_obstacles(model)

    def _check_obstacles(self, model) -> None:
        """Each obstacle inside the container and clear of the fluid block's cells; then
        the boundary option must be made of particles (flag ``PARTICLE_WALLS``)."""
        if not self.obstacles:
            return
        cells_lo, cells_hi = self.block_cells()
        for i, (lo, hi) in enumerate(self.obstacles):
            shown = [list(lo), list(hi)]
            for axis in range(3):
                if lo[axis] < self.box_min[axis] or hi[axis] > self.box_max[axis]:
                    box = [list(self.box_min), list(self.box_max)]
                    raise ValueError(f"obstacles[{i}] {shown} is not inside the container {box} on axis {axis}")
            # the open boxes overlap where they overlap on every axis (touching is allowed)
            tol = 1e-9 * max(1.0, *map(abs, self.box_min), *map(abs, self.box_max))
            if all(max(lo[a], cells_lo[a]) < min(hi[a], cells_hi[a]) - tol for a in range(3)):
                raise ValueError(
                    f"obstacles[{i}] {shown} overlaps the initial fluid block "
                    f"{[list(map(float, cells_lo)), list(map(float, cells_hi))]} (its lattice cells)"
                )
        if not model.flag("PARTICLE_WALLS"):
            can = [
                f"{name}={option!r}"
                for name, concept in _model.CONCEPTS.items()
                for option, opt in concept.options.items()
                if opt.flags.get("PARTICLE_WALLS")
            ]
            which = f"options that can: {', '.join(can)}" if can else "no option is made of particles yet"
            raise ValueError(
                f"obstacles ({len(self.obstacles)} box{'es' if len(self.obstacles) > 1 else ''}) need a "
                f"boundary made of particles; boundary={self.boundary!r} cannot hold them ({which})"
            )

    # --------------------------------------------------------------- derived
    @property
    def spacing(self) -> float:
        """Initial lattice spacing in metres (``spacing_factor * h``)."""
        return self.spacing_factor * self.h

    @property
    def dtype(self):
        """NumPy float type of the precision (``np.float32`` or ``np.float64``)."""
        return PRECISIONS[self.precision]

    def lattice_spacings(self) -> np.ndarray:
        """The initial lattice's spacing along x, y, z (m): ``block_spacing``, or
        :attr:`spacing` on every axis."""
        return np.array(self.block_spacing if self.block_spacing else (self.spacing,) * 3, dtype=np.float64)

    def block_extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest coordinate any initial particle can have (jitter included)."""
        lo = np.array(self.block_min)
        used = self._used_counts()
        hi = lo + (np.array(used) - 1) * self.lattice_spacings()
        pad = self.jitter * self.spacing
        return lo - pad, hi + pad

    def block_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """The region the initial fluid occupies: the bounding box of its lattice sites
        grown by half a spacing on every side (each site's cell; jitter moves a particle
        less than half a spacing, so it stays in its cell)."""
        lo = np.array(self.block_min)
        d = self.lattice_spacings()
        hi = lo + (np.array(self._used_counts()) - 1) * d
        return lo - 0.5 * d, hi + 0.5 * d

    def _used_counts(self) -> tuple[int, int, int]:
        """Lattice sites used per axis (x, y, z) by the fill order x, then z, then y."""
        nx, _, nz = self.block_counts
        return (min(nx, self.n), -(-self.n // (nx * nz)), min(nz, -(-self.n // nx)))

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Initial positions and velocities, float64 arrays of shape (n, 3).

        Deterministic: the same scene (including ``seed``) gives the same state.
        """
        nx, _, nz = self.block_counts
        i = np.arange(self.n)
        ix = i % nx
        iz = (i // nx) % nz
        iy = i // (nx * nz)
        lattice = np.stack([ix, iy, iz], axis=1).astype(np.float64) * self.lattice_spacings()
        x = np.asarray(self.block_min) + lattice
        if self.jitter > 0:
            rng = np.random.default_rng(self.seed)
            x = x + rng.uniform(-1.0, 1.0, size=x.shape) * (self.jitter * self.spacing)
        return x, np.zeros_like(x)

    # ------------------------------------------------------------------ I/O
    def replace(self, **changes) -> Scene:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for key, value in d.items():
            if isinstance(value, tuple):
                d[key] = list(value)
        d["obstacles"] = [[list(lo), list(hi)] for lo, hi in self.obstacles]
        d.update(d.pop("extra"))  # metadata at the top level (e.g. "a", "wall_x")
        return d

    def to_json(self, **kwargs) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, **kwargs)

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        """A scene from :meth:`to_dict`'s layout; ``ValueError`` for anything else."""
        if not isinstance(d, dict):
            raise ValueError(f"a scene must be a JSON object, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        d = dict(d)
        extra = {k: d.pop(k) for k in list(d) if k in EXTRA_KEYS}
        more = d.pop("extra", {}) or {}
        if not isinstance(more, dict):
            raise ValueError(f"extra must be an object, got {more!r}")
        extra.update(more)
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown scene keys: {unknown}")
        d["extra"] = extra
        missing = sorted(
            f.name
            for f in dataclasses.fields(cls)
            if f.name not in d and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        )
        if missing:
            raise ValueError(f"missing scene keys: {missing}")
        for key in ("block_counts", "block_spacing"):
            if key in d and isinstance(d[key], list):
                d[key] = tuple(d[key])
        return cls(**d)

    @classmethod
    def from_json(cls, text: str) -> Scene:
        """A scene from :meth:`to_json`'s text; ``ValueError`` for anything else."""
        try:
            data = json.loads(text)
        except (TypeError, ValueError, RecursionError) as exc:
            raise ValueError(f"a scene must be JSON text: {exc}") from None
        return cls.from_dict(data)
