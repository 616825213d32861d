"""The measurement protocol (thesis 3.1 / 4.3, done properly).

Per (driver, scene): build and compile outside the clock; run ``steps`` steps,
timing each with a monotonic clock between two device syncs; drop the first
``warmup`` samples (the thesis reports steps 51-500); report mean, min, max,
median and std with the raw per-step samples.  Every ``check_every`` steps the
state is checked for divergence (outside the clock); a diverged run stops and
is recorded as diverged, never as a timing.  The machine's load before, during
and after the run goes into the result (``load``, :mod:`sph_core.machine.loadcheck`,
which also holds the rule that calls a run loaded).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from sph_core.machine import hardware, loadcheck
from sph_core.sim.diagnostics import divergence, metrics
from sph_core.sim.drivers import DRIVERS, make_driver
from sph_core.sim.scene import Scene
from sph_core.sim.scenes import thesis_cube

DEFAULT_STEPS = 500
DEFAULT_WARMUP = 50
PROTOCOL_N = (1000, 5000, 10000, 25000, 50000, 75000)
# The best configuration of each driver where it differs from the thesis's: the linear
# (locality-preserving) cell key, and for numba-parallel its Verlet list with a skin of
# ``skin_h`` h (Scene.skin = skin_h * h); the protocol runs it beside the thesis-faithful one
BEST_CONFIG = {"numba-parallel": {"hash": "linear", "skin_h": 0.4}, "taichi": {"hash": "linear"}}
# the driver of the thread-scaling benchmark (asv's Threads), in its best configuration
THREADS_DRIVER = "numba-parallel"


def best_scene(driver: str, n: int, skin_h: float | None = None, **overrides) -> Scene:
    """The thesis cube of ``n`` particles in ``driver``'s :data:`BEST_CONFIG` (its hash, and
    its skin in units of the scene's h, or ``skin_h`` where given), ``overrides`` on top."""
    config = dict(BEST_CONFIG[driver])
    best_skin = config.pop("skin_h", 0.0)
    skin_h = best_skin if skin_h is None else skin_h
    scene = thesis_cube(n, **config, **overrides)
    return scene.replace(skin=skin_h * scene.h) if skin_h else scene


@dataclass
class BenchResult:
    driver: str
    n: int
    steps: int
    warmup: int
    samples_s: list = field(repr=False)  # kept per-step wall times (s), steps warmup+1..steps
    neighbours_mean: float
    diverged: bool
    divergence: str | None
    diverged_at_step: int | None
    scene: dict = field(repr=False)
    driver_info: dict = field(repr=False)
    stages_ms: dict = field(default_factory=dict)
    final: dict = field(default_factory=dict)  # diagnostics.metrics of the last state
    load: dict | None = field(default=None, repr=False)  # loadcheck.Monitor.record()
    sim_time_s: float | None = None  # simulated seconds the kept steps covered (their dt summed)

    def stats_ms(self) -> dict:
        if not self.samples_s:
            return dict(mean_ms=None, min_ms=None, max_ms=None, median_ms=None, std_ms=None)
        a = np.asarray(self.samples_s) * 1e3
        return dict(
            mean_ms=float(a.mean()),
            min_ms=float(a.min()),
            max_ms=float(a.max()),
            median_ms=float(np.median(a)),
            std_ms=float(a.std()),
        )

    def to_dict(self, with_hardware: bool = True) -> dict:
        d = dict(
            driver=self.driver,
            kind=driver_kind(self.driver),
            n=self.n,
            steps=self.steps,
            warmup=self.warmup,
            **(
                self.stats_ms()
                if not self.diverged
                else dict(mean_ms=None, min_ms=None, max_ms=None, median_ms=None, std_ms=None)
            ),
            neighbours_mean=self.neighbours_mean,
            diverged=self.diverged,
            divergence=self.divergence,
            diverged_at_step=self.diverged_at_step,
            stages_ms=self.stages_ms,
            final=self.final,
            samples_ms=[s * 1e3 for s in self.samples_s],
            scene=self.scene,
            driver_info=self.driver_info,
            load=self.load,
            sim_time_s=self.sim_time_s,
            sim_dt_mean_s=self.sim_time_s / len(self.samples_s) if self.samples_s and self.sim_time_s else None,
        )
        if with_hardware:
            d["hardware"] = hardware.record()
        return d


def driver_kind(name: str) -> str:
    """Which thesis table a driver's runs belong to: "cpu" (Numba) or "gpu" (Taichi, on
    whichever arch it ran); "?" for a name the registry does not know (a record of
    another version)."""
    return DRIVERS[name].kind if name in DRIVERS else "?"


