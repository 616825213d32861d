"""The floor of a step: the bare pair arithmetic of the model over a fixed neighbour list.

numba-parallel's step is a grid (keys, counting sort, reorder), a density pass that
also searches the 27 cells and records the neighbour list, a force pass over that list
and the integration.  Its *floor* is what no search can avoid: one density pass and one
force pass over a precomputed list of the same particles, sorted by cell, with
``prange`` and the very same compiled formulas (the driver's own
``parallel_list_density``, the density pass of its Verlet list, and
``parallel_forces``).  Mirror ghosts (the ``boundary="mirror"`` option) are not in the
floor: it is the fluid's pair loop alone.

:func:`measure_floor` times the step and its floor *alternately, on the same states, in
one process*: the step runs as configured (its Verlet skin included), and after every
``every`` kept steps a second driver at skin 0 takes the state the step has reached,
builds its grid and list outside the clock, and times the two passes.  So the floor
does the pair work the steps around it do (a falling cube gathers neighbours as it
goes), and load on the machine falls on both alike; the load around the whole run is
recorded (:mod:`sph_core.machine.loadcheck`).  ``sphbench bench --floor`` and asv's
``Floor`` report a step as a multiple of it.
"""

from __future__ import annotations

import time

import numpy as np

from sph_core.bench.protocol import TimedSteps, validate_counts
from sph_core.machine import loadcheck
from sph_core.sim.drivers import make_driver
from sph_core.sim.drivers.base import in_particle_order
from sph_core.sim.scene import Scene

DRIVER = "numba-parallel"
# the scenes of asv's Floor benchmark (benchmarks.common.floor_scene) and how the report
# names them: the protocol's best configuration, and the Peers benchmark's scene, where the
# suite's target for the driver (within 2x of its floor) applies
SCENES = {
    "protocol": "thesis lattice (0.95 h, ~7 neighbours), linear key, skin 0.4 h",
    "peers": "h = 2 spacings (~30 neighbours, dt 2.5 ms), linear key, skin 0",
}
DEFAULT_STEPS = 200
DEFAULT_WARMUP = 20
DEFAULT_EVERY = 10  # kept steps between two floor samples
METHOD = "alternating"  # the record's ``method``: step and floor alternately on the same states


def prepare(scene: Scene):
    """numba-parallel for ``scene`` at skin 0, with its grid built and its own density
    pass run: data sorted by cell and the neighbour list (every pair 0 < r < h) in
    ``nbr`` / ``nbr_count``; its step and the floor's two passes compiled."""
    drv = make_driver(DRIVER, scene.replace(skin=0.0))
    drv.warm_up()
    drv._grid()
    drv._density()
    density_pass(drv)  # compiled here, outside any clock
    force_pass(drv)
    return drv


def take_state(floor_drv, drv) -> None:
    """``floor_drv`` (skin 0, from :func:`prepare`) onto ``drv``'s current state, walls
    included (positions, velocities, and the density where the model carries it), read
    from ``drv``'s arrays without running any of its stages; then its grid and list are
    built on that state."""
    x, v, rho = in_particle_order(drv.ids, drv.x, drv.v, drv.rho)
    floor_drv._set_all(x, v, rho if drv.continuity else None)
    floor_drv._grid()
    floor_drv._density()


def density_pass(drv) -> None:
    """The floor's density pass, the model's density equation over the driver's list:
    summation density and pressure; or, for continuity density, the pressure of the
    carried density and the continuity equation's pair pass (``parallel_continuity``,
    which the step runs in its integrate stage, after the kick), so that a continuity
    model's floor holds its pair arithmetic too."""
    k = drv.kern
    k.parallel_list_density(drv.x, drv.rho, drv.p, drv.P, drv.nbr, drv.nbr_count, drv.nbr, drv.nbr_count, False)
    if drv.continuity:  # the rate it adds to is scratch: the force pass overwrites it
        k.parallel_continuity(drv.x, drv.v, drv.drho, drv.P, drv.nbr, drv.nbr_count, drv.ids, drv.n_fluid)


def force_pass(drv) -> None:
    """The floor's force pass: the driver's own force pass over its list."""
    drv.kern.parallel_forces(
        drv.x, drv.v, drv.rho, drv.p, drv.acc, drv.drho, drv.P, drv.nbr, drv.nbr_count, drv.ids, drv.n_fluid, drv.chunks
    )


