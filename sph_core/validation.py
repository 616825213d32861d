"""Validation metrics against analytic and experimental references.

* dam break: surge front Z = (max x - wall_x) / a against T = t sqrt(2 g / a),
  compared with Martin & Moyce (1952), Table 2 (shipped in ``sph_core/data/``
  with its citation); RMS error over T <= 3.
* hydrostatic tank: bulk pressure against p = rho0 g depth, normalised by
  rho0 g H, and the density deviation |rho/rho0 - 1|.

Everything here works from saved states (``run --save-every``), so the metrics can
be checked independently of the drivers.
"""
from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pandas as pd

from .scene import Scene

G = 9.81


def martin_moyce() -> pd.DataFrame:
    """Martin & Moyce (1952) Table 2: columns T, Z (plus two cross-checks)."""
    with resources.files("sph_core.data").joinpath(
            "martin_moyce_1952_surge_front_table2.csv").open() as f:
        return pd.read_csv(f, comment="#")


def dimensionless_time(t, scene: Scene):
    """T = t sqrt(2 g / a) (Martin & Moyce's n t sqrt(g/a) with n^2 = 2)."""
    return np.asarray(t) * math.sqrt(2.0 * G / scene.extra["a"])


def surge_front(x: np.ndarray, scene: Scene) -> float:
    """Z = (max x - wall_x) / a for one state's positions x (N, 3)."""
    return float((np.max(x[:, 0]) - scene.extra["wall_x"]) / scene.extra["a"])


def front_rms(T: np.ndarray, Z: np.ndarray, t_max: float = 3.0) -> float:
    """RMS of our Z(T) (linearly interpolated) minus the experiment, over its T <= t_max."""
    ref = martin_moyce()
    ref = ref[ref["T"] <= t_max]
    T = np.asarray(T, dtype=float)
    if T.size < 2 or T.max() < ref["T"].max():
        raise ValueError(f"the run must reach T = {ref['T'].max():.2f} (it reached {T.max():.2f})")
    ours = np.interp(ref["T"], T, np.asarray(Z, dtype=float))
    return float(np.sqrt(np.mean((ours - ref["Z"].to_numpy()) ** 2)))


def hydrostatic_errors(x: np.ndarray, p: np.ndarray, rho: np.ndarray, scene: Scene) -> dict:
    """Pressure error of the settled tank against p = rho0 g depth.

    depth = (free-surface height - y), the surface being the mean height of the
    top layer (particles within one spacing of the highest); the bulk excludes
    particles within h of a wall or of the surface, where SPH has a kernel
    deficit by construction.  Errors are normalised by rho0 g H, H the water
    height from the floor to the surface.
    """
    g = abs(scene.gravity[1])
    y = x[:, 1]
    top = y.max()
    surface = float(y[y > top - scene.spacing].mean())
    H = surface - scene.box_min[1]
    lo, hi = np.array(scene.box_min), np.array(scene.box_max)
    inner = np.all((x > lo + scene.h) & (x < hi - scene.h), axis=1) & (y < surface - scene.h)
    if inner.sum() < 10:
        raise ValueError(f"too few bulk particles ({int(inner.sum())}) for the pressure metric")
    p_ref = scene.rho0 * g * (surface - y[inner])
    err = (p[inner] - p_ref) / (scene.rho0 * g * H)
    dev = np.abs(rho / scene.rho0 - 1.0)
    return {"pressure_rms": float(np.sqrt(np.mean(err**2))), "pressure_bias": float(err.mean()),
            "rho_dev_mean": float(dev.mean()), "rho_dev_max": float(dev.max()),
            "height_m": H, "bulk_particles": int(inner.sum())}
