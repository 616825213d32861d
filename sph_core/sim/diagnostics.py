"""Divergence detection: is a state still a fluid, or has the run blown up?

NaN is the rare failure; more often a run "explodes into a gas" (speeds of
hundreds of m/s, particles all over the box) or collapses (densities far above
rho0).  :func:`divergence` looks at all of these and returns the first reason
found, or ``None`` for a healthy state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sph_core.sim import physics
from sph_core.sim.scene import Scene


@dataclass(frozen=True)
class Criteria:
    """Thresholds of :func:`divergence` (defaults documented in the README).

    speed_factor: a particle faster than speed_factor * max(c, sqrt(2 |g| H_box))
        has diverged (c = sqrt(k); the second term is free fall over the box).
    rho_max: max rho / rho0 above this is a collapse.
    rho_mean_max: mean rho / rho0 above this is no liquid: e.g. a lattice at spacing
        >= h with the volume mass rho0 dx^3, whose density is the self term alone,
        1.57 rho0 (the thesis's "explosive start" configuration).
    rho_mean_min: mean rho / rho0 below this is a gas (only tested where the
        self term alone stays below it, i.e. where a gas can be seen).
    min_distance, cluster_fraction: clustering (see :func:`clustering`).
    """

    speed_factor: float = 5.0
    rho_max: float = 3.0
    rho_mean_max: float = 1.5
    rho_mean_min: float = 0.5
    min_distance: float = 0.25  # clustering: nearest-neighbour distance below this x spacing
    # ... for more than this fraction of the particles: set above the surface clumping of
    # a healthy flow, so it flags only a collapse
    cluster_fraction: float = 0.20


def speed_limit(scene: Scene, criteria: Criteria = Criteria()) -> float:
    g = float(np.linalg.norm(scene.gravity))
    height = max(hi - lo for lo, hi in zip(scene.box_min, scene.box_max))
    return criteria.speed_factor * max(math.sqrt(scene.k), math.sqrt(2.0 * g * height), 1e-12)


def divergence(state, scene: Scene, criteria: Criteria = Criteria()) -> str | None:
    """The reason ``state`` has diverged, or ``None`` if it is still a sane fluid.

    A blown-up state overflows the float64 sums of the tests (a speed squared past
    1.8e308 m^2/s^2 is inf, and so reported): numpy's warnings are not raised here, the
    reason says what was found."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return _divergence(state, scene, criteria)


def _divergence(state, scene: Scene, criteria: Criteria) -> str | None:
    for name in ("x", "v", "rho", "p"):
        a = getattr(state, name)
        if not np.all(np.isfinite(a)):
            return f"non-finite {name} ({int(np.count_nonzero(~np.isfinite(a)))} values)"
    dtype = state.x.dtype
    lo = np.asarray(scene.box_min).astype(dtype)
    hi = np.asarray(scene.box_max).astype(dtype)
    outside = np.any((state.x < lo) | (state.x > hi), axis=1)
    if outside.any():
        return f"{int(outside.sum())} particle(s) left the box"
    vmax = float(np.sqrt(np.max(np.sum(state.v.astype(np.float64) ** 2, axis=1))))
    limit = speed_limit(scene, criteria)
    if vmax > limit:
        return f"max speed {vmax:.3g} m/s exceeds {limit:.3g} m/s"
    ratio = state.rho.astype(np.float64) / scene.rho0
    if ratio.max() > criteria.rho_max:
        return f"max rho/rho0 = {ratio.max():.3g} exceeds {criteria.rho_max}"
    if ratio.mean() > criteria.rho_mean_max:
        return f"mean rho/rho0 = {ratio.mean():.3g} exceeds {criteria.rho_mean_max} (no liquid: compressed throughout)"
    self_term = physics.self_density(scene) / scene.rho0
    if self_term < criteria.rho_mean_min and ratio.mean() < criteria.rho_mean_min:
        return f"mean rho/rho0 = {ratio.mean():.3g} below {criteria.rho_mean_min} (a gas)"
    return None


def clustering(state, scene: Scene, criteria: Criteria = Criteria()) -> str | None:
    """Particle clustering: too many particles closer than ``min_distance`` spacings to
    their nearest neighbour (the pairing of a pressure gradient that vanishes at
    r -> 0, or tension).  O(N log N) with a k-d tree: for checks, not every step."""
    from scipy.spatial import cKDTree

    if scene.n < 2:
        return None
    d, _ = cKDTree(state.x.astype(np.float64)).query(state.x.astype(np.float64), k=2)
    close = d[:, 1] < criteria.min_distance * scene.spacing
    if close.mean() > criteria.cluster_fraction:
        return (
            f"clustering: {close.mean():.1%} of particles within "
            f"{criteria.min_distance} spacing of a neighbour (min {d[:, 1].min():.3g} m)"
        )
    return None


class Monitor:
    """Watches a run for every failure the suite knows: :func:`divergence` at each
    check, :func:`clustering`, kinetic-energy growth in a scene that should come to
    rest (``still=True``), and, in zero gravity away from the walls, a change of the
    total momentum, which internal forces must conserve.

    Still water has failed when, after ``settle_s``, its kinetic energy exceeds
    ``ke_growth`` times its smallest value since then *and* ``ke_fraction`` of the
    column's potential energy (N m g times the mean height above the floor): the
    second condition keeps a tank that has settled to almost nothing, or a soft one
    still swinging gently, from tripping on a ratio of two small energies.  Momentum:
    ``|P - P0|`` above ``momentum_tol`` times N m c (c = sqrt(k)), P0 that of
    ``initial`` (default the scene's initial state).
    """

    def __init__(
        self,
        scene: Scene,
        still: bool = False,
        settle_s: float = 1.0,
        ke_growth: float = 10.0,
        ke_fraction: float = 1e-2,
        momentum_tol: float = 1e-6,
        initial=None,
        criteria: Criteria = Criteria(),
    ):
        self.scene, self.still, self.settle_s, self.ke_growth = scene, still, settle_s, ke_growth
        self.criteria = criteria
        self.ke_min = math.inf
        x0, v0 = (initial.x, initial.v) if initial is not None else scene.initial_state()
        self.potential_energy = potential_energy(x0, scene)
        self.ke_floor = ke_fraction * self.potential_energy
        self.zero_g = float(np.linalg.norm(scene.gravity)) == 0.0
        self.p0 = scene.mass * np.asarray(v0, np.float64).sum(axis=0)
        self.momentum_limit = momentum_tol * scene.n * scene.mass * max(math.sqrt(scene.k), 1e-12)
        self.history: list[tuple[float, float]] = []  # (t, kinetic energy J)

    def check(self, state, t: float) -> str | None:
        reason = divergence(state, self.scene, self.criteria) or clustering(state, self.scene, self.criteria)
        if reason:
            return reason
        v = state.v.astype(np.float64)
        ke = 0.5 * self.scene.mass * float(np.sum(v * v))
        self.history.append((t, ke))
        if self.still and t >= self.settle_s:
            if ke > self.ke_growth * max(self.ke_min, 1e-12) and ke > self.ke_floor and self.ke_min < math.inf:
                return f"kinetic energy grew from {self.ke_min:.3g} J to {ke:.3g} J in a scene that should be at rest"
            self.ke_min = min(self.ke_min, ke)
        if self.zero_g and not _near_walls(state.x, self.scene):
            drift = float(np.linalg.norm(self.scene.mass * v.sum(axis=0) - self.p0))
            if drift > self.momentum_limit:
                return (
                    f"total momentum changed by {drift:.3g} kg m/s with no gravity and no "
                    "wall contact: the internal forces do not conserve momentum"
                )
        return None


def potential_energy(x, scene: Scene) -> float:
    """N m |g| times the mean height above the floor of positions x: the energy scale of
    a column of fluid (what a settled pool's kinetic energy is measured against)."""
    g = float(np.linalg.norm(scene.gravity))
    return float(scene.n * scene.mass * g * np.mean(np.asarray(x, np.float64)[:, 1] - scene.box_min[1]))


def _near_walls(x, scene: Scene) -> bool:
    x = np.asarray(x, np.float64)
    return bool(np.any(x < np.asarray(scene.box_min) + scene.h) or np.any(x > np.asarray(scene.box_max) - scene.h))


def metrics(state, scene: Scene) -> dict:
    """Accuracy-side observables of a state (tracked next to the timings)."""
    finite = np.isfinite(state.x).all(axis=1) & np.isfinite(state.v).all(axis=1)
    ratio = state.rho.astype(np.float64) / scene.rho0
    v = state.v.astype(np.float64)
    return {
        "nan_count": int(np.count_nonzero(~finite) + np.count_nonzero(~np.isfinite(state.rho))),
        "rho_mean_ratio": float(np.nanmean(ratio)),
        "rho_max_ratio": float(np.nanmax(ratio)),
        "rho_max_deviation": float(np.nanmax(np.abs(ratio - 1.0))),
        "speed_max": float(np.sqrt(np.nanmax(np.sum(v * v, axis=1)))),
        "kinetic_energy_j": float(0.5 * scene.mass * np.nansum(v * v)),
        "momentum_kg_m_s": [float(c) for c in scene.mass * np.nansum(v, axis=0)],
    }
