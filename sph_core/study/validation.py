"""Validation metrics against analytic and experimental references.

* dam break: surge front Z = (x_front - wall_x) / a against T = t sqrt(2 g / a),
  compared with Martin & Moyce (1952), Table 2 (shipped in ``sph_core/data/``
  with its citation): raw (the furthest particle, T <= 3, as first reported) and
  the robust front (:func:`body_front`: the furthest particle of the largest connected
  body, so lone particles ahead of it do not count) against the experiment both raw
  and shifted by its gate-opening delay (:data:`GATE_DELAY_T`), over T in [1, 3];
  the column height at the back wall as a second curve.
* hydrostatic tank: per-particle pressure error (:func:`particle_pressure_error`),
  and the profile error: bulk pressure (layer and time averages) against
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

from sph_core.sim.scene import Scene

G = 9.81


def martin_moyce() -> pd.DataFrame:
    """Martin & Moyce (1952) Table 2: columns T, Z (plus two cross-checks)."""
    with resources.files("sph_core.data").joinpath("martin_moyce_1952_surge_front_table2.csv").open() as f:
        return pd.read_csv(f, comment="#")


def dimensionless_time(t, scene: Scene):
    """T = t sqrt(2 g / a) (Martin & Moyce's n t sqrt(g/a) with n^2 = 2)."""
    return np.asarray(t) * math.sqrt(2.0 * G / scene.extra["a"])


def surge_front(x: np.ndarray, scene: Scene) -> float:
    """Z = (max x - wall_x) / a for one state's positions x (N, 3)."""
    return float((np.max(x[:, 0]) - scene.extra["wall_x"]) / scene.extra["a"])


# The gate of Martin & Moyce's tank took time to open: their front lags a column
# released at once by about this much in T (the correction of the Lethe VOF benchmark)
GATE_DELAY_T = 0.175


def front_rms(T: np.ndarray, Z: np.ndarray, t_max: float = 3.0, t_min: float = 0.0, shift: float = 0.0) -> float:
    """RMS of our Z(T) (linearly interpolated) minus the experiment over its points with
    t_min <= T - shift <= t_max, the experiment's times taken as T - ``shift``."""
    ref = martin_moyce()
    T_ref = ref["T"].to_numpy() - shift
    keep = (T_ref >= t_min) & (T_ref <= t_max)
    T_ref, Z_ref = T_ref[keep], ref["Z"].to_numpy()[keep]
    T = np.asarray(T, dtype=float)
    if T.size < 2 or T.max() < T_ref.max():
        raise ValueError(f"the run must reach T = {T_ref.max():.2f} (it reached {T.max():.2f})")
    ours = np.interp(T_ref, T, np.asarray(Z, dtype=float))
    return float(np.sqrt(np.mean((ours - Z_ref) ** 2)))


def front_errors(T, Z, Z_body) -> dict:
    """The dam-break front metrics: ``front_raw_rms`` (furthest particle, T <= 3),
    ``front_body_raw_rms`` (body front, T in [1, 3]) and ``front_shifted_rms`` (body
    front against the experiment shifted by :data:`GATE_DELAY_T`, T in [1, 3])."""
    return {
        "front_raw_rms": front_rms(T, Z),
        "front_body_raw_rms": front_rms(T, Z_body, t_min=1.0),
        "front_shifted_rms": front_rms(T, Z_body, t_min=1.0, shift=GATE_DELAY_T),
    }


def _main_body(x: np.ndarray, scene: Scene) -> np.ndarray:
    """Mask of the largest connected body: particles closer than 1.5 spacings linked."""
    from scipy.sparse import csgraph
    from scipy.spatial import cKDTree

    pairs = cKDTree(x).query_pairs(1.5 * scene.spacing, output_type="ndarray")
    import scipy.sparse as sp

    n = len(x)
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = csgraph.connected_components(graph, directed=False)
    return labels == np.bincount(labels).argmax()


def body_front(x: np.ndarray, scene: Scene) -> float:
    """Z of the robust front: (max x of the largest connected body - wall_x) / a."""
    x = np.asarray(x, dtype=np.float64)
    return float((x[_main_body(x, scene), 0].max() - scene.extra["wall_x"]) / scene.extra["a"])


def column_height(x: np.ndarray, scene: Scene) -> float:
    """Height of the main body at the back wall (particles within one spacing of it),
    top particle plus half a spacing, in units of a (2 at t = 0)."""
    x = np.asarray(x, dtype=np.float64)
    body = _main_body(x, scene)
    near = body & (x[:, 0] - scene.extra["wall_x"] < scene.spacing)
    top = x[near, 1].max() + 0.5 * scene.spacing if near.any() else 0.0
    return float((top - scene.box_min[1]) / scene.extra["a"])


def particle_pressure_error(state, scene: Scene) -> float:
    """Median over the bulk particles of |p - rho0 g d| / (rho0 g H) in one state.

    d is the depth below the free surface y_s = (highest particle y) + spacing / 2,
    H = y_s - floor; the bulk: depth between 0.1 H and 0.9 H and at least h from the
    side walls.  Unlike the profile error, nothing is averaged: it sees every
    particle's pressure noise.
    """
    x = np.asarray(state.x, dtype=np.float64)
    p = np.asarray(state.p, dtype=np.float64)
    g = abs(scene.gravity[1])
    surface = x[:, 1].max() + 0.5 * scene.spacing
    H = surface - scene.box_min[1]
    d = surface - x[:, 1]
    lo, hi = np.array(scene.box_min), np.array(scene.box_max)
    side = np.ones(len(x), bool)
    for axis in (0, 2):
        side &= (x[:, axis] - lo[axis] >= scene.h) & (hi[axis] - x[:, axis] >= scene.h)
    bulk = side & (d >= 0.1 * H) & (d <= 0.9 * H)
    if not bulk.any():
        raise ValueError("no bulk particles for the per-particle pressure error: the tank must be wider than 2 h")
    return float(np.median(np.abs(p[bulk] - scene.rho0 * g * d[bulk])) / (scene.rho0 * g * H))


def hydrostatic_errors(frames, scene: Scene) -> dict:
    """Pressure and density errors of the settled tank against p = rho0 g depth.

    ``frames``: states (with ``x``, ``p``, ``rho``) of the settled tank, e.g. every
    check of the last third of a run; one state is fine.  Per frame the free surface
    is y_s = (highest particle y) + spacing / 2, as for the per-particle error (a
    lattice particle stands for a cube of one spacing), and the bulk is every particle
    deeper than h (below, SPH's kernel is cut by the surface).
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
        surface = float(y.max()) + 0.5 * dx
        heights.append(surface - scene.box_min[1])
        depth = surface - y
        bulk = depth > scene.h
        layers.append(np.floor(depth[bulk] / dx).astype(np.int64))
        pressures.append(np.asarray(f.p, dtype=np.float64)[bulk])
        depths.append(depth[bulk])
    keys, layer, counts = np.unique(np.concatenate(layers), return_inverse=True, return_counts=True)
    if len(keys) < 2:
        raise ValueError(
            f"too few bulk layers ({len(keys)}) for the pressure metric: "
            "the tank must be deeper than h plus two spacings"
        )
    p_mean = np.bincount(layer, weights=np.concatenate(pressures)) / counts
    depth = np.bincount(layer, weights=np.concatenate(depths)) / counts
    H = float(np.mean(heights))
    err = (p_mean - scene.rho0 * g * depth) / (scene.rho0 * g * H)
    slope = np.polyfit(depth, p_mean, 1)[0]
    rho = np.asarray(frames[-1].rho, dtype=np.float64)
    dev = np.abs(rho / scene.rho0 - 1.0)
    return {
        "pressure_rms": float(np.sqrt(np.mean(err**2))),
        "pressure_bias": float(err.mean()),
        "gradient_error": float(slope / (scene.rho0 * g) - 1.0),
        "rho_dev_mean": float(dev.mean()),
        "rho_dev_max": float(dev.max()),
        "height_m": H,
        "bulk_particles": int(counts.sum() // len(frames)),
    }
