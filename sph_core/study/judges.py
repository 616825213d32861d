"""How the study judges a run of each named scene: its validation metric, the series and
states it collects on the way, whether the still-water detectors apply, and its speed
scale (for the predicted time-step bounds).  One :class:`Judge` per preset of
:mod:`sph_core.sim.scenes`, so the sweep and the peer study never branch on a scene's
name; a scene without its own judge (the thesis cube, a JSON scene) gets the settled
pool's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sph_core.sim import diagnostics, physics, spheric
from sph_core.study import validation


def _gravity(scene) -> float:
    return float(np.linalg.norm(scene.gravity))


def _free_fall(scene) -> float:
    """Speed after falling the container's height: sqrt(2 g H) (m/s)."""
    return math.sqrt(2 * _gravity(scene) * (scene.box_max[1] - scene.box_min[1]))


def _surge_front(x, t, scene) -> tuple:
    """(T, Z, Z_body, column height) of the dam break at time t (Martin & Moyce's units)."""
    return (
        float(validation.dimensionless_time(t, scene)),
        validation.surge_front(x, scene),
        validation.body_front(x, scene),
        validation.column_height(x, scene),
    )


def _front_metric(scene, state, series, frames, initial_energy):
    """The shifted RMS of the body front against Martin & Moyce (validation.front_errors),
    with the raw fronts, the column height and the front series."""
    T, Z, Zb, hc = (list(c) for c in zip(*series))
    extra = {
        "front": [[t, z] for t, z in zip(T, Z)],
        "front_body": [[t, z] for t, z in zip(T, Zb)],
        "column_height": [[t, c] for t, c in zip(T, hc)],
    }
    try:
        extra.update(validation.front_errors(T, Z, Zb))
        return extra["front_shifted_rms"], extra
    except ValueError as exc:  # a short (stability) run does not reach T = 3
        return None, {**extra, "note": str(exc)}


def _tank_metric(scene, state, series, frames, initial_energy):
    """The per-particle pressure error (validation.particle_pressure_error), the worst over
    ``frames`` (the last third of the run, the final state among them: a still tank's
    pressure rings, so one state alone may catch a lucky phase), with the final state's
    value and the layer- and time-averaged profile error over the same frames."""
    e = validation.hydrostatic_errors(frames, scene)
    e["profile_error"] = e["pressure_rms"]
    e["particle_error"] = max(validation.particle_pressure_error(f, scene) for f in frames)
    e["particle_error_final"] = validation.particle_pressure_error(state, scene)
    e["predicted_gradient_error"] = 1.0 / physics.lattice_gradient_sum(scene.h, scene.spacing, scene.kernel) - 1.0
    return e["particle_error"], e


def _pool_metric(scene, state, series, frames, initial_energy):
    """No analytic answer: the mean density deviation |rho/rho0 - 1| of the final state,
    with the kinetic energy left in the settled pool and the momentum drift as extras."""
    m = diagnostics.metrics(state, scene)
    extra = {
        "rho_dev_max": m["rho_max_deviation"],
        "rho_mean_ratio": m["rho_mean_ratio"],
        "kinetic_energy_fraction": m["kinetic_energy_j"] / max(initial_energy, 1e-300),
        "momentum_drift": float(np.linalg.norm(m["momentum_kg_m_s"])) / (scene.n * scene.mass * _free_fall(scene)),
    }
    ratio = state.rho.astype(np.float64) / scene.rho0
    return float(np.abs(ratio - 1).mean()), extra


PLOT_EVERY_S = 0.005  # the saved series of a probed run: 5 ms apart, each column filtered alike


def _probed_metric(scene, state, series, frames, initial_energy):
    """SPHERIC Test 2 (:func:`sph_core.sim.spheric.evaluate`, arrivals at the run's
    :func:`~sph_core.sim.spheric.arrival_threshold`): the worst tolerance ratio (at most 1
    where every tolerance is met; None where some metric could not be computed), with
    every metric, and the series 5 ms apart through the metric's own
    moving average (the report's time-series figures)."""
    ev = spheric.evaluate(series, float(series["t"][-1]), spheric.arrival_threshold(scene))
    t = series["t"]
    saved = {}
    if len(t) > 2 * round(spheric.FILTER_S / 0.001):
        for name, y in series.items():
            if name in ("t", "snapshots"):
                continue
            grid, f = spheric.moving_average(t, np.nan_to_num(y, nan=0.0), spheric.FILTER_S)
            keep = slice(None, None, max(1, round(PLOT_EVERY_S / 0.001)))
            saved[name] = [round(float(v), 6) for v in f[keep]]
        saved["t"] = [round(float(v), 6) for v in grid[keep]]
    views = series.get("snapshots") or {}
    return ev["worst_ratio"], {**ev, "series": saved, "snapshots": [views[t] for t in sorted(views)]}


@dataclass(frozen=True)
class Judge:
    """What the study measures on one preset.

    ``metric(scene, final_state, series, frames, initial_energy) -> (error, extras)``:
    the validation metric (lower is better; None where the run cannot be judged);
    ``series(x, t, scene)``: one sample of the time series the metric reads, taken at
    the start and after every check (None: no series); ``frames_after``: the fraction of
    the run after which the states are kept for the metric (None: none kept); ``still``:
    the still-water detectors of :class:`sph_core.sim.diagnostics.Monitor` apply;
    ``speed(scene)``: the flow's speed scale (m/s) for the time-step bounds;
    ``sampler(scene)``: an object that samples the run at its own simulated-time rate
    (``due(t)``, ``sample(t, fluid_state, wall_state)``, ``series()``; the case's probes),
    whose ``series()`` the metric then reads as its ``series`` (None: no sampler).
    """

    metric: Callable
    speed: Callable
    series: Callable | None = None
    frames_after: float | None = None
    still: bool = False
    sampler: Callable | None = None

    def keeps_frame(self, t: float, t_end: float) -> bool:
        return self.frames_after is not None and t >= self.frames_after * t_end


SETTLED_POOL = Judge(metric=_pool_metric, speed=_free_fall)
JUDGES = {
    # still water: the hydrostatic pressure over the last third of the run
    "hydrostatic": Judge(metric=_tank_metric, speed=lambda scene: 0.0, frames_after=2.0 / 3.0, still=True),
    # the collapse speed sqrt(2 g 2a) of a column of width a and height 2a
    "dam-break": Judge(
        metric=_front_metric,
        speed=lambda scene: math.sqrt(2 * _gravity(scene) * 2 * scene.extra["a"]),
        series=_surge_front,
    ),
    "thesis-cube": SETTLED_POOL,
    # the MARIN dam break: gauges and probes every millisecond; the column's free fall
    "spheric-test2": Judge(
        metric=_probed_metric,
        speed=lambda scene: math.sqrt(2 * _gravity(scene) * scene.extra["depth"]),
        sampler=spheric.Probes,
    ),
}


def judge(scene) -> Judge:
    """The judge of ``scene``'s preset (the settled pool's for a scene without one)."""
    return JUDGES.get(scene.name, SETTLED_POOL)
