"""The thesis protocol per (driver, N), as asv benchmarks.

One protocol run per (driver, N) per asv run (``benchmarks.common.protocol_run``,
the same ``run_protocol`` as ``sphbench bench``); every benchmark below reads a
number from that run:

* ``track_step_time``: the per-step wall times (s) as a timing result
  (``{"samples", "number"}``), so asv stores median, CI and quartiles and, with
  ``--record-samples``, every sample; ``asv compare`` works on it;
* ``track_stage_*_ms``: one step timed stage by stage (median of 5);
* accuracy: density deviation, NaN count, divergence, so that a commit that
  gets faster by getting wrong shows in the same history;
* ``track_protocol_steps`` / ``_warmup``: the settings, so a shortened run
  (``make bench-quick``) is never mistaken for the full protocol;
* ``track_load_others_percent`` / ``_steal_percent``: the share of the machine's CPU
  time that other processes and the hypervisor took during the timed steps (the
  record's ``load``, ``sph_core.machine.loadcheck``, which holds the rule the report applies).

A driver that cannot run here is skipped (``NotImplementedError`` in setup) with
its reason; a Taichi driver on Taichi's CPU backend runs and its record says
``taichi/x64``.

``BestConfig``: the same benchmarks for the drivers whose best configuration differs
from the thesis's (``sph_core.bench.protocol.BEST_CONFIG``: the linear cell key, and
numba-parallel's Verlet list), labelled as such in the report.

``Threads``: the same benchmarks for numba-parallel in its best configuration at the
protocol's largest N (75,000; ``SPHBENCH_THREADS_N``) on 1, 2, 4, ... threads and the
machine's logical core count (``SPHBENCH_THREADS``; ``benchmarks.common.threads_run``);
a count above the machine's cores (or Numba's ``NUMBA_NUM_THREADS``) is skipped with the
reason.  ``track_threads``: the thread count the driver recorded it ran on.

``Floor``: numba-parallel's step and its floor at the protocol's largest N (``SPHBENCH_N``)
on two scenes (``sph_core.bench.floor.SCENES``: the protocol's best configuration, and the
Peers benchmark's h = 2 spacings, where the suite's 2x target applies), timed alternately on
the same states in one process (``sph_core.bench.floor.measure_floor``: the protocol's steps
and warm-up, and after every 10 kept steps one density and one force pass over a list of
that state's pairs, with the driver's own compiled formulas and no search), once per asv
run and scene (``benchmarks.common.floor_run``, kept as ``*.floor`` with the load around
it); ``track_floor_ms`` and ``track_step_ms`` (means), ``track_pair_interactions_per_s``,
and ``track_step_over_floor``: the one as a multiple of the other.
"""

from benchmarks.common import (
    BEST_CONFIG,
    SPHERIC_DX,
    Settings,
    floor_run,
    protocol_run,
    spheric_run,
    thread_counts,
    threads_n,
    threads_run,
)
from sph_core.bench.floor import DRIVER as FLOOR_DRIVER
from sph_core.bench.floor import SCENES as FLOOR_SCENES

SETTINGS = Settings.from_env()


class Protocol:
    params = (list(SETTINGS.drivers), list(SETTINGS.n))
    param_names = ["driver", "n"]
    timeout = 3600  # the first benchmark of a (driver, N) runs the whole protocol

    best = False

    def setup(self, driver, n):
        self.run = protocol_run(driver, n, SETTINGS, best=self.best)
        if "unavailable" in self.run:
            raise NotImplementedError(self.run["unavailable"])

    def _value(self, value):
        # a diverged run has no timings: stored as failed (None), never as a number
        return None if self.run["diverged"] else value

    def track_step_time(self, driver, n):
        return self._value({"samples": [s / 1e3 for s in self.run["samples_ms"]], "number": 1})

    track_step_time.unit = "seconds"

    def track_stage_grid_ms(self, driver, n):
        return self._value(self.run["stages_ms"].get("grid"))

    track_stage_grid_ms.unit = "ms"

    def track_stage_density_ms(self, driver, n):
        return self._value(self.run["stages_ms"].get("density"))

    track_stage_density_ms.unit = "ms"

    def track_stage_forces_ms(self, driver, n):
        return self._value(self.run["stages_ms"].get("forces"))

    track_stage_forces_ms.unit = "ms"

    def track_stage_integrate_ms(self, driver, n):
        return self._value(self.run["stages_ms"].get("integrate"))

    track_stage_integrate_ms.unit = "ms"

    def track_neighbours_mean(self, driver, n):
        return self.run["neighbours_mean"]

    track_neighbours_mean.unit = "neighbours"

    def track_rho_max_deviation(self, driver, n):
        return self.run["final"]["rho_max_deviation"]

    track_rho_max_deviation.unit = "max |rho/rho0 - 1|"

    def track_rho_mean_ratio(self, driver, n):
        return self.run["final"]["rho_mean_ratio"]

    track_rho_mean_ratio.unit = "mean rho/rho0"

    def track_nan_count(self, driver, n):
        return self.run["final"]["nan_count"]

    track_nan_count.unit = "values"

    def track_diverged(self, driver, n):
        return int(self.run["diverged"])

    track_diverged.unit = "1 = diverged"

    def track_protocol_steps(self, driver, n):
        return self.run["settings"]["steps"]

    track_protocol_steps.unit = "steps"

    def track_protocol_warmup(self, driver, n):
        return self.run["settings"]["warmup"]

    track_protocol_warmup.unit = "steps"

    def _during(self, key):
        # None (stored as failed) where the record has no load (older code) or no value
        value = ((self.run.get("load") or {}).get("during") or {}).get(key)
        return None if value is None else 100.0 * value

    def track_load_others_percent(self, driver, n):
        return self._during("others")

    track_load_others_percent.unit = "% of the machine's CPU time, other processes, timed steps"

    def track_load_steal_percent(self, driver, n):
        return self._during("steal")

    track_load_steal_percent.unit = "% of the CPU time stolen, timed steps"


