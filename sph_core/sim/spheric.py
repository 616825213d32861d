"""SPHERIC benchmark Test 2: the MARIN dam break with a box obstacle (Kleefsman et al. 2005).

A 0.55 m deep water column at the far end of a 3.22 x 1 x 1 m tank collapses onto a box
on the floor; four gauges measure the water height and pressure sensors on the box's face
toward the water measure the impact.  This module holds the case's geometry, the
experiment's series (shipped in ``sph_core/data/`` with their citation), the two
measurements made in an SPH state (water height at a gauge, pressure at a probe) and the
metrics against the experiment, each a function of the saved series.

Frames: the experiment's (x along the tank, y across, z up) is used for every constant
here; :func:`to_scene` maps a point once into the project's y-up frame (x, z, y).

The measurements follow the established codes (DualSPHysics' gauges and probes):

* height at a gauge: on the gauge's vertical line, sampled every ``dz``, the fluid-only
  kernel sum S(z) = sum_f (m_f / rho_f) W(|x - x_f|); scanning upward from ``z_start``,
  the surface is where S first falls below 0.5, linearly interpolated.  Where S < 0.5
  already at ``z_start`` the gauge reads dry (0): a film thinner than about 0.7 of the
  support radius never reaches 0.5.
* pressure at a probe: the Shepard-normalised kernel interpolation
  sum_b (m_b / rho_b) p_b W / sum_b (m_b / rho_b) W at a point, NaN where the kernel sum is
  below 0.5.  For fluid-only interpolation the point is moved 1.5 h' (h' the smoothing
  length, h / 2) into the fluid along the face's normal; over fluid and wall particles
  (walls with extrapolated pressures) it may lie on the face itself.
"""

from __future__ import annotations

import functools
import math
from collections import namedtuple
from dataclasses import dataclass
from importlib import resources

import numba
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from sph_core.sim import physics

# ---------------------------------------------------------------------------
# The case (experiment's frame: x along the tank, y across, z up; metres)
# ---------------------------------------------------------------------------
TANK = (3.22, 1.0, 1.0)
COLUMN = ((1.992, 0.0, 0.0), (3.22, 1.0, 0.55))  # the water at rest, min and max corners
BOX = ((0.6635, 0.2955, 0.0), (0.8245, 0.6985, 0.161))  # the obstacle
GAUGE_Y = 0.5
GAUGES_X = (0.496, 0.992, 1.488, 2.638)  # by x: the record's labels are not the test's order
PROBES = {  # on the box face toward the water, normal +x
    "P1": (0.8245, 0.471, 0.021),
    "P2": (0.8245, 0.471, 0.061),
    "P3": (0.8245, 0.471, 0.101),
    "P4": (0.8245, 0.471, 0.141),
}
PROBE_NORMAL = (1.0, 0.0, 0.0)
RHO0 = 1000.0  # kg/m^3
G = 9.81  # m/s^2

# What the metrics compare (the done-when of the case): filter, windows, thresholds
FILTER_S = 0.005  # centred moving average applied to simulation and experiment alike
PLATEAU_S = (0.6, 1.0)  # P1's plateau after the impact
OFFSET_WINDOW_S = (0.0, 0.1)  # before any water reaches a sensor: its zero offset
ARRIVAL_M = 0.01  # a gauge is wet from the first time its height reaches this (or the gauge's floor)
GAUGE_FLOOR_TOLERANCE = 0.2  # the gauge's floor: the thinnest still layer it reads within this fraction
IMPULSE_S = (0.38, 0.60)  # P1's impact window: the offset-free pressure's integral over it
ARRIVAL_GAUGES = (1.488, 0.992)  # the gauges whose arrival time is judged
SNAPSHOT_TIMES = (0.4, 0.6, 1.0)  # s: the side views kept by Probes (the impact, the run-up, after)

# Tolerances at the default resolution (each metric's bound; a ratio's is |ratio - 1|)
TOLERANCES = {
    "height_rms_m": {0.496: 0.05, 0.992: 0.03, 1.488: 0.05, 2.638: 0.03},
    "arrival_s": 0.03,
    "peak_ratio": {"P1": 0.25},
    "peak_time_s": {"P1": 0.02},
    "plateau_ratio": {"P1": 0.20},
    "impulse_ratio": {"P1": 0.20},
}


def to_scene(point) -> tuple:
    """A point of the experiment's frame (x, y, z up) in the project's y-up frame."""
    x, y, z = point
    return (x, z, y)


def from_scene(point) -> tuple:
    """The inverse of :func:`to_scene`."""
    x, y, z = point
    return (x, z, y)


# ---------------------------------------------------------------------------
# The experiment
# ---------------------------------------------------------------------------
def _csv(name: str) -> pd.DataFrame:
    with resources.files("sph_core.data").joinpath(name).open() as f:
        return pd.read_csv(f, comment="#")


