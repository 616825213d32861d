"""Validation metrics against analytic and experimental references.

* dam break: surge front Z = (max x - wall_x) / a against T = t sqrt(2 g / a),
  compared with Martin & Moyce (1952), Table 2 (shipped in ``sph_core/data/``
  with its citation); RMS error over T <= 3.
* hydrostatic tank: bulk pressure (layer and time averages) against
  p = rho0 g depth, normalised by rho0 g H; the pressure gradient error, to set
  beside the lattice's prediction ``physics.lattice_gradient_sum``; the density
  deviation |rho/rho0 - 1|.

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


def hydrostatic_errors(frames, scene: Scene) -> dict:
    """Pressure and density errors of the settled tank against p = rho0 g depth.

    ``frames``: states (with ``x``, ``p``, ``rho``) of the settled tank, e.g. every
    check of the last third of a run; one state is fine.  Per frame the free surface
    is the mean height of the top layer (particles within one spacing of the highest)
    plus half a spacing (a lattice particle stands for a cube of one spacing), and the
    bulk is every particle deeper than h (below, SPH's kernel is cut by the surface).
    The pressure of the bulk is averaged over horizontal layers one spacing thick and
    over the frames: a particle's own pressure carries the lattice's density noise,
    k drho, which at a water-like k is larger than rho0 g H itself.

    Returns ``pressure_rms`` (RMS over the layers of (p - rho0 g depth) / (rho0 g H),
    the validation metric), ``pressure_bias`` (its mean), ``gradient_error`` (slope of
    p against depth / (rho0 g) - 1, least squares over the layers), density deviations
    ``rho_dev_mean`` / ``rho_dev_max`` (|rho/rho0 - 1| over all particles, last frame),
    ``height_m`` (H, mean over frames) and ``bulk_particles``.
    """
    if hasattr(frames, "x"):
        frames = [frames]
    if not frames:
        raise ValueError("hydrostatic_errors needs at least one state")
    g = abs(scene.gravity[1])
    dx = scene.spacing
    layers, pressures, depths, heights = [], [], [], []
    for f in frames:
        y = np.asarray(f.x, dtype=np.float64)[:, 1]
        surface = float(y[y > y.max() - dx].mean()) + 0.5 * dx
        heights.append(surface - scene.box_min[1])
        depth = surface - y
        bulk = depth > scene.h
        layers.append(np.floor(depth[bulk] / dx).astype(np.int64))
        pressures.append(np.asarray(f.p, dtype=np.float64)[bulk])
        depths.append(depth[bulk])
    keys, layer, counts = np.unique(np.concatenate(layers), return_inverse=True,
                                    return_counts=True)
    if len(keys) < 2:
        raise ValueError(f"too few bulk layers ({len(keys)}) for the pressure metric: "
                         "the tank must be deeper than h plus two spacings")
    p_mean = np.bincount(layer, weights=np.concatenate(pressures)) / counts
    depth = np.bincount(layer, weights=np.concatenate(depths)) / counts
    H = float(np.mean(heights))
    err = (p_mean - scene.rho0 * g * depth) / (scene.rho0 * g * H)
    slope = np.polyfit(depth, p_mean, 1)[0]
    rho = np.asarray(frames[-1].rho, dtype=np.float64)
    dev = np.abs(rho / scene.rho0 - 1.0)
    return {"pressure_rms": float(np.sqrt(np.mean(err**2))), "pressure_bias": float(err.mean()),
            "gradient_error": float(slope / (scene.rho0 * g) - 1.0),
            "rho_dev_mean": float(dev.mean()), "rho_dev_max": float(dev.max()),
            "height_m": H, "bulk_particles": int(counts.sum() // len(frames))}