class BestConfig(Protocol):
    params = ([d for d in SETTINGS.drivers if d in BEST_CONFIG], list(SETTINGS.n))
    best = True


class Threads(Protocol):
    params = (thread_counts(), [threads_n(SETTINGS)])
    param_names = ["threads", "n"]

    def setup(self, threads, n):
        self.run = threads_run(threads, n, SETTINGS)
        if "unavailable" in self.run:
            raise NotImplementedError(self.run["unavailable"])

    def track_threads(self, threads, n):
        return self.run["driver_info"].get("threads")

    track_threads.unit = "threads"


class Floor:
    params = ([max(SETTINGS.n)], list(FLOOR_SCENES))
    param_names = ["n", "scene"]
    timeout = 3600

    def setup(self, n, scene):
        from sph_core.sim.drivers import availability

        ok, why = availability(FLOOR_DRIVER)
        if not ok:
            raise NotImplementedError(why)
        self.run = floor_run(scene, n, SETTINGS)  # step and floor alternately, once per asv run

    def _value(self, key):
        return None if self.run["diverged"] else self.run.get(key)

    def track_floor_ms(self, n, scene):
        return self._value("floor_ms")

    track_floor_ms.unit = "ms per step (density + force pass over a fixed list)"

    def track_step_ms(self, n, scene):
        return self._value("step_ms")

    track_step_ms.unit = "ms per step (mean, timed alternately with the floor)"

    def track_pair_interactions_per_s(self, n, scene):
        return self._value("pairs_per_s")

    track_pair_interactions_per_s.unit = "pair interactions per second"

    def track_step_over_floor(self, n, scene):
        return self._value("ratio")  # the mean step: a Verlet list's rebuilds included

    track_step_over_floor.unit = "ms per step / floor"


class SphericTest2:
    """SPHERIC Test 2 (the MARIN dam break with a box obstacle, walls and box of DBC
    particles) in the protocol, per driver and spacing (``benchmarks.common.spheric_run``):
    ms per step over every particle, fluid and wall, wall seconds per simulated second and
    the fluid particles advanced per wall second."""

    params = (list(SETTINGS.drivers), list(SPHERIC_DX))
    param_names = ["driver", "dx"]
    timeout = 3600

    def setup(self, driver, dx):
        self.run = spheric_run(driver, dx, SETTINGS)
        if "unavailable" in self.run:
            raise NotImplementedError(self.run["unavailable"])
        if self.run["diverged"]:
            raise RuntimeError(f"diverged: {self.run['divergence']}")

    def track_step_time(self, driver, dx):
        return {"samples": [s / 1e3 for s in self.run["samples_ms"]], "number": 1}

    track_step_time.unit = "seconds"

    def track_wall_s_per_sim_s(self, driver, dx):
        return self.run.get("wall_s_per_sim_s")

    track_wall_s_per_sim_s.unit = "wall s per simulated s (1 = real time)"

    def track_fluid_particle_steps_per_s(self, driver, dx):
        return self.run.get("fluid_particle_steps_per_s")

    track_fluid_particle_steps_per_s.unit = "fluid particles advanced per wall s"

    def track_fluid_particles(self, driver, dx):
        return self.run["driver_info"]["n_fluid"]

    track_fluid_particles.unit = "particles"

    def track_wall_particles(self, driver, dx):
        return self.run["driver_info"]["n_wall"]

    track_wall_particles.unit = "particles"
