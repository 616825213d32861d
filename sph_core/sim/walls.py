"""Wall particles: the container's walls and the scene's obstacles as fixed particles.

A boundary made of particles (DBC, Adami; the registry flag ``PARTICLE_WALLS``) needs
the walls as particles on the fluid's own lattice.  :func:`wall_particles` places them.

The lattice.  Along each axis the sites are ``box_min + (i + 1/2) dx`` for every integer
``i``: the centres of the cells of side ``dx`` that tile the container from its low
corner.  The project's scenes start their fluid block half a spacing off the walls
(``block_min = box_min + spacing / 2``), so at ``dx = scene.spacing`` the fluid's sites
are lattice sites and the walls continue the fluid's lattice.

The walls.  The first wall layer lies ``dx / 2`` outside each wall plane, the next at
``3 dx / 2``, and so on: the plane lies halfway between the outermost fluid layer and
the first wall layer, every wall particle is ``dx`` from its fluid neighbour (the
fluid's own spacing, not the ``dx / 2`` of particles on the plane), and the wall
particles' volumes (``dx^3`` each) fill the wall region exactly, so a kernel sum over
fluid and wall continues the fluid's density across the plane.  That is the usual
choice for extrapolated-pressure walls (Adami et al. 2012) and works for DBC too.  The
floor, the four side walls and (with ``open_top=False``) the lid each get ``layers``
layers, edges and corners included.  The project's frame is y-up: the lid is the wall at
``box_max[1]``, and with an open top the side walls end at that height.  Where a box
extent is not a whole number of ``dx`` the lattice stays aligned with the low walls and
the high walls' layers start ``dx / 2`` outside their own plane (the last gap is then
between ``dx / 2`` and ``3 dx / 2``).

The layers.  By default ``ceil(h / dx)``: ``h`` is the support radius (every kernel of
the registry is zero for r >= h), and a fluid particle at its rest distance ``dx / 2``
from a wall then finds wall particles wherever its support reaches (the deepest layer
lies at ``(layers - 1/2) dx >= h - dx / 2`` beyond the plane).

The obstacles.  Each obstacle is filled solid on a lattice of its own, aligned with its
faces (:func:`obstacle_axis`): along each axis ``round(L / dx)`` sites whose cells tile
its extent L, so every face has its first layer half a site spacing inside, as the
container walls have theirs ``dx / 2`` outside, wherever the face lies (a spacing
within dx / (2 L) of dx).  The fluid therefore meets each face where the scene puts it,
not up to ``dx / 2`` off where the container's lattice happens to end.  An obstacle
thinner than ``dx / 2`` on some axis is refused.
"""

from __future__ import annotations

import math

import numpy as np

# a site this close to a face (in units of dx) counts as on it: rounding, not geometry
_EPS = 1e-9


def default_layers(scene, dx: float) -> int:
    """``ceil(h / dx)``: the layers that fill the support (``scene.h``) of a fluid
    particle half a spacing from the wall."""
    return max(1, math.ceil(scene.h / dx - _EPS))


def _check(scene, dx, layers) -> tuple[float, int]:
    if isinstance(dx, bool) or not isinstance(dx, (int, float, np.integer, np.floating)) or not dx > 0:
        raise ValueError(f"dx must be a number > 0, got {dx!r}")
    dx = float(dx)
    if not math.isfinite(dx):
        raise ValueError(f"dx must be finite, got {dx!r}")
    if layers is None:
        layers = default_layers(scene, dx)
    if isinstance(layers, bool) or not isinstance(layers, (int, np.integer)) or layers < 1:
        raise ValueError(f"layers must be an integer >= 1, got {layers!r}")
    extent = np.asarray(scene.box_max) - np.asarray(scene.box_min)
    sites = int(np.prod(extent / dx + 2 * layers + 1))
    if sites > 2**31:
        raise ValueError(f"dx = {dx:g} m makes a lattice of about {sites:.3g} sites around the container: too many")
    return dx, int(layers)


def inside_sites(lo: float, hi: float, origin: float, dx: float) -> np.ndarray:
    """The integers i with ``lo <= origin + (i + 1/2) dx <= hi`` (to a rounding tolerance)."""
    first = math.ceil((lo - origin) / dx - 0.5 - _EPS)
    last = math.floor((hi - origin) / dx - 0.5 + _EPS)
    return np.arange(first, last + 1)


def _axis(scene, axis: int, dx: float, layers: int, high_wall: bool) -> tuple[np.ndarray, np.ndarray]:
    """(coordinates, inside) of the lattice along ``axis``: ``layers`` wall sites below
    the low wall, the sites inside the container, and (``high_wall``) ``layers`` wall
    sites beyond the high wall; ``inside`` marks the container's own sites."""
    lo, hi = scene.box_min[axis], scene.box_max[axis]
    wall = (np.arange(layers) + 0.5) * dx
    interior = lo + (inside_sites(lo, hi, lo, dx) + 0.5) * dx
    if interior.size == 0:  # a box thinner than dx: one site at its middle
        interior = np.array([0.5 * (lo + hi)])
    parts = [lo - wall[::-1], interior] + ([hi + wall] if high_wall else [])
    inside = [np.zeros(layers, bool), np.ones(interior.size, bool)] + ([np.zeros(layers, bool)] if high_wall else [])
    return np.concatenate(parts), np.concatenate(inside)