def validate_counts(steps: int, warmup: int, every: int | None = None) -> None:
    """``ValueError`` naming the offending count: ``steps`` an integer >= 1, ``warmup`` an
    integer in [0, steps), and, where given, ``every`` (kept steps per block) an integer
    >= 1 with at least one block of kept steps (``steps - warmup >= every``)."""
    counts = [("steps", steps), ("warmup", warmup)] + ([("every", every)] if every is not None else [])
    for name, value in counts:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    if steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps}")
    if warmup < 0 or warmup >= steps:
        raise ValueError(f"warmup must be in [0, steps), got {warmup} with steps={steps}")
    if every is None:
        return
    if every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every}")
    if steps - warmup < every:
        raise ValueError(
            f"steps - warmup must be >= every for one block of kept steps, got steps={steps}, warmup={warmup}, "
            f"every={every}"
        )


class TimedSteps:
    """``steps`` steps of ``driver`` on ``scene``, each timed alone between two syncs (a
    GPU's queued work lands in its own step), the state checked for divergence every
    ``check_every`` steps and after the last: the timed loop of :func:`run_protocol` and
    :func:`sph_core.bench.floor.measure_floor`.

    Iterating steps the driver and yields each step's number once it is timed and
    checked; a diverged step ends the iteration (``reason``: the divergence, ``at``: its
    step).  ``samples``: the seconds of every step taken, the diverged one included;
    ``progress``: optional ``progress(done_steps)`` after each step."""

    def __init__(self, driver, scene: Scene, steps: int, check_every: int = 50, progress=None):
        if check_every < 1:
            raise ValueError(f"check_every must be >= 1, got {check_every}")
        self.driver, self.scene, self.steps = driver, scene, steps
        self.check_every, self.progress = check_every, progress
        self.samples: list[float] = []
        self.reason: str | None = None
        self.at: int | None = None

    def __iter__(self):
        clock, drv = time.perf_counter, self.driver
        for s in range(1, self.steps + 1):
            drv.sync()
            t0 = clock()
            drv.step(1)
            drv.sync()
            self.samples.append(clock() - t0)
            if self.progress is not None:
                self.progress(s)
            if s % self.check_every == 0 or s == self.steps:
                self.reason = divergence(drv.state(), self.scene)
                if self.reason is not None:
                    self.at = s
                    return
            yield s


def run_protocol(
    driver_name: str,
    scene: Scene,
    steps: int = DEFAULT_STEPS,
    warmup: int = DEFAULT_WARMUP,
    check_every: int = 50,
    stage_repeats: int = 5,
    progress=None,
    driver=None,
    options: dict | None = None,
    monitor: loadcheck.Monitor | None = None,
) -> BenchResult:
    """Run the protocol for one driver on one scene.

    ``progress``: optional callable ``progress(done_steps)`` for a progress bar.
    ``options``: driver options (e.g. ``{"arch": "cpu"}`` for Taichi drivers).
    ``stage_repeats``: after the timed run, this many extra steps are timed
    stage by stage (sync after each stage) for the breakdown; they are not in
    the samples.
    ``monitor``: a :class:`loadcheck.Monitor` whose window before the run was already
    taken (``sphbench bench`` warns from it); by default a new one.  The result's
    ``load``: the load before the run, during the timed steps and after it.
    """
    validate_counts(steps, warmup)
    monitor = monitor if monitor is not None else loadcheck.Monitor()
    if monitor.load["before"] is None:
        monitor.before()
    drv = driver if driver is not None else make_driver(driver_name, scene, **(options or {}))
    timed = TimedSteps(drv, scene, steps, check_every, progress)
    drv.warm_up()  # JIT / kernel compilation outside the clock
    monitor.start()
    t_kept = drv.time  # the simulated time when the kept steps start (after the warmup)
    for s in timed:
        if s == warmup:
            t_kept = drv.time
    monitor.stop()
    samples, reason, at = timed.samples, timed.reason, timed.at
    sim_time = drv.time - t_kept
    stages: dict = {}
    if reason is None and stage_repeats > 0:
        runs = [drv.timed_stages() for _ in range(stage_repeats)]
        stages = {k: float(np.median([r[k] for r in runs]) * 1e3) for k in runs[0]}
        reason = divergence(drv.state(), scene)
        if reason is not None:
            at = steps + stage_repeats
    nb = drv.neighbours_mean()
    final = metrics(drv.state(), scene)
    monitor.after()
    return BenchResult(
        driver=driver_name,
        n=scene.n,
        steps=steps,
        warmup=warmup,
        samples_s=samples[warmup:],
        neighbours_mean=nb,
        diverged=reason is not None,
        divergence=reason,
        diverged_at_step=at,
        scene=scene.to_dict(),
        driver_info=drv.info(),
        stages_ms=stages,
        final=final,
        load=monitor.record(),
        sim_time_s=sim_time,
    )
