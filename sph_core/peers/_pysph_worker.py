"""Run PySPH's own SPHERIC Test 2 (``pysph.examples.dam_break_3d``) with our gauges and
probes sampled on its live particle arrays; started by :func:`sph_core.peers.pysph_peer.run`
in its own process (OMP_NUM_THREADS set, a working folder of its own).

``python -m sph_core.peers._pysph_worker OUT_DIR DX T_END EVERY_S [PYSPH OPTION ...]``:
the case as its authors wrote it but for ``--dx`` and ``--tf``; every ``EVERY_S`` of
simulated time (at the first step at or after it) the fluid array, mapped into our
frame (:func:`sph_core.peers.pysph_peer.to_our_frame`, its bed our floor), goes through
:class:`sph_core.sim.spheric.Probes` of our scene at the same dx (its wall and box particles
as the walls the face probes read beside the fluid), and through our
divergence check (a diverged run stops there).  Writes ``OUT_DIR/probes.npz`` (the rows,
the final fluid state in our frame) and ``OUT_DIR/run.json`` (steps, simulated time, the
wall time of the steps with our sampling taken off, the sampling's own time, the
particle counts, the geometry as built, the divergence reason or null).
"""

from __future__ import annotations

import json
import os
import sys
import time


def main(argv: list[str]) -> int:
    out_dir, dx, t_end, every_s, *options = argv
    dx, t_end, every_s = float(dx), float(t_end), float(every_s)
    import numpy as np
    from pysph.examples.dam_break_3d import DamBreak3D

    from sph_core.peers import pysph_peer as adapter
    from sph_core.sim import diagnostics, spheric
    from sph_core.sim.drivers.base import State
    from sph_core.sim.scenes import make_scene

    ours = make_scene("spheric-test2", dx=dx)
    # their tank, not ours: no lid (a splash above 1 m has not left it), and their fluid's
    # outer layers start on their walls' planes (a lattice from the walls' layer), so a
    # particle a rounding error beyond a plane has not left it either: the check's box is
    # ours grown by their support radius, and 10 m high
    grow = 2.6 * dx
    roomy = ours.replace(
        box_min=tuple(c - grow for c in ours.box_min),
        box_max=(ours.box_max[0] + grow, 10.0 * ours.box_max[1], ours.box_max[2] + grow),
    )

    class Probed(DamBreak3D):
        """Their case, our instruments after every step."""

        def initialize(self):
            super().initialize()
            self.probes = None
            self.bed = 0.0
            self.wall_x = None
            self.sampling_s = 0.0
            self.steps = 0
            self.reason = None
            self.t_first = None
            self.t_last_step = None

        def _array(self, name):
            return next(pa for pa in self.particles if pa.name == name)

        def _state(self):
            fluid = self._array("fluid")
            x = adapter.to_our_frame(np.column_stack([fluid.x, fluid.y, fluid.z]), bed=self.bed)
            v = adapter.to_our_frame(np.column_stack([fluid.u, fluid.v, fluid.w]), vector=True)
            return State(x, v, np.asarray(fluid.rho, dtype=np.float64), np.asarray(fluid.p, dtype=np.float64))

        def _walls(self):
            # its wall and box particles (they never move) with their pressures now: the
            # face probes read them beside its fluid, as they read our wall particles
            arrays = [self._array(name) for name in ("boundary", "obstacle")]
            if self.wall_x is None:
                xyz = np.concatenate([np.column_stack([a.x, a.y, a.z]) for a in arrays])
                self.wall_x = adapter.to_our_frame(xyz, bed=self.bed)
            rho = np.concatenate([np.asarray(a.rho, dtype=np.float64) for a in arrays])
            p = np.concatenate([np.asarray(a.p, dtype=np.float64) for a in arrays])
            return State(self.wall_x, np.zeros_like(self.wall_x), rho, p)

        def pre_step(self, solver):
            if self.t_first is None:
                self.t_first = time.perf_counter()
            if self.probes is None:  # the state at rest, before the first step
                # our datum: its bed, half-way between its floor's wall layer and its fluid
                self.bed = adapter.bed_height(self._array("fluid").z, self._array("boundary").z)
                ob = self._array("obstacle")
                box = adapter.box_as_seen(adapter.to_our_frame(np.column_stack([ob.x, ob.y, ob.z]), bed=self.bed), dx)
                self.probes = spheric.Probes(ours, every_s=every_s, positions=adapter.probe_positions(box))
                start = self._state()
                self.geometry = adapter.geometry(self.geom, dx, start.x, box=box, bed=self.bed)
                self.probes.sample(0.0, start, self._walls())
                self.t_first = time.perf_counter()

        def post_step(self, solver):
            # called before the solver adds dt: the state is that of solver.t + solver.dt
            t0 = time.perf_counter()
            self.steps += 1
            t = solver.t + solver.dt
            if self.probes.due(t) and self.reason is None:
                state = self._state()
                self.reason = diagnostics.divergence(state, roomy)
                if self.reason is None:
                    self.probes.sample(t, state, self._walls())
                else:
                    solver.tf = t  # the loop ends after this step
            self.t_last_step = time.perf_counter()
            self.sampling_s += self.t_last_step - t0

    app = Probed(fname="pysph_test2", output_dir=os.path.join(out_dir, "pysph"))
    t0 = time.perf_counter()
    app.run(["--dx", repr(dx), "--tf", repr(t_end), "--disable-output", *options])
    wall = time.perf_counter() - t0
    steps_s = (app.t_last_step - app.t_first - app.sampling_s) if app.steps else 0.0
    state = app._state()
    rows = np.asarray(app.probes.rows, dtype=np.float64) if app.probes is not None else np.zeros((0, 0))
    np.savez(
        os.path.join(out_dir, "probes.npz"),
        rows=rows,
        columns=np.array(app.probes.columns() if app.probes is not None else []),
        x=state.x,
        v=state.v,
        rho=state.rho,
        p=state.p,
    )
    counts = {pa.name: int(pa.get_number_of_particles()) for pa in app.particles}
    with open(os.path.join(out_dir, "run.json"), "w") as f:
        json.dump(
            {
                "steps": app.steps,
                "t_sim": float(app.solver.t),
                "wall_s": wall,
                "steps_s": steps_s,
                "sampling_s": app.sampling_s,
                "counts": counts,
                "geometry": app.geometry,
                "reason": app.reason,
                "snapshots": {str(k): v for k, v in app.probes.snapshots.items()} if app.probes else {},
            },
            f,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
