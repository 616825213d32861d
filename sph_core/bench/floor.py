"""The floor of a step: the bare pair arithmetic of the model over a fixed neighbour list.

numba-parallel's step is a grid (keys, counting sort, reorder), a density pass that
also searches the 27 cells and records the neighbour list, a force pass over that list
and the integration.  Its *floor* is what no search can avoid: one density pass and one
force pass over a precomputed list of the same particles, sorted by cell, with
``prange`` and the very same compiled formulas (the driver's own
``parallel_list_density``, the density pass of its Verlet list, and
``parallel_forces``).  :func:`measure_floor` builds the driver's state once, the list
once (pairs 0 < r < h: skin 0), and times only those two passes; ``sphbench bench
--floor`` and asv's ``Floor`` report a step as a multiple of it.  Mirror ghosts (the
``boundary="mirror"`` option) are not in the floor: it is the fluid's pair loop alone.
"""

from __future__ import annotations

import time

import numpy as np

from sph_core.sim.drivers import make_driver
from sph_core.sim.scene import Scene

DRIVER = "numba-parallel"
# the scenes of asv's Floor benchmark (benchmarks.common.floor_scene) and how the report
# names them: the protocol's best configuration, and the Peers benchmark's scene, where the
# suite's target for the driver (within 2x of its floor) applies
SCENES = {
    "protocol": "thesis lattice (0.95 h, ~7 neighbours), linear key, skin 0.4 h",
    "peers": "h = 2 spacings (~30 neighbours, dt 2.5 ms), linear key, skin 0",
}
DEFAULT_STEPS = 20
DEFAULT_WARMUP = 3


def prepare(scene: Scene, settle_steps: int = 0):
    """numba-parallel for ``scene`` (skin 0), compiled, ``settle_steps`` steps on, with its
    grid built and its own density pass run: data sorted by cell and the neighbour list
    (every pair 0 < r < h) in ``nbr`` / ``nbr_count``."""
    drv = make_driver(DRIVER, scene.replace(skin=0.0))
    drv.warm_up()
    drv.step(settle_steps)
    drv._grid()
    drv._density()
    return drv


def density_pass(drv) -> None:
    """The floor's density pass: summation density and pressure over the driver's list."""
    drv.kern.parallel_list_density(drv.x, drv.rho, drv.p, drv.P, drv.nbr, drv.nbr_count, drv.nbr, drv.nbr_count, False)


def force_pass(drv) -> None:
    """The floor's force pass: the driver's own force pass over its list."""
    drv.kern.parallel_forces(
        drv.x, drv.v, drv.rho, drv.p, drv.acc, drv.drho, drv.P, drv.nbr, drv.nbr_count, drv.ids, drv.n_fluid, drv.chunks
    )


def measure_floor(
    scene: Scene, steps: int = DEFAULT_STEPS, warmup: int = DEFAULT_WARMUP, settle_steps: int = 0
) -> dict:
    """Time the floor of numba-parallel on ``scene``: ``warmup + steps`` rounds of one density
    and one force pass over one fixed list (the first ``warmup`` dropped).

    Returns medians in ms (``density_ms``, ``forces_ms``, ``step_ms`` = both passes), the
    list's ``pairs`` (ordered (i, j), i != j, r < h), ``neighbours_mean``, and the pair
    interactions per second (``pairs_per_s``: 2 pairs per step, one per pass, over
    ``step_ms``; ``density_pairs_per_s``, ``forces_pairs_per_s`` per pass).
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if warmup < 0:
        raise ValueError(f"warmup must be >= 0, got {warmup}")
    drv = prepare(scene, settle_steps)
    clock = time.perf_counter
    dens, forc = [], []
    for _ in range(warmup + steps):
        t0 = clock()
        density_pass(drv)
        t1 = clock()
        force_pass(drv)
        t2 = clock()
        dens.append(t1 - t0)
        forc.append(t2 - t1)
    dens = np.asarray(dens[warmup:]) * 1e3
    forc = np.asarray(forc[warmup:]) * 1e3
    step = dens + forc
    pairs = int(drv.nbr_count.sum())
    d_ms, f_ms, s_ms = (float(np.median(a)) for a in (dens, forc, step))

    def rate(count, ms):
        return count / (ms * 1e-3) if ms > 0 else None

    return dict(
        driver=DRIVER,
        n=scene.n,
        steps=steps,
        warmup=warmup,
        settle_steps=settle_steps,
        threads=drv.threads(),
        pairs=pairs,
        neighbours_mean=pairs / scene.n,
        density_ms=d_ms,
        forces_ms=f_ms,
        step_ms=s_ms,
        pairs_per_s=rate(2 * pairs, s_ms),
        density_pairs_per_s=rate(pairs, d_ms),
        forces_pairs_per_s=rate(pairs, f_ms),
    )