def measure_floor(
    scene: Scene,
    steps: int = DEFAULT_STEPS,
    warmup: int = DEFAULT_WARMUP,
    every: int = DEFAULT_EVERY,
    check_every: int = 50,
    monitor: loadcheck.Monitor | None = None,
    progress=None,
) -> dict:
    """Time numba-parallel's step on ``scene`` and its floor alternately on the same states.

    ``steps`` steps are timed one by one (the first ``warmup`` dropped); after every
    ``every`` kept steps, one density and one force pass over a list of every pair
    0 < r < h of the state reached (:func:`take_state`, outside the clock).  The step is
    checked for divergence every ``check_every`` steps, as the protocol does.
    ``monitor``: a :class:`loadcheck.Monitor` whose window before the run may already be
    taken; ``progress``: optional ``progress(done_steps)``.

    Returns ``density_pass`` ("summation", or "continuity": the floor's density pass is
    the continuity pair pass, :func:`density_pass`) and, in ms: ``step_ms`` (mean of the
    kept steps: a Verlet list's rebuilds included) and ``step_median_ms``; ``floor_ms``
    (mean of the floor samples: density + forces), ``floor_median_ms``, ``density_ms``,
    ``forces_ms`` (means per pass); ``ratio`` = ``step_ms / floor_ms`` and ``ratio_range``
    (the smallest and largest of each block's mean step over the floor that follows it);
    ``samples`` (floor samples), ``pairs`` (their mean count of ordered pairs (i, j), i !=
    j, r < h), ``neighbours_mean``, the pair interactions per second (``pairs_per_s``: 2
    pairs per floor, one per pass; ``density_pairs_per_s``, ``forces_pairs_per_s``),
    ``diverged`` / ``divergence`` / ``diverged_at_step`` (no ratio then), and ``load``.
    """
    validate_counts(steps, warmup, every)
    monitor = monitor if monitor is not None else loadcheck.Monitor()
    if monitor.load["before"] is None:
        monitor.before()
    drv = make_driver(DRIVER, scene)
    timed = TimedSteps(drv, scene, steps, check_every, progress)
    drv.warm_up()
    floor_drv = prepare(scene)
    clock = time.perf_counter
    dens, forc, pairs, blocks = [], [], [], []
    monitor.start()
    for s in timed:
        if s > warmup and (s - warmup) % every == 0:
            take_state(floor_drv, drv)
            t0 = clock()
            density_pass(floor_drv)
            t1 = clock()
            force_pass(floor_drv)
            t2 = clock()
            dens.append(t1 - t0)
            forc.append(t2 - t1)
            pairs.append(int(floor_drv.nbr_count.sum()))
            blocks.append(float(np.mean(timed.samples[-every:])) / (t2 - t0))
    step_s, reason, at = timed.samples, timed.reason, timed.at
    monitor.stop()
    monitor.after()
    out = dict(
        driver=DRIVER,
        method=METHOD,
        n=scene.n,
        steps=steps,
        warmup=warmup,
        every=every,
        threads=drv.threads(),
        scene=scene.to_dict(),
        driver_info=drv.info(),
        diverged=reason is not None,
        divergence=reason,
        diverged_at_step=at,
        load=monitor.record(),
        samples=len(dens),
        density_pass="continuity" if drv.continuity else "summation",
    )
    if reason is not None or not dens:
        return out
    kept = np.asarray(step_s[warmup:]) * 1e3
    dens, forc = np.asarray(dens) * 1e3, np.asarray(forc) * 1e3
    both = dens + forc
    mean_pairs = float(np.mean(pairs))

    def rate(count, ms):
        return count / (ms * 1e-3) if ms > 0 else None

    out.update(
        step_ms=float(kept.mean()),
        step_median_ms=float(np.median(kept)),
        floor_ms=float(both.mean()),
        floor_median_ms=float(np.median(both)),
        density_ms=float(dens.mean()),
        forces_ms=float(forc.mean()),
        ratio=float(kept.mean() / both.mean()),
        ratio_range=[float(min(blocks)), float(max(blocks))],
        pairs=mean_pairs,
        neighbours_mean=mean_pairs / scene.n,
        pairs_per_s=rate(2 * mean_pairs, float(both.mean())),
        density_pairs_per_s=rate(mean_pairs, float(dens.mean())),
        forces_pairs_per_s=rate(mean_pairs, float(forc.mean())),
    )
    return out
