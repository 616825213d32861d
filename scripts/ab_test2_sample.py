"""Alternating in-process A/B of what a Test 2 run does besides its steps, on one state.

    python scripts/ab_test2_sample.py OLD_CHECKOUT [STEPS] [DX]

Runs numba-parallel on SPHERIC Test 2 (the scene's default model) for STEPS steps (default
300) at spacing DX (default 0.02), then, on that state, calls in turn (medians printed):

- the continuity pass over every pair (no slot taken as a fixed wall, as before) and as the
  driver runs it now (a wall particle's wall neighbours skipped);
- a probe sample as before (a grid and density pass, the reorder, and the sums of
  OLD_CHECKOUT's ``sph_core/sim/spheric.py``) and as now (``states()`` and this checkout's
  ``Probes.sample``), and whether the two samples' rows agree.

Nothing is written.  Run it alone on the machine: it times.
"""

import importlib.util
import os
import sys
import time

import numpy as np

from sph_core.sim import spheric
from sph_core.sim.drivers import make_driver
from sph_core.sim.drivers.base import State, in_particle_order
from sph_core.sim.scenes import make_scene


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv else 2
    path = os.path.join(argv[0], "sph_core", "sim", "spheric.py")
    if not os.path.isfile(path):
        print(f"ab_test2_sample: no {path}", file=sys.stderr)
        return 2
    steps = int(argv[1]) if len(argv) > 1 else 300
    dx = float(argv[2]) if len(argv) > 2 else 0.02
    spec = importlib.util.spec_from_file_location("spheric_old", path)
    old = importlib.util.module_from_spec(spec)
    sys.modules["spheric_old"] = old
    spec.loader.exec_module(old)

    scene = make_scene("spheric-test2", dx=dx)
    d = make_driver("numba-parallel", scene)
    d.warm_up()
    d.step(steps)
    near, count = d._pairs()

    def continuity(nf: int) -> float:
        t0 = time.perf_counter()
        d.kern.parallel_continuity(d.x, d.v, d.drho, d.P, near, count, d.ids, nf)
        return time.perf_counter() - t0

    before, now = [], []
    for _ in range(40):
        before.append(continuity(d.n_total))
        now.append(continuity(d.n_fluid))
    print(
        f"t = {d.time:.3f} s: continuity pass ms, before {1e3 * np.median(before):.2f}, now {1e3 * np.median(now):.2f}"
    )

    probes_old, probes_new = old.Probes(scene), spheric.Probes(scene)

    def sample_old() -> float:
        t0 = time.perf_counter()
        d._grid()
        d._density()
        s = State(*in_particle_order(d.ids, d.x, d.v, d.rho, d.p))
        n = d.n_fluid
        fluid = State(s.x[:n], s.v[:n], s.rho[:n], s.p[:n])
        probes_old.sample(d.time, fluid, State(s.x[n:], s.v[n:], s.rho[n:], s.p[n:]))
        return time.perf_counter() - t0

    def sample_new() -> float:
        t0 = time.perf_counter()
        probes_new.sample(d.time, *d.states())
        return time.perf_counter() - t0

    before, now = [], []
    for _ in range(15):
        before.append(sample_old())
        now.append(sample_new())
    print(f"a sample (state read + sums) ms, before {1e3 * np.median(before):.2f}, now {1e3 * np.median(now):.2f}")
    a, b = np.array(probes_old.rows), np.array(probes_new.rows)
    both = np.isfinite(a) & np.isfinite(b)
    rel = float(np.max(np.abs(a - b)[both] / np.maximum(np.abs(a[both]), 1e-30))) if both.any() else 0.0
    print(
        f"rows: the same readings missing {np.array_equal(np.isnan(a), np.isnan(b))}, "
        f"largest relative difference {rel:.1e}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
