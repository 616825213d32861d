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

from .scene import Scene


@dataclass(frozen=True)
class Criteria:
    """Thresholds of :func:`divergence` (defaults documented in the README).

    speed_factor: a particle faster than speed_factor * max(c, sqrt(2 |g| H_box))
        has diverged (c = sqrt(k); the second term is free fall over the box).
    rho_max: max rho / rho0 above this is a collapse.
    rho_mean_min: mean rho / rho0 below this is a gas (only tested where the
        self term alone stays below it, i.e. where a gas can be seen).
    """

    speed_factor: float = 5.0
    rho_max: float = 3.0
    rho_mean_min: float = 0.5


def speed_limit(scene: Scene, criteria: Criteria = Criteria()) -> float:
    g = float(np.linalg.norm(scene.gravity))
    height = max(hi - lo for lo, hi in zip(scene.box_min, scene.box_max))
    return criteria.speed_factor * max(math.sqrt(scene.k), math.sqrt(2.0 * g * height), 1e-12)


def divergence(state, scene: Scene, criteria: Criteria = Criteria()) -> str | None:
    """The reason ``state`` has diverged, or ``None`` if it is still a sane fluid."""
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
    self_term = scene.mass * 315.0 / (64.0 * math.pi * scene.h**3) / scene.rho0
    if self_term < criteria.rho_mean_min and ratio.mean() < criteria.rho_mean_min:
        return f"mean rho/rho0 = {ratio.mean():.3g} below {criteria.rho_mean_min} (a gas)"
    return None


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