def experiment_heights() -> pd.DataFrame:
    """The experiment's water heights (m): column ``t`` (s) and one column per gauge x."""
    df = _csv("spheric_test2_kleefsman2005_water_heights.csv")
    out = pd.DataFrame({"t": df["t"]})
    for x in GAUGES_X:
        (col,) = [c for c in df.columns if c.startswith(f"h_x{x:.3f}".replace(".", "p"))]
        out[x] = df[col]
    return out


def experiment_pressures() -> pd.DataFrame:
    """The experiment's front-face pressures (Pa, sensor offsets still in): ``t``, P1..P4."""
    return _csv("spheric_test2_kleefsman2005_pressures_front.csv")


# ---------------------------------------------------------------------------
# Measurements in an SPH state (any driver: positions, densities, pressures)
# ---------------------------------------------------------------------------
def _kernel(scene):
    """W(r^2) of the scene's kernel on arrays (1/m^3), zero outside the support."""
    w, _ = physics._numpy_kernel(scene.kernel)
    P = physics.kernel_params(scene.kernel, scene.h)

    def at(r2):
        r2 = np.asarray(r2, dtype=np.float64)
        return np.where(r2 < P.h2, w(np.minimum(r2, P.h2), P), 0.0)

    return at


def kernel_sums(points, x, rho, mass, scene, p=None, tree=None):
    """(S, Sp) at each of ``points`` (M, 3): S = sum_b (m_b / rho_b) W(|point - x_b|) and,
    with pressures ``p``, Sp = sum_b (m_b / rho_b) p_b W (Sp None otherwise).  ``tree``:
    a ``cKDTree`` of ``x`` already built (default: built here)."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    x = np.asarray(x, dtype=np.float64)
    vol = float(mass) / np.asarray(rho, dtype=np.float64)
    w = _kernel(scene)
    tree = cKDTree(x) if tree is None else tree
    s = np.zeros(len(points))
    sp = None if p is None else np.zeros(len(points))
    for i, near in enumerate(tree.query_ball_point(points, scene.h)):
        if not near:
            continue
        near = np.asarray(near)
        d = x[near] - points[i]
        wv = vol[near] * w(np.einsum("ij,ij->i", d, d))
        s[i] = wv.sum()
        if sp is not None:
            sp[i] = float(wv @ np.asarray(p, dtype=np.float64)[near])
    return s, sp


@functools.cache
def _compiled_sums(kernel: str):
    """``add_sums(points, starts, lo, hi, x, rho, p, mass, P, s, sp)``, compiled for the
    kernel ``kernel``: the shares of the particles ``x`` (N, 3; densities ``rho``,
    pressures ``p``) in :func:`kernel_sums`'s S and Sp at ``points`` (M, 3), added to
    ``s`` and ``sp``.  The points come in sites, site k being ``points[starts[k] :
    starts[k + 1]]`` and reached only by particles inside its box ``lo[k] .. hi[k]``
    (its points' bounding box grown by the support radius): one pass over the particles,
    a few box tests each, where :func:`kernel_sums` builds a tree.  Float64 throughout,
    as :func:`kernel_sums`; only the order of the sums differs.  ``P``:
    :func:`kernel_args`."""
    w = numba.njit(inline="always")(physics._numpy_kernel(kernel)[0])

    @numba.njit(nogil=True, error_model="numpy")
    def add_sums(points, starts, lo, hi, x, rho, p, mass, P, s, sp):
        for i in range(x.shape[0]):
            xi0 = np.float64(x[i, 0])
            xi1 = np.float64(x[i, 1])
            xi2 = np.float64(x[i, 2])
            for k in range(lo.shape[0]):
                if not (lo[k, 0] <= xi0 <= hi[k, 0] and lo[k, 1] <= xi1 <= hi[k, 1] and lo[k, 2] <= xi2 <= hi[k, 2]):
                    continue
                vol = mass / np.float64(rho[i])
                pi = np.float64(p[i])
                for m in range(starts[k], starts[k + 1]):
                    d0 = points[m, 0] - xi0
                    d1 = points[m, 1] - xi1
                    d2 = points[m, 2] - xi2
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    if r2 < P.h2:
                        vw = vol * w(r2, P)
                        s[m] += vw
                        sp[m] += vw * pi

    return add_sums


def kernel_args(kernel: str, h: float) -> tuple:
    """:func:`physics.kernel_params` as a named tuple, the form compiled code reads."""
    kp = vars(physics.kernel_params(kernel, h))
    return namedtuple("KernelParams", list(kp))(**{k: float(v) for k, v in kp.items()})


def _boxes(sites, h: float) -> tuple:
    """The sites' layout as :func:`_compiled_sums` reads it: where each site's points
    start (and the last ends), and each site's bounding box grown by ``h`` (lo, hi)."""
    starts = np.cumsum([0] + [len(pts) for pts in sites]).astype(np.int64)
    lo = np.array([np.min(pts, axis=0) - h for pts in sites], dtype=np.float64)
    hi = np.array([np.max(pts, axis=0) + h for pts in sites], dtype=np.float64)
    return starts, lo, hi


def _arrays(state) -> tuple:
    """A state's x, rho, p as C-contiguous arrays, the form compiled code reads."""
    return tuple(np.ascontiguousarray(a) for a in (state.x, state.rho, state.p))


def gauge_height(x, rho, mass, scene, gauge, floor=0.0, top=None, dz=None, z_start=None):
    """Water height (m) above ``floor`` at a gauge, from a state in the scene's y-up frame.

    ``gauge``: its horizontal position (x, z) in the scene's frame; the line is sampled
    every ``dz`` (default a quarter of the support radius) from ``z_start`` (default
    floor + h / 2) to ``top`` (default the scene's box top).  Returns 0 for a dry gauge.
    """
    h = scene.h
    dz = 0.25 * h if dz is None else dz
    z0 = floor + 0.5 * h if z_start is None else z_start
    top = scene.box_max[1] if top is None else top
    zs = np.arange(z0, top + 0.5 * dz, dz)
    pts = np.column_stack([np.full(len(zs), gauge[0]), zs, np.full(len(zs), gauge[1])])
    s, _ = kernel_sums(pts, x, rho, mass, scene)
    return surface_height(zs, s) - floor


def surface_height(zs, s, level: float = 0.5) -> float:
    """The first height where the kernel sum ``s`` (sampled at ``zs``, upward) falls below
    ``level``, linearly interpolated: 0 if it is below already at ``zs[0]`` (dry), the
    last height if it never falls (the line is full)."""
    zs = np.asarray(zs, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    if s[0] < level:
        return 0.0
    below = np.nonzero(s < level)[0]
    if len(below) == 0:
        return float(zs[-1])
    j = below[0]
    f = (s[j - 1] - level) / (s[j - 1] - s[j])
    return float(zs[j - 1] + f * (zs[j] - zs[j - 1]))


def shepard(s, sp):
    """The Shepard-normalised value sp / s from kernel sums (:func:`kernel_sums`), NaN
    where the kernel sum is below 0.5."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(s >= 0.5, sp / np.where(s > 0, s, 1.0), np.nan)


def probe_pressure(points, x, rho, p, mass, scene, normal=None, offset=None):
    """Shepard-normalised pressure (Pa) at ``points`` (M, 3, scene frame), NaN where the
    kernel sum is below 0.5.  With ``normal`` (unit, into the fluid) each point is first
    moved ``offset`` (default 1.5 h' = 0.75 h) along it: the fluid-only probe."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if normal is not None:
        shift = 1.5 * physics.smoothing_length(scene.h) if offset is None else offset
        points = points + shift * np.asarray(normal, dtype=np.float64)
    return shepard(*kernel_sums(points, x, rho, mass, scene, p=p))


class Probes:
    """The case's gauges and pressure probes, sampled during a run.

    Every ``every_s`` of simulated time (default 1 ms) :meth:`sample` takes a driver's
    fluid state and its wall particles' state and appends one row: the water height at
    each gauge (:func:`gauge_height`'s kernel-sum crossing, fluid only) and, at each
    front probe, the pressure by both definitions: ``fluid`` (fluid only, 1.5 h' into
    the water along the face's normal, Shepard-normalised; the metric's) and ``face``
    (on the face, over fluid and wall particles with their own pressures).  The sums are
    :func:`kernel_sums`'s, taken in compiled code in one pass over the particles (each
    tested against the boxes of the points it could reach); the sums do not depend on
    the particles' order.  At each of :data:`SNAPSHOT_TIMES`
    it also keeps a :func:`side_view` of the fluid.  :meth:`series` returns the columns,
    named as :func:`column`, and the side views.  ``positions``: the probes' points on
    the face in the experiment's frame (default :data:`PROBES`; a peer whose box face lies
    elsewhere has its sensors on its own face).
    """

    def __init__(self, scene, every_s: float = 0.001, positions: dict | None = None):
        if not every_s > 0 or not math.isfinite(every_s):
            raise ValueError(f"every_s must be a number of seconds > 0, got {every_s!r}")
        positions = PROBES if positions is None else positions
        if list(positions) != list(PROBES):
            raise ValueError(f"positions must name the probes {list(PROBES)}, got {list(positions)}")
        self.scene = scene
        self.every_s = float(every_s)
        self.next_t = 0.0
        h = scene.h
        dz = 0.25 * h
        self.zs = np.arange(0.5 * h, scene.box_max[1] + 0.5 * dz, dz)
        lines = [[to_scene((gx, GAUGE_Y, z)) for z in self.zs] for gx in GAUGES_X]
        self.lines = np.asarray(lines, dtype=np.float64)  # (gauges, points, 3)
        normal = np.asarray(to_scene(PROBE_NORMAL), dtype=np.float64)
        self.face = np.asarray([to_scene(positions[k]) for k in PROBES], dtype=np.float64)
        self.inside = self.face + 1.5 * physics.smoothing_length(h) * normal
        self.rows: list[list[float]] = []
        # the sample points in sites (each gauge's line; the probes' points inside the
        # fluid and on the face), each reached only by the particles in its bounding box
        # grown by the support radius (_compiled_sums); the walls reach the face alone
        sites = [*self.lines, np.concatenate([self.inside, self.face])]
        self._points = np.ascontiguousarray(np.concatenate(sites))
        self._boxes = _boxes(sites, h)
        self._face_boxes = _boxes([self.face], h)
        self._sums = _compiled_sums(scene.kernel)
        self._kp = kernel_args(scene.kernel, h)
        self.snapshots: dict = {}  # SNAPSHOT_TIMES -> side_view of the first sample at or after it

    def due(self, t: float) -> bool:
        """Whether a sample is due at simulated time ``t``."""
        return t >= self.next_t - 1e-9 * self.every_s

    def sample(self, t: float, fluid, walls) -> None:
        """One row at time ``t`` from the fluid's state and the walls' (x, rho, p): the sums
        of :func:`kernel_sums` in compiled code, one pass over the particles."""
        sc = self.scene
        m = float(sc.mass)
        s = np.zeros(len(self._points))
        sp = np.zeros(len(self._points))
        self._sums(self._points, *self._boxes, *_arrays(fluid), m, self._kp, s, sp)
        ng = self.lines.shape[0] * self.lines.shape[1]
        ni = len(self.inside)
        heights = [surface_height(self.zs, row) for row in s[:ng].reshape(self.lines.shape[:2])]
        inside = shepard(s[ng : ng + ni], sp[ng : ng + ni])
        sf, spf = s[ng + ni :], sp[ng + ni :]  # views: the walls' shares are added to them
        if len(walls.x):
            self._sums(self.face, *self._face_boxes, *_arrays(walls), m, self._kp, sf, spf)
        face = shepard(sf, spf)
        self.rows.append([float(t), *heights, *inside.tolist(), *face.tolist()])
        for ts in SNAPSHOT_TIMES:
            if ts not in self.snapshots and t >= ts - 1e-9:
                self.snapshots[ts] = side_view(fluid, sc, t)
        # the first multiple of every_s after t, in closed form (a loop of additions never
        # ends where every_s is below t's rounding step)
        k = math.floor((t + 1e-9 * self.every_s) / self.every_s) + 1
        self.next_t = max(k * self.every_s, math.nextafter(t, math.inf))

    def columns(self) -> list[str]:
        return ["t", *(column("height", x) for x in GAUGES_X)] + [
            column(kind, k) for kind in ("fluid", "face") for k in PROBES
        ]

    def series(self) -> dict:
        """{column: 1-D float64 array}: ``t`` (s), ``height@<x>`` (m), ``fluid@P1`` and
        ``face@P1`` .. (Pa); and ``snapshots``: {time: :func:`side_view`} of the
        :data:`SNAPSHOT_TIMES` the run reached."""
        a = np.asarray(self.rows, dtype=np.float64).reshape(-1, len(self.columns()))
        return {**{name: a[:, i] for i, name in enumerate(self.columns())}, "snapshots": dict(self.snapshots)}


def side_view(fluid, scene, t: float, cell: float | None = None) -> dict:
    """The fluid seen from the side (along the tank's width, the scene's z): the mean
    pressure (Pa, rounded) of the particles in each square cell of side ``cell``
    (default the spacing, at least 1 cm) of the x-y plane, None where a cell holds no
    particle; with the cell edges and the time."""
    cell = max(scene.spacing, 0.01) if cell is None else cell
    x = np.asarray(fluid.x, dtype=np.float64)
    nx = max(1, math.ceil((scene.box_max[0] - scene.box_min[0]) / cell))
    ny = max(1, math.ceil((scene.box_max[1] - scene.box_min[1]) / cell))
    ex = scene.box_min[0] + cell * np.arange(nx + 1)
    ey = scene.box_min[1] + cell * np.arange(ny + 1)
    p = np.asarray(fluid.p, dtype=np.float64)
    total, _, _ = np.histogram2d(x[:, 0], x[:, 1], bins=(ex, ey), weights=p)
    count, _, _ = np.histogram2d(x[:, 0], x[:, 1], bins=(ex, ey))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
    grid = [[None if c == 0 else round(float(v), 1) for v, c in zip(row, crow)] for row, crow in zip(mean, count)]
    return {"t": float(t), "x_edges": ex.round(6).tolist(), "y_edges": ey.round(6).tolist(), "p": grid}


def column(kind: str, where) -> str:
    """A series' column name: ``height@0.496``, ``fluid@P1``, ``face@P1``."""
    return f"{kind}@{where:g}" if kind == "height" else f"{kind}@{where}"


def evaluate(series: dict, t_end: float, threshold: float = ARRIVAL_M) -> dict:
    """The case's metrics from :meth:`Probes.series`: per gauge the height RMS (and, for
    the arrival gauges, the arrival error at ``threshold`` m on both series; pass
    :func:`arrival_threshold` of the run's scene), per probe the fluid-only probe's
    :func:`probe_metrics` against the experiment (NaN where the probe never read), each
    judged metric over its tolerance (:func:`tolerance_ratios`) and their count."""
    t = series["t"]
    gauges = gauge_metrics(t, {x: series[column("height", x)] for x in GAUGES_X}, t_end, threshold)
    exp = experiment_pressures()
    probes, rows = {}, {}
    for name in PROBES:
        p = np.nan_to_num(series[column("fluid", name)], nan=0.0)  # a dry probe reads no pressure
        try:
            probes[name] = probe_metrics(t, p, exp["t"], exp[name])
            m = probes[name]
            rows[name] = dict(
                peak_pa=m.peak_pa,
                peak_ratio=m.peak_ratio,
                peak_time_s=m.peak_time_error,
                plateau_pa=m.plateau_pa,
                plateau_ratio=m.plateau_ratio,
                impulse_pa_s=m.impulse_pa_s,
                exp_impulse_pa_s=m.exp_impulse_pa_s,
                impulse_ratio=m.impulse_ratio,
            )
        except ValueError as exc:  # a run too short for the peak or the plateau
            rows[name] = {"note": str(exc)}
    ratios = tolerance_ratios(gauges, probes)
    return {
        "gauges": {f"{x:g}": row for x, row in gauges.items()},
        "probes": rows,
        "arrival_threshold_m": float(threshold),
        **_verdict(ratios),
    }


def _verdict(ratios: dict) -> dict:
    """The verdict on metrics over their tolerances: the ratios, the worst (None where one
    is NaN: not judged whole), which are met and how many."""
    values = list(ratios.values())
    worst = None if any(math.isnan(v) for v in values) else max(values)
    return {
        "tolerance_ratios": ratios,
        "worst_ratio": worst,
        "met": {k: bool(r <= 1.0) for k, r in ratios.items()},
        "met_count": int(sum(r <= 1.0 for r in ratios.values())),
        "tolerance_count": len(ratios),
    }


# each judged metric: (its field in a gauge's or probe's row, the tolerance's key, whether
# the value is a ratio, judged as |value - 1|, rather than an error judged as |value|)
_JUDGED = {
    "height_rms_m": ("height_rms_m", False),
    "arrival_s": ("arrival_s", False),
    "peak_ratio": ("peak_ratio", True),
    "peak_time_s": ("peak_time_error", False),
    "plateau_ratio": ("plateau_ratio", True),
    "impulse_ratio": ("impulse_ratio", True),
}


def judged_keys() -> list[str]:
    """The judged metrics' keys in :func:`tolerance_ratios`' order: ``height_rms_m@0.496``
    ... ``arrival_s@1.488`` ... ``impulse_ratio@P1``."""
    keys = []
    for x in GAUGES_X:
        keys.append(f"height_rms_m@{x:g}")
        if x in ARRIVAL_GAUGES:
            keys.append(f"arrival_s@{x:g}")
    for kind in ("peak_ratio", "peak_time_s", "plateau_ratio", "impulse_ratio"):
        keys += [f"{kind}@{name}" for name in TOLERANCES[kind]]
    return keys


def tolerance(key: str) -> float:
    """The tolerance of a judged metric's key (``arrival_s@1.488`` -> 0.03)."""
    kind, where = key.split("@")
    tol = TOLERANCES[kind]
    return float(tol if not isinstance(tol, dict) else tol[float(where) if kind == "height_rms_m" else where])


def ratio_to_tolerance(key: str, value: float) -> float:
    """A judged metric's value over its tolerance (``|value| / tol``, a ratio's
    ``|value - 1| / tol``): at most 1 where met, NaN where the value is NaN."""
    kind = key.split("@")[0]
    dev = value - 1.0 if _JUDGED[kind][1] else value
    return float(abs(dev) / tolerance(key))


def metric_values(ev: dict) -> dict:
    """Each judged metric's value (:func:`judged_keys`) in an :func:`evaluate` result (or a
    record's ``metrics``), NaN where it is missing: the signed errors and the ratios
    themselves, not their ratio to the tolerance."""
    out = {}
    gauges, probes = ev.get("gauges") or {}, ev.get("probes") or {}
    for key in judged_keys():
        kind, where = key.split("@")
        row = (gauges.get(where) if kind in ("height_rms_m", "arrival_s") else probes.get(where)) or {}
        v = row.get(kind)  # a row's fields are named as the metrics
        out[key] = float(v) if isinstance(v, (int, float)) and v is not None else math.nan
    return out


def tolerance_ratios(gauges: dict, probes: dict) -> dict:
    """Each judged metric over its tolerance (:func:`ratio_to_tolerance`): at most 1 where
    the tolerance is met, NaN where the metric could not be computed (a probe missing
    from ``probes``: the run never reached its peak; an impulse the run did not cover).
    ``gauges``: :func:`gauge_metrics`; ``probes``: name -> :class:`ProbeMetrics`."""
    out = {}
    for x, row in gauges.items():
        out[f"height_rms_m@{x:g}"] = ratio_to_tolerance(f"height_rms_m@{x:g}", row["height_rms_m"])
        if "arrival_s" in row:
            out[f"arrival_s@{x:g}"] = ratio_to_tolerance(f"arrival_s@{x:g}", row["arrival_s"])
    for kind in ("peak_ratio", "peak_time_s", "plateau_ratio", "impulse_ratio"):
        field = _JUDGED[kind][0]
        for name in TOLERANCES[kind]:
            m = probes.get(name)
            out[f"{kind}@{name}"] = math.nan if m is None else ratio_to_tolerance(f"{kind}@{name}", getattr(m, field))
    return out


def ensemble(evaluations: list[dict]) -> dict:
    """The verdict on K runs of one configuration that differ only by a perturbation far
    below the resolution (:func:`evaluate` results or records' ``metrics``): per judged
    metric the median, minimum, maximum and range of its value over the runs (NaN values
    left out; the median NaN where none has one), the median's ratio to the tolerance and
    ``resolved``: whether the range is at most the tolerance (a metric whose runs spread
    more than its tolerance is not measured at this resolution, whatever its median).
    The verdict (:func:`_verdict`) is on the medians; ``unresolved`` lists the metrics
    whose range exceeds their tolerance."""
    if not evaluations:
        raise ValueError("an ensemble needs at least one run")
    values = [metric_values(ev) for ev in evaluations]
    rows, ratios = {}, {}
    for key in judged_keys():
        v = np.array([row[key] for row in values], dtype=np.float64)
        v = v[np.isfinite(v)]
        med = float(np.median(v)) if len(v) else math.nan
        lo, hi = (float(v.min()), float(v.max())) if len(v) else (math.nan, math.nan)
        rows[key] = {
            "median": med,
            "min": lo,
            "max": hi,
            "range": hi - lo,
            "runs": int(len(v)),
            "tolerance": tolerance(key),
            "resolved": bool(len(v) == len(values) and hi - lo <= tolerance(key)),
        }
        ratios[key] = ratio_to_tolerance(key, med)
    return {
        "members": len(evaluations),
        "metrics": rows,
        "unresolved": [k for k, r in rows.items() if not r["resolved"]],
        **_verdict(ratios),
    }


# ---------------------------------------------------------------------------
# What the gauge can see
# ---------------------------------------------------------------------------
def layer_reading(scene, thickness: float, gauge=(1.0, 0.5)) -> float:
    """The gauge's reading (m) of a still flat layer of water ``thickness`` m thick on the
    scene's floor (y = box_min[1]): ``k = round(thickness / dy)`` layers (at least one) of
    the scene's lattice (spacings dx, dy, dz), squeezed or stretched to ``thickness / k``
    apart vertically, at density rho0, each particle carrying the scene's mass per lattice
    cell volume times its own cell's; wide enough that the gauge at ``gauge`` (x, z in the
    scene's frame) sees no edge.  :func:`gauge_height` on that state."""
    d = scene.lattice_spacings()
    floor = scene.box_min[1]
    k = max(1, round(thickness / d[1]))
    dy = thickness / k
    reach = scene.h + 2 * max(d[0], d[2])
    ix = np.arange(-math.ceil(reach / d[0]), math.ceil(reach / d[0]) + 1)
    iz = np.arange(-math.ceil(reach / d[2]), math.ceil(reach / d[2]) + 1)
    gx, gy, gz = np.meshgrid(ix, np.arange(k), iz, indexing="ij")
    x = np.stack(
        [gauge[0] + (gx.ravel() + 0.5) * d[0], floor + (gy.ravel() + 0.5) * dy, gauge[1] + (gz.ravel() + 0.5) * d[2]],
        axis=1,
    )
    rho = np.full(len(x), scene.rho0)
    mass = scene.mass * dy / d[1]
    return float(gauge_height(x, rho, mass, scene, gauge, floor=floor, top=floor + thickness + 2 * scene.h))


def gauge_floor(scene, tol: float = GAUGE_FLOOR_TOLERANCE, step: float = 0.01) -> float:
    """The gauge's floor (m): the thinnest still flat layer (:func:`layer_reading`) that
    :func:`gauge_height` reads within ``tol`` of its thickness, as does every thicker one
    scanned (thicknesses ``step`` support radii apart, up to two support radii).  A film
    thinner than this reads too thin or dry: a threshold below it is not one the run's
    gauge can see."""
    h = scene.h
    thick = h * np.arange(step, 2.0 + 0.5 * step, step)
    good = np.array([abs(layer_reading(scene, d) - d) <= tol * d for d in thick])
    if not good[-1]:
        raise ValueError(f"the gauge misreads a layer {thick[-1]:g} m thick by more than {tol:.0%}")
    bad = np.nonzero(~good)[0]
    return float(thick[bad[-1] + 1] if len(bad) else thick[0])


def arrival_threshold(scene) -> float:
    """The height (m) at which the run's arrival is judged, on its series and the
    experiment's alike: :data:`ARRIVAL_M` or the run's :func:`gauge_floor`, the larger."""
    return max(ARRIVAL_M, gauge_floor(scene))


# ---------------------------------------------------------------------------
# The ideal dam break (Ritter 1892), beside the experiment
# ---------------------------------------------------------------------------
GATE_X = COLUMN[0][0]  # the column's front at rest (m, the experiment's frame)


def ritter_depth(x, t, depth: float = COLUMN[1][2], gate: float = GATE_X, g: float = G) -> np.ndarray:
    """The ideal dam-break depth (m) on a dry bed (Ritter): with c0 = sqrt(g H0) and
    s = gate - x the distance from the gate along the flow (toward the box),
    h = (2 c0 - s / t)^2 / (9 g) for -c0 t <= s <= 2 c0 t, H0 behind the rarefaction
    (s < -c0 t) and 0 ahead of the front (s > 2 c0 t); H0 everywhere at t <= 0.  Valid
    until a reflection reaches x (:func:`ritter_valid_until`)."""
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    c0 = math.sqrt(g * depth)
    s = gate - x
    with np.errstate(divide="ignore", invalid="ignore"):
        h = (2 * c0 - s / t) ** 2 / (9 * g)
        h = np.where(s < -c0 * t, depth, np.where(s > 2 * c0 * t, 0.0, h))
    return np.where(t <= 0, depth, h)


def ritter_valid_until(x: float, depth: float = COLUMN[1][2], g: float = G) -> float:
    """The time (s) until which no reflection has certainly reached x (the experiment's
    frame), as far as the ideal solution can tell: the rarefaction's head runs upstream at
    c0 = sqrt(g H0) to the back wall (x = 3.22 m) and, reflected, back at no more than c0;
    downstream of the gate the front reaches the box's face at 2 c0 and a disturbance
    from it returns upstream at no more than c0 (against the flow it is slower).  Behind
    the box (x below its face) the ideal solution never applies: 0."""
    c0 = math.sqrt(g * depth)
    face = BOX[1][0]
    if x < face:
        return 0.0
    back = (TANK[0] - GATE_X + TANK[0] - x) / c0
    if x >= GATE_X:
        return back
    return min(back, (GATE_X - face) / (2 * c0) + (x - face) / c0)


# ---------------------------------------------------------------------------
# Metrics of saved series against the experiment (each a pure function)
# ---------------------------------------------------------------------------
def _series(t, y):
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.ndim != 1 or t.shape != y.shape or len(t) < 2:
        raise ValueError(f"a series needs matching 1-D t and values of length >= 2, got {t.shape} and {y.shape}")
    if not np.all(np.diff(t) > 0):
        raise ValueError("a series' times must increase")
    return t, y


def rms_error(t, y, t_ref, y_ref, t_end: float, t_start: float = 0.0) -> float:
    """RMS of the series (linearly interpolated) minus the reference over the reference's
    points in [t_start, t_end] that the series covers."""
    t, y = _series(t, y)
    t_ref, y_ref = _series(t_ref, y_ref)
    keep = (t_ref >= t_start) & (t_ref <= t_end) & (t_ref >= t[0]) & (t_ref <= t[-1])
    if not keep.any():
        raise ValueError(f"no reference point in [{t_start}, {t_end}] s within the series' {t[0]}-{t[-1]} s")
    diff = np.interp(t_ref[keep], t, y) - y_ref[keep]
    return float(np.sqrt(np.mean(diff * diff)))


def arrival_time(t, y, threshold: float = ARRIVAL_M) -> float:
    """The first time the series reaches ``threshold`` (linearly interpolated); NaN if never."""
    t, y = _series(t, y)
    at = np.nonzero(y >= threshold)[0]
    if len(at) == 0:
        return math.nan
    j = at[0]
    if j == 0:
        return float(t[0])
    f = (threshold - y[j - 1]) / (y[j] - y[j - 1])
    return float(t[j - 1] + f * (t[j] - t[j - 1]))


def moving_average(t, y, window_s: float = FILTER_S, dt: float = 0.001):
    """The series on a uniform grid of step ``dt`` (linear interpolation) through a centred
    moving average over ``window_s`` (an odd number of samples, at least one): simulation
    and experiment go through exactly the same filter.  Returns (grid, filtered); the
    ends, where the window does not fit, are dropped."""
    t, y = _series(t, y)
    grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    grid = grid[grid <= t[-1]]
    values = np.interp(grid, t, y)
    k = max(1, 2 * int(round(0.5 * window_s / dt)) + 1)
    if k > len(values):
        raise ValueError(f"a {window_s} s window is longer than the series")
    half = k // 2
    kernel = np.full(k, 1.0 / k)
    return grid[half : len(grid) - half], np.convolve(values, kernel, mode="valid")


def remove_offset(t, y, window=OFFSET_WINDOW_S):
    """The series less its mean over ``window`` (a sensor's zero offset)."""
    t, y = _series(t, y)
    keep = (t >= window[0]) & (t <= window[1])
    if not keep.any():
        raise ValueError(f"no sample in the offset window {window} s")
    return y - y[keep].mean()


def peak(t, y, t_min: float = -math.inf, t_max: float = math.inf) -> tuple[float, float]:
    """(largest value, its time) within [t_min, t_max]."""
    t, y = _series(t, y)
    keep = (t >= t_min) & (t <= t_max)
    if not keep.any():
        raise ValueError(f"no sample in [{t_min}, {t_max}] s")
    i = int(np.argmax(np.where(keep, y, -np.inf)))
    return float(y[i]), float(t[i])


def window_mean(t, y, window=PLATEAU_S) -> float:
    """Mean of the series over [window[0], window[1]]."""
    t, y = _series(t, y)
    keep = (t >= window[0]) & (t <= window[1])
    if not keep.any():
        raise ValueError(f"no sample in {window} s")
    return float(y[keep].mean())


@dataclass(frozen=True)
class ProbeMetrics:
    """One probe against the experiment, both series offset-free and filtered alike."""

    peak_pa: float
    peak_t: float
    exp_peak_pa: float
    exp_peak_t: float
    plateau_pa: float
    exp_plateau_pa: float
    impulse_pa_s: float = math.nan
    exp_impulse_pa_s: float = math.nan

    @property
    def impulse_ratio(self) -> float:
        return self.impulse_pa_s / self.exp_impulse_pa_s

    @property
    def peak_ratio(self) -> float:
        return self.peak_pa / self.exp_peak_pa

    @property
    def peak_time_error(self) -> float:
        return self.peak_t - self.exp_peak_t

    @property
    def plateau_ratio(self) -> float:
        return self.plateau_pa / self.exp_plateau_pa


def impulse(t, y, window=IMPULSE_S) -> float:
    """The integral of the series over [window[0], window[1]] (trapezoids on its samples,
    the ends linearly interpolated): Pa s for a pressure.  ``ValueError`` where the series
    does not cover the window."""
    t, y = _series(t, y)
    a, b = window
    if t[0] > a or t[-1] < b:
        raise ValueError(f"the series' {t[0]:g}-{t[-1]:g} s does not cover the window {window} s")
    inner = (t > a) & (t < b)
    tt = np.concatenate([[a], t[inner], [b]])
    yy = np.concatenate([[np.interp(a, t, y)], y[inner], [np.interp(b, t, y)]])
    return float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)))


