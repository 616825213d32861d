"""Peers on the same scene and machine (``make bench-peers``).

Each peer (``sph_core.peers``) and our best CPU driver (numba-parallel with the linear
cell key, without the Verlet skin, which does not pay on this scene:
``benchmarks.common.PEER_SKIN_H``) on the thesis cube at h = 2 spacings, the peers' support radius, so N and
the neighbour count match (``benchmarks.common.PEER_SCENE``: dt 2.5 ms, half the
thesis's, at which the thesis model is stable there): ``SPHBENCH_STEPS`` fixed steps per (code, N),
``SPHBENCH_PEERS_N`` (default ``SPHBENCH_N``) particle counts.  A peer is timed by its
own per-step timer (the mean over every step: it gives no per-step samples and has no
JIT to warm up); ours by the protocol (steps after the warm-up).  A peer that is not
installed is skipped with its reason.

``PeersSphericTest2``: a short timed SPHERIC Test 2 (the first 50 ms of the collapse at
dx 0.04 m) of our best CPU driver, SPlisHSPlasH on our scene and PySPH on its own case,
each at its own time step and on the same thread count
(:func:`benchmarks.common.peer_spheric_run`): ms per step, wall seconds per simulated
second, fluid particles advanced per wall second.
"""

import os

from benchmarks.common import PEER_T2_DX, Settings, peer_codes, peer_run, peer_spheric_run

SETTINGS = Settings.from_env()
_N = os.environ.get("SPHBENCH_PEERS_N")
PEERS_N = [int(v) for v in _N.split(",") if v.strip()] if _N else list(SETTINGS.n)


class Peers:
    params = (list(peer_codes()), PEERS_N)
    param_names = ["code", "n"]
    timeout = 3600

    def setup(self, code, n):
        self.run = peer_run(code, n, SETTINGS)
        if "unavailable" in self.run:
            raise NotImplementedError(self.run["unavailable"])

    def track_ms_per_step(self, code, n):
        return self.run["ms_per_step"]  # None (failed) for a diverged run

    track_ms_per_step.unit = "ms"

    def track_neighbours_mean(self, code, n):
        return self.run["neighbours_mean"]

    track_neighbours_mean.unit = "neighbours"

    def track_threads(self, code, n):
        return self.run["threads"]

    track_threads.unit = "threads"

    def track_steps(self, code, n):
        return self.run["steps"]

    track_steps.unit = "steps"


class PeersSphericTest2:
    params = (list(peer_codes("spheric-test2")), list(PEER_T2_DX))
    param_names = ["code", "dx"]
    timeout = 3600

    def setup(self, code, dx):
        self.run = peer_spheric_run(code, dx, SETTINGS)
        if "unavailable" in self.run:
            raise NotImplementedError(self.run["unavailable"])

    def track_ms_per_step(self, code, dx):
        return self.run["ms_per_step"]  # None (failed) for a diverged run

    track_ms_per_step.unit = "ms"

    def track_wall_s_per_sim_s(self, code, dx):
        return self.run.get("wall_s_per_sim_s")

    track_wall_s_per_sim_s.unit = "wall s per simulated s (1 = real time)"

    def track_fluid_particle_steps_per_s(self, code, dx):
        return self.run.get("fluid_particle_steps_per_s")

    track_fluid_particle_steps_per_s.unit = "fluid particles advanced per wall s"

    def track_threads(self, code, dx):
        return self.run["threads"]

    track_threads.unit = "threads"