def container_particles(scene, dx: float, layers: int | None = None, open_top: bool = True) -> np.ndarray:
    """The container's wall particles (M, 3): ``layers`` layers outside the floor and the
    four side walls (and the lid unless ``open_top``), edges and corners included."""
    dx, layers = _check(scene, dx, layers)
    axes = [_axis(scene, a, dx, layers, high_wall=not (open_top and a == 1)) for a in range(3)]
    grids = np.meshgrid(*(c for c, _ in axes), indexing="ij")
    inside = np.logical_and.reduce(np.meshgrid(*(m for _, m in axes), indexing="ij"))
    return np.stack([g[~inside] for g in grids], axis=1)


def obstacle_axis(lo: float, hi: float, dx: float) -> np.ndarray:
    """The sites of an obstacle along one axis: ``n = round((hi - lo) / dx)`` sites (at
    least one) at ``lo + (i + 1/2) (hi - lo) / n``, so their cells tile [lo, hi] and
    the obstacle's faces lie half a site spacing beyond its outermost sites, where the
    container's walls have theirs; ``ValueError`` for an extent below ``dx / 2``."""
    extent = hi - lo
    if extent < 0.5 * dx * (1 - _EPS):
        raise ValueError(f"[{lo:g}, {hi:g}] is thinner than half the spacing dx = {dx:g} m")
    n = max(1, round(extent / dx))
    return lo + (np.arange(n) + 0.5) * (extent / n)


def obstacle_particles(scene, dx: float) -> np.ndarray:
    """Every obstacle filled solid (M, 3): on each axis the sites of
    :func:`obstacle_axis`, so each box's faces are where the scene puts them (not where
    the container's lattice happens to end); a site of two overlapping boxes once.
    ``ValueError`` for an obstacle thinner than half the spacing on some axis."""
    dx, _ = _check(scene, dx, 1)
    points = []
    for k, (lo, hi) in enumerate(scene.obstacles):
        try:
            per_axis = [obstacle_axis(lo[a], hi[a], dx) for a in range(3)]
        except ValueError as exc:
            raise ValueError(f"obstacles[{k}] {[list(lo), list(hi)]}: {exc}") from None
        grids = np.meshgrid(*per_axis, indexing="ij")
        points.append(np.stack([g.ravel() for g in grids], axis=1))
    if not points:
        return np.zeros((0, 3))
    points = np.concatenate(points)
    if len(scene.obstacles) > 1:  # overlapping boxes: each place once (to a rounding tolerance)
        _, first = np.unique(np.round(points / (dx * 1e-6)).astype(np.int64), axis=0, return_index=True)
        points = points[np.sort(first)]
    return points


def wall_particles(scene, dx: float | None = None, layers: int | None = None, open_top: bool = True) -> np.ndarray:
    """Fixed wall particles of ``scene`` on a lattice of spacing ``dx`` (default the
    scene's spacing): ``layers`` layers (default :func:`default_layers`) outside the
    container's floor and side walls (and lid unless ``open_top``), then every obstacle
    filled solid.  float64, shape (M, 3), container walls first."""
    dx = scene.spacing if dx is None else dx
    walls = container_particles(scene, dx, layers, open_top)
    return np.concatenate([walls, obstacle_particles(scene, dx)])


def made_of_particles(scene) -> bool:
    """Whether the scene's boundary option is made of particles (flag ``PARTICLE_WALLS``)."""
    from sph_core.sim import model as _model

    return bool(_model.resolve(scene).flag("PARTICLE_WALLS"))


def of_scene(scene) -> np.ndarray:
    """The fixed wall particles a driver appends after the fluid: :func:`wall_particles`
    (the scene's spacing, the default layers, open top) where the boundary is made of
    particles (:func:`made_of_particles`), none (shape (0, 3)) otherwise."""
    if not made_of_particles(scene):
        return np.zeros((0, 3))
    return wall_particles(scene)


def count(scene) -> int:
    """How many particles :func:`of_scene` appends, counted from the lattice's axes
    without building them: the container's sites less its inside, plus every obstacle's
    sites (an upper bound where obstacles overlap)."""
    if not made_of_particles(scene):
        return 0
    dx = scene.spacing
    layers = default_layers(scene, dx)
    axes = [_axis(scene, a, dx, layers, high_wall=a != 1) for a in range(3)]
    total = math.prod(len(c) for c, _ in axes) - math.prod(int(m.sum()) for _, m in axes)
    for lo, hi in scene.obstacles:
        total += math.prod(len(obstacle_axis(lo[a], hi[a], dx)) for a in range(3))
    return total


def grid_box(scene) -> tuple[tuple, tuple]:
    """The box the drivers' cell grid must cover: the container, grown on every side by
    the depth of its wall layers where the boundary is made of particles (the grid's
    padding of two cells then still holds every cell a neighbour walk visits)."""
    if not made_of_particles(scene):
        return tuple(scene.box_min), tuple(scene.box_max)
    depth = default_layers(scene, scene.spacing) * scene.spacing
    return tuple(c - depth for c in scene.box_min), tuple(c + depth for c in scene.box_max)