def probe_metrics(
    t, p, t_exp, p_exp, window_s: float = FILTER_S, plateau=PLATEAU_S, impulse_window=IMPULSE_S
) -> ProbeMetrics:
    """Peak (value and time) and plateau mean of a simulated probe series and of the
    experiment's, each with its zero offset removed and through the same
    :func:`moving_average`; and the :func:`impulse` of both offset-free series over
    ``impulse_window`` (unfiltered: a centred moving average leaves the integral of a pulse
    inside the window unchanged), NaN where the run ends before the window does."""
    t, p = _series(t, p)
    t_exp, p_exp = _series(t_exp, p_exp)
    p0, pe0 = remove_offset(t, p), remove_offset(t_exp, p_exp)
    tf, pf = moving_average(t, p0, window_s)
    te, pe = moving_average(t_exp, pe0, window_s)
    end = min(tf[-1], te[-1])
    sim_peak = peak(tf, pf, t_max=end)
    exp_peak = peak(te, pe, t_max=end)
    try:
        imp = impulse(t, p0, impulse_window), impulse(t_exp, pe0, impulse_window)
    except ValueError:
        imp = (math.nan, math.nan)
    return ProbeMetrics(
        sim_peak[0],
        sim_peak[1],
        exp_peak[0],
        exp_peak[1],
        window_mean(tf, pf, plateau),
        window_mean(te, pe, plateau),
        *imp,
    )


def gauge_metrics(t, heights: dict, t_end: float, threshold: float = ARRIVAL_M) -> dict:
    """Per gauge x: RMS height error over [0, t_end] against the experiment, and for the
    :data:`ARRIVAL_GAUGES` the arrival time error (simulation minus experiment), both
    series' arrival taken at ``threshold`` m."""
    exp = experiment_heights()
    out = {}
    for x, h in heights.items():
        row = {"height_rms_m": rms_error(t, h, exp["t"], exp[x], t_end)}
        if x in ARRIVAL_GAUGES:
            row["arrival_s"] = arrival_time(t, h, threshold) - arrival_time(exp["t"], exp[x], threshold)
        out[x] = row
    return out


def judge(gauges: dict, probes: dict) -> dict:
    """Each tolerance met or not: {"height_rms_m@0.992": True, "peak_ratio@P1": ...}; a
    metric that could not be computed (NaN) is not met."""
    return {k: bool(r <= 1.0) for k, r in tolerance_ratios(gauges, probes).items()}


def hydrostatic_pressure(depth) -> np.ndarray:
    """rho0 g depth (Pa): the column's pressure at rest."""
    return RHO0 * G * np.asarray(depth, dtype=np.float64)
