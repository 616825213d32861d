"""What the asv suite needs from sph_core: protocol settings, one protocol run per
(driver, N), its full record next to the asv results, and the machine extras.

The benchmarks in ``benchmarks/`` are thin wrappers over this module and
:func:`sph_core.bench.protocol.run_protocol` (the same protocol as ``sphbench bench``).

Settings come from environment variables so that ``make bench-quick`` can shorten
the protocol; every setting is returned by a ``track_protocol_*`` benchmark and
written into the record, so a shortened run can never pass for the full one:

==========================  =====================================  =========
variable                    meaning                                default
==========================  =====================================  =========
``SPHBENCH_STEPS``          steps per protocol run                 500
``SPHBENCH_WARMUP``         first steps dropped                    50
``SPHBENCH_N``              particle counts, comma-separated       1000,...,75000
``SPHBENCH_DRIVERS``        drivers, comma-separated               all
``SPHBENCH_HASH``           cell key (prime or linear)             prime
``SPHBENCH_PEERS_N``        particle counts of the peers benchmark ``SPHBENCH_N``
``SPHBENCH_PEERS_THREADS``  a peer's OpenMP threads                every core
``SPHBENCH_THREADS``        thread counts of the Threads benchmark 1,2,4,...,128 + cores
``SPHBENCH_THREADS_N``      its particle count                     largest ``SPHBENCH_N``
``SPHBENCH_TAICHI_ARCH``    Taichi arch                            auto
``SPHBENCH_MACHINE``        asv machine name (for the record path) hostname
``SPHBENCH_COMMIT``         commit, for asv ``existing`` envs      (ASV_COMMIT)
``SPHBENCH_RESULTS_DIR``    asv results folder                     (from asv.conf.json)
==========================  =====================================  =========
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import re
import subprocess
from dataclasses import asdict, dataclass, replace

import numpy as np

from sph_core import safeio
from sph_core.bench.protocol import (
    BEST_CONFIG,
    DEFAULT_STEPS,
    DEFAULT_WARMUP,
    PROTOCOL_N,
    THREADS_DRIVER,
    best_scene,
    run_protocol,
    validate_counts,
)
from sph_core.machine import hardware
from sph_core.sim.drivers import DRIVERS, DriverUnavailable, availability
from sph_core.sim.scenes import thesis_cube

ARCHS = ("auto", "cuda", "vulkan", "metal", "cpu")

RECORD_DIR = "sphbench-records"
RECORD_SUFFIX = ".record"  # JSON, but not *.json: asv would try to load it as a result


@dataclass(frozen=True)
class Settings:
    steps: int = DEFAULT_STEPS
    warmup: int = DEFAULT_WARMUP
    n: tuple = PROTOCOL_N
    drivers: tuple = tuple(DRIVERS)
    hash: str = "prime"
    taichi_arch: str = "auto"

    @property
    def full_protocol(self) -> bool:
        return self.steps == DEFAULT_STEPS and self.warmup == DEFAULT_WARMUP

    def check(self) -> Settings:
        """``ValueError`` (one line, naming the variable) unless a run with these settings
        can work here: counts in range, a known hash and arch, and the largest N within
        the drivers' index widths and the available memory."""
        from sph_core.sim.grid import HASHES

        try:
            validate_counts(self.steps, self.warmup)
        except ValueError as exc:
            raise ValueError(f"SPHBENCH_STEPS/SPHBENCH_WARMUP: {exc}") from None
        if not self.n or any(not 1 <= n <= safeio.INT32_MAX for n in self.n):
            raise ValueError(f"SPHBENCH_N: particle counts must be in [1, {safeio.INT32_MAX}], got {list(self.n)}")
        if self.hash not in HASHES:
            raise ValueError(f"SPHBENCH_HASH must be one of {list(HASHES)}, got {self.hash!r}")
        if self.taichi_arch not in ARCHS:
            raise ValueError(f"SPHBENCH_TAICHI_ARCH must be one of {list(ARCHS)}, got {self.taichi_arch!r}")
        taichi = any(DRIVERS[d].module.endswith("taichi_gpu") for d in self.drivers)
        try:
            safeio.check_run(
                thesis_cube(max(self.n), hash=self.hash),
                taichi=taichi,
                samples=self.steps,
                what=f"SPHBENCH_N {max(self.n)}",
            )
        except safeio.CheckFailed as exc:
            raise ValueError(str(exc)) from None
        return self

    @classmethod
    def from_env(cls, env=None) -> Settings:
        env = os.environ if env is None else env
        d = cls()

        def ints(name, default):
            raw = env.get(name)
            if not raw:
                return default
            try:
                return tuple(int(v) for v in raw.split(",") if v.strip())
            except ValueError:
                raise ValueError(f"{name} must be comma-separated integers, got {raw!r}") from None

        drivers = tuple(v.strip() for v in env.get("SPHBENCH_DRIVERS", "").split(",") if v.strip())
        unknown = [v for v in drivers if v not in DRIVERS]
        if unknown:
            raise ValueError(f"SPHBENCH_DRIVERS: unknown driver(s) {unknown}")
        return cls(
            steps=ints("SPHBENCH_STEPS", (d.steps,))[0],
            warmup=ints("SPHBENCH_WARMUP", (d.warmup,))[0],
            n=ints("SPHBENCH_N", d.n),
            drivers=drivers or d.drivers,
            hash=env.get("SPHBENCH_HASH", d.hash),
            taichi_arch=env.get("SPHBENCH_TAICHI_ARCH", d.taichi_arch),
        )


def driver_options(name: str, settings: Settings) -> dict:
    return {"arch": settings.taichi_arch} if name.startswith("taichi") else {}


def results_dir(conf_dir: str) -> str:
    """``results_dir`` of the asv.conf.json in ``conf_dir`` (asv allows // comments)."""
    path = os.path.join(conf_dir, "asv.conf.json")
    try:
        with open(path) as f:
            text = "\n".join(line for line in f if not line.lstrip().startswith("//"))
        value = json.loads(text).get("results_dir", "results")
    except (OSError, ValueError):
        value = "results"
    return os.path.join(conf_dir, value)


def record_path(driver: str, n: int, env=None, suffix: str = RECORD_SUFFIX) -> str | None:
    """Where the full record of one protocol run goes: ``<results>/<machine>/sphbench-records/``
    (``suffix``: the file's, ``.record`` unless it is not a record)."""
    env = os.environ if env is None else env
    # asv sets ASV_COMMIT for the environments it builds, not for `existing` ones,
    # where SPHBENCH_COMMIT (the --set-commit-hash value) stands in
    # (and does not pass ASV_CONF_DIR there either: SPHBENCH_RESULTS_DIR does)
    commit = env.get("ASV_COMMIT") or env.get("SPHBENCH_COMMIT")
    results = env.get("SPHBENCH_RESULTS_DIR") or (results_dir(env["ASV_CONF_DIR"]) if env.get("ASV_CONF_DIR") else None)
    if not results or not commit:
        return None
    machine = machine_name(env.get("SPHBENCH_MACHINE") or platform.node(), "SPHBENCH_MACHINE")
    name = f"{commit[:8]}-{env.get('ASV_ENV_NAME', 'env')}-{driver}-{n}{suffix}"
    return os.path.join(results, machine, RECORD_DIR, name)


def run_id() -> str:
    """Identifies one ``asv run``: asv starts every benchmark process from the same
    parent, so (parent pid, parent start time) is shared by the benchmarks of one
    run and differs between runs."""
    import psutil

    ppid = os.getppid()
    try:
        started = psutil.Process(ppid).create_time()
    except psutil.Error:
        started = 0.0
    return f"{ppid}-{started:.3f}"


def _cached(path: str | None, rid: str, settings: Settings) -> dict | None:
    if path and os.path.exists(path):
        try:
            with open(path) as f:
                cached = json.load(f)
            if cached.get("run_id") == rid and cached.get("settings", {}).get("steps") == settings.steps:
                return cached
        except (OSError, ValueError):
            pass  # unreadable: measure again
    return None


def _store(out: dict, path: str | None, rid: str, settings: Settings) -> dict:
    out["settings"] = {**asdict(settings), "full_protocol": settings.full_protocol}
    out["run_id"] = rid
    out["commit"] = os.environ.get("ASV_COMMIT") or os.environ.get("SPHBENCH_COMMIT")
    out["env_name"] = os.environ.get("ASV_ENV_NAME")
    if path:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with safeio.atomic_file(path, "w") as f:
            json.dump(out, f)
    return out


def best_label(driver: str) -> str:
    """The record name of a driver's best configuration (``numba-parallel-linear``)."""
    return f"{driver}-{BEST_CONFIG[driver]['hash']}"


def protocol_run(
    driver: str, n: int, settings: Settings | None = None, best: bool = False, threads: int | None = None
) -> dict:
    """One protocol run per (driver, N) per asv run, as a plain dict.

    The first benchmark of an (asv run, driver, N) runs the protocol and stores
    its full record (samples, stages, accuracy metrics, scene, driver info,
    hardware, settings, the machine's load around the run) under asv's results
    folder (:func:`record_path`); the other benchmarks of the same run read that
    record instead of simulating again.  ``{"unavailable": reason}`` where the
    driver cannot run here.  ``best``: the driver's :data:`BEST_CONFIG` (its hash and
    Verlet skin, :func:`~sph_core.bench.protocol.best_scene`) instead of the settings'
    hash.  ``threads``: a Numba driver's thread count for this run
    (``numba.set_num_threads``; the record's ``config`` is then ``"threads"``, its
    ``threads_requested`` the count, and ``driver_info.threads`` what the driver ran on).
    """
    settings = settings or Settings.from_env()
    if best:
        settings = replace(settings, hash=BEST_CONFIG[driver]["hash"])
    label = best_label(driver) if best else driver
    path = record_path(label if threads is None else f"{label}-threads-{threads}", n)

    def label_config(out):
        out["config"] = "best" if best else "thesis"
        if threads is not None:
            out.update(config="threads", threads_requested=threads)

    def make_scene():
        return best_scene(driver, n) if best else thesis_cube(n, hash=settings.hash)

    return _measured(driver, make_scene, settings, path, label_config, threads)


def _measured(driver: str, make_scene, settings: Settings, path: str | None, annotate, threads=None) -> dict:
    """The record at ``path`` if this asv run made it already; else the protocol of
    ``settings`` (steps, warmup, driver options) for ``driver`` on ``make_scene()``, its
    record passed through ``annotate(record)`` (what the caller adds) and stored at
    ``path``; ``{"unavailable": reason}`` where the driver cannot run here.  ``threads``:
    a Numba thread count for the run (None: as it is)."""
    rid = run_id()
    cached = _cached(path, rid, settings)
    if cached is not None:
        return cached
    ok, why = availability(driver, **driver_options(driver, settings))
    if not ok:
        return {"unavailable": why}
    try:
        with _numba_threads(threads):
            result = run_protocol(
                driver,
                make_scene(),
                steps=settings.steps,
                warmup=settings.warmup,
                options=driver_options(driver, settings),
            )
    except DriverUnavailable as exc:
        return {"unavailable": str(exc)}
    out = result.to_dict()
    annotate(out)
    return _store(out, path, rid, settings)


# SPHERIC Test 2 (sph_core.sim.scenes.spheric_test2) in the protocol: the first steps of the
# collapse from rest, at these spacings (m), in the scene's own configuration (its linear
# keys: SPHBENCH_HASH sets the thesis cube's)
SPHERIC_DX = (0.04, 0.02)
SPHERIC_STEPS, SPHERIC_WARMUP = 200, 20


def spheric_run(driver: str, dx: float, settings: Settings | None = None) -> dict:
    """One protocol run of SPHERIC Test 2 at spacing ``dx`` per (asv run, driver, dx), as a
    plain dict (cached as :func:`protocol_run` caches its own): :data:`SPHERIC_STEPS` timed
    steps after :data:`SPHERIC_WARMUP`, every particle (fluid and wall) stepped; the
    record's ``driver_info`` counts them apart (``n_fluid``, ``n_wall``);
    ``wall_s_per_sim_s`` is the mean step over the mean simulated dt of the timed steps,
    i.e. their wall time over the simulated time they covered (the thesis's "real time"
    question: 1 is real time; the mean, as a Verlet list's rebuilds are a few slow steps
    that a median would leave out), and ``fluid_particle_steps_per_s`` the fluid
    particles advanced per wall second (n_fluid over the mean step).  The scene runs as
    its users run it, its own keys included (``scenes.SPHERIC_HASH``)."""
    from sph_core.sim.scenes import spheric_test2

    settings = replace(settings or Settings.from_env(), steps=SPHERIC_STEPS, warmup=SPHERIC_WARMUP)
    scene = spheric_test2(dx=dx)  # the scene's own keys, not the cube's settings.hash

    def real_time(out):
        out["config"] = "spheric-test2"
        samples, dt = out.get("samples_ms"), out.get("sim_dt_mean_s")
        if samples and dt:
            mean_s = float(np.mean(samples)) / 1e3
            out["wall_s_per_sim_s"] = mean_s / dt
            out["fluid_particle_steps_per_s"] = out["driver_info"]["n_fluid"] / mean_s

    path = record_path(f"{driver}-spheric-test2-dx{dx:g}", scene.n)
    return _measured(driver, lambda: scene, settings, path, real_time)


@contextlib.contextmanager
def _numba_threads(threads: int | None):
    """``with _numba_threads(k):`` the Numba parallel regions started from this thread
    run on ``k`` threads, the previous count restored after; ``None``: left as it is."""
    if threads is None:
        yield
        return
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


# The Threads benchmark: THREADS_DRIVER in its best configuration at the protocol's
# largest N, on 1, 2, 4, ... threads and the machine's logical core count
THREAD_COUNTS = (1, 2, 4, 8, 16, 32, 64, 128)


def logical_cores() -> int:
    import psutil

    return psutil.cpu_count(logical=True) or os.cpu_count() or 1


def thread_counts(env=None, cores: int | None = None) -> list:
    """The Threads benchmark's thread counts: ``SPHBENCH_THREADS`` (comma-separated),
    else :data:`THREAD_COUNTS` and this machine's logical core count; those above the
    cores are skipped by :func:`threads_unavailable`, so one list serves every machine."""
    env = os.environ if env is None else env
    raw = env.get("SPHBENCH_THREADS")
    if raw:
        try:
            counts = {int(v) for v in raw.split(",") if v.strip()}
        except ValueError:
            raise ValueError(f"SPHBENCH_THREADS must be comma-separated integers, got {raw!r}") from None
        if not counts or min(counts) < 1:
            raise ValueError(f"SPHBENCH_THREADS: thread counts must be >= 1, got {raw!r}")
        return sorted(counts)
    return sorted({*THREAD_COUNTS, cores or logical_cores()})


def threads_n(settings: Settings, env=None) -> int:
    """The Threads benchmark's particle count: ``SPHBENCH_THREADS_N``, else the largest
    of the settings' (75,000 in the full protocol)."""
    env = os.environ if env is None else env
    raw = env.get("SPHBENCH_THREADS_N")
    if not raw:
        return max(settings.n)
    try:
        return int(raw)
    except ValueError:
        raise ValueError(f"SPHBENCH_THREADS_N must be an integer, got {raw!r}") from None


def check_threads(settings: Settings, env=None) -> None:
    """``ValueError`` (one line, naming the variable) unless the Threads benchmark's
    settings can work here: its thread counts, and its N as :meth:`Settings.check` checks one."""
    thread_counts(env)
    n = threads_n(settings, env)
    if n != max(settings.n):
        try:
            replace(settings, n=(n,), drivers=(THREADS_DRIVER,)).check()
        except ValueError as exc:
            raise ValueError(str(exc).replace("SPHBENCH_N", "SPHBENCH_THREADS_N")) from None


def threads_unavailable(threads: int, settings: Settings, cores: int | None = None, numba_max: int | None = None):
    """Why the Threads benchmark cannot run ``threads`` threads here (None: it can):
    more than the machine's logical cores, more than Numba's ``NUMBA_NUM_THREADS``
    (``numba.set_num_threads`` cannot go above it), or its driver not in the settings."""
    if THREADS_DRIVER not in settings.drivers:
        return f"{THREADS_DRIVER} is not in SPHBENCH_DRIVERS ({', '.join(settings.drivers)})"
    cores = cores or logical_cores()
    if threads > cores:
        return f"{threads} threads: this machine has {cores} logical core{'s' * (cores > 1)}"
    if numba_max is None:
        import numba

        numba_max = numba.config.NUMBA_NUM_THREADS
    if threads > numba_max:
        return f"{threads} threads: NUMBA_NUM_THREADS is {numba_max} here (numba.set_num_threads cannot go above it)"
    return None


def threads_run(threads: int, n: int, settings: Settings | None = None) -> dict:
    """One protocol run of the Threads benchmark (:func:`protocol_run` of
    :data:`THREADS_DRIVER` in its best configuration on ``threads`` threads, cached and
    recorded the same way), or ``{"unavailable": reason}`` (:func:`threads_unavailable`)."""
    settings = settings or Settings.from_env()
    why = threads_unavailable(threads, settings)
    if why is not None:
        return {"unavailable": why}
    return protocol_run(THREADS_DRIVER, n, settings, best=True, threads=threads)


# The peers benchmark: each peer and our best CPU driver on the same scene, the thesis
# cube at h = 2 spacings (the peers' support radius), so N and the neighbours match, at
# half the thesis's step (at h = 2 spacings and dt = 5 ms the thesis model diverges)
OUR_BEST_CPU = "numba-parallel"
PEER_SCENE = {"spacing_factor": 0.5, "dt": 0.0025}
# Our best CPU driver on the peers' scene runs without a Verlet skin: the falling cube moves
# half of BEST_CONFIG's skin (0.2 h) in about two steps of 2.5 ms, so the list is rebuilt
# every other step and the rebuilds cost more than the steps between them save (measured,
# numba-parallel at 75,000, 100 steps, mean ms per step over two alternating rounds: skin 0
# 70.4 / 71.6 and skin 0.4 h 82.5 / 85.0 on one thread; 39.6 / 39.8 and 43.6 / 47.4 on two;
# that was before the search cell by cell, which halved skin 0's step and not the skin's)
PEER_SKIN_H = 0.0


def floor_scene(kind: str, n: int):
    """The particles of asv's Floor benchmark (``sph_core.bench.floor.SCENES``): the
    protocol's best configuration of numba-parallel, or ours on the Peers benchmark's scene
    (the Verlet skin is in the scene; the floor itself is taken at skin 0)."""
    if kind == "protocol":
        return best_scene(OUR_BEST_CPU, n)
    if kind == "peers":
        return best_scene(OUR_BEST_CPU, n, skin_h=PEER_SKIN_H, **PEER_SCENE)
    raise ValueError(f"unknown floor scene {kind!r} (one of: protocol, peers)")


FLOOR_SUFFIX = ".floor"  # JSON like a record, but not one: analysis.load reads *.record


def floor_run(kind: str, n: int, settings: Settings | None = None) -> dict:
    """numba-parallel's step and floor timed alternately on the same states
    (``sph_core.bench.floor.measure_floor``: ``settings.steps`` steps, the first
    ``settings.warmup`` dropped, a floor sample after every ``floor.DEFAULT_EVERY`` kept
    steps) on :func:`floor_scene`, measured once per (asv run, scene, N) and cached like
    :func:`protocol_run`'s records (as ``*.floor``, with the load around the run), so that
    the Floor benchmark's tracks all read one measurement."""
    from sph_core.bench.floor import measure_floor

    settings = settings or Settings.from_env()
    path = record_path(f"floor-{kind}", n, suffix=FLOOR_SUFFIX)
    rid = run_id()
    cached = _cached(path, rid, settings)
    if cached is not None:
        return cached
    out = measure_floor(floor_scene(kind, n), steps=settings.steps, warmup=settings.warmup)
    out.update(floor_scene=kind, hardware=hardware.record())
    return _store(out, path, rid, settings)


def peer_codes(scene: str = "thesis-cube") -> tuple:
    """Our best CPU driver's label and every peer that runs ``scene``."""
    from sph_core.peers import PEERS

    return (best_label(OUR_BEST_CPU), *(name for name, p in PEERS.items() if p.runs(scene)))


# the peers' short timed SPHERIC Test 2 (benchmarks/bench_peers.py PeersSphericTest2): the
# first 50 ms of the collapse at dx 0.04 m, every code at its own time step
PEER_T2_DX = (0.04,)
PEER_T2_T_END = 0.05


def peer_spheric_run(code: str, dx: float, settings: Settings | None = None) -> dict:
    """One short timed SPHERIC Test 2 run per (code, dx) per asv run (cached like
    :func:`protocol_run`): ours is :func:`spheric_run` of numba-parallel (the protocol's
    steps, our scene); a peer runs :data:`PEER_T2_T_END` s, SPlisHSPlasH on our scene at its
    own adaptive step and PySPH its own case (:mod:`sph_core.peers.pysph_peer`), each timed
    by itself (SPlisHSPlasH's SimStep timer; PySPH's steps measured around them), on
    ``SPHBENCH_PEERS_THREADS`` threads (default every core).  ``ms_per_step``,
    ``wall_s_per_sim_s``, ``fluid_particle_steps_per_s``, ``n_fluid``, ``steps``,
    ``threads``, the load around the run."""
    from sph_core.peers import PeerUnavailable, run_peer
    from sph_core.peers import availability as peer_availability

    settings = settings or Settings.from_env()
    if code == best_label(OUR_BEST_CPU):
        run = spheric_run(OUR_BEST_CPU, dx, settings)
        if "unavailable" in run:
            return run
        return {
            **run,
            "code": code,
            "ms_per_step": None if run["diverged"] else run["mean_ms"],
            "n_fluid": run["driver_info"]["n_fluid"],
            "threads": run["driver_info"].get("threads"),
        }
    path = record_path(f"peers-t2-{code}-dx{dx:g}", 0)
    rid = run_id()
    cached = _cached(path, rid, settings)
    if cached is not None:
        return cached
    ok, why = peer_availability(code)
    if not ok:
        return {"unavailable": why}
    from sph_core.machine.loadcheck import Monitor
    from sph_core.sim.scenes import spheric_test2

    scene = spheric_test2(dx=dx)
    monitor = Monitor()
    monitor.before()
    try:
        threads = os.environ.get("SPHBENCH_PEERS_THREADS")
        monitor.start()
        run = run_peer(code, scene, t_end=PEER_T2_T_END, threads=int(threads) if threads else None)
        monitor.stop()
    except PeerUnavailable as exc:
        return {"unavailable": str(exc)}
    monitor.after()
    n_fluid = int(getattr(run, "n", scene.n))
    ms = run.step_total_ms / max(run.steps, 1)
    reason = getattr(run, "reason", None)
    out = {
        "code": code,
        "driver": code,
        "dx": dx,
        "ms_per_step": None if reason else ms,
        "wall_s_per_sim_s": None if reason else run.step_total_ms / 1e3 / max(run.t_sim, 1e-300),
        "fluid_particle_steps_per_s": None if reason else n_fluid / (ms / 1e3),
        "n_fluid": n_fluid,
        "steps": run.steps,
        "t_sim": run.t_sim,
        "threads": run.threads,
        "diverged": reason is not None,
        "divergence": reason,
        "peer": run.record(),
        "hardware": hardware.record(),
        "load": monitor.record(),
    }
    return _store(out, path, rid, settings)


def peer_run(code: str, n: int, settings: Settings | None = None) -> dict:
    """One run of the peers benchmark per (code, N) per asv run (cached like
    :func:`protocol_run`): a peer with its own per-step timer (mean over every step,
    ``settings.steps`` fixed steps), or our best CPU driver under the protocol (samples
    after the warm-up), on ``thesis_cube(n, **PEER_SCENE)``.  ``ms_per_step``,
    ``neighbours_mean``, ``steps``, ``threads``, the scene, the hardware record and the
    machine's load around the run (``load``, :mod:`sph_core.machine.loadcheck`)."""
    from sph_core.peers import PeerUnavailable, run_peer
    from sph_core.peers import availability as peer_availability

    settings = settings or Settings.from_env()
    path = record_path(f"peers-{code}", n)
    rid = run_id()
    cached = _cached(path, rid, settings)
    if cached is not None:
        return cached
    if code == best_label(OUR_BEST_CPU):
        scene = best_scene(OUR_BEST_CPU, n, skin_h=PEER_SKIN_H, **PEER_SCENE)
        result = run_protocol(OUR_BEST_CPU, scene, steps=settings.steps, warmup=settings.warmup)
        out = result.to_dict()
        out.update(
            code=code,
            ms_per_step=None if result.diverged else out["mean_ms"],
            timer="sphbench protocol: mean of the steps after the warm-up",
            threads=result.driver_info.get("threads"),
        )
        return _store(out, path, rid, settings)
    ok, why = peer_availability(code)
    if not ok:
        return {"unavailable": why}
    scene = thesis_cube(n, **PEER_SCENE)
    from sph_core.machine.loadcheck import Monitor

    monitor = Monitor()  # the load around the peer's run, as run_protocol records it
    monitor.before()
    try:
        threads = os.environ.get("SPHBENCH_PEERS_THREADS")
        monitor.start()
        run = run_peer(code, scene, steps=settings.steps, threads=int(threads) if threads else None)
        monitor.stop()
    except PeerUnavailable as exc:
        return {"unavailable": str(exc)}
    monitor.after()
    from sph_core.peers.splishsplash import judged
    from sph_core.sim.diagnostics import divergence, metrics

    final = judged(scene, run.final)[::-1]  # (state, scene) as the detectors take them
    reason = divergence(*final)
    out = {
        "code": code,
        "driver": code,
        "n": n,
        "ms_per_step": None if reason else run.ms_per_step,
        "timer": "SPlisHSPlasH's own SimStep timer: mean over every step",
        "steps": run.steps,
        "warmup": 0,
        "threads": run.threads,
        "neighbours_mean": run.neighbours_mean(),
        "diverged": reason is not None,
        "divergence": reason,
        "peer": run.record(),
        "scene": scene.to_dict(),
        "final": metrics(*final) if reason is None else {},
        "hardware": hardware.record(),
        "load": monitor.record(),
    }
    return _store(out, path, rid, settings)


def taichi_arch_extra(arch: str, backend: dict) -> str:
    """The machine's Taichi arch as asv records it: what the Taichi drivers will run on."""
    if arch == "cpu":
        return "x64 (Taichi CPU backend, no GPU)"
    label = backend.get("label") or f"taichi/{arch}"
    return label[len("taichi/") :] + ("" if backend.get("is_gpu") else ", not a GPU")


def machine_extras() -> dict:
    """What asv's machine.json lacks: GPU, its driver, Taichi arch (labelled software
    on a software Vulkan device), the Vulkan devices, Numba threading."""
    from sph_core.machine import devices

    rec = hardware.record(probe_taichi=True)
    gpus = rec["gpus"]
    from sph_core.sim.drivers.taichi_gpu import resolve_arch

    try:
        used = resolve_arch(os.environ.get("SPHBENCH_TAICHI_ARCH", "auto"))
        arch = taichi_arch_extra(used, devices.taichi_backend(used))
    except DriverUnavailable as exc:
        arch = f"unavailable ({exc})"
    vulkan = (
        "; ".join(
            f"{d['name']} [{d['type']}" + (f", {d['driver']}" if d.get("driver") else "") + "]"
            for d in rec["vulkan_devices"]
        )
        or "none"
    )
    import numba

    @numba.njit(parallel=True)
    def _touch(a):  # the threading layer is chosen on the first parallel call
        for i in numba.prange(a.shape[0]):
            a[i] = i

    import numpy as np

    _touch(np.zeros(4))
    return {
        "gpu": "; ".join(g["name"] for g in gpus) or "none",
        "gpu_memory": "; ".join(g["memory"] for g in gpus) or "none",
        "gpu_driver": "; ".join(g["driver_version"] for g in gpus) or "none",
        "taichi_arch": arch,
        "vulkan_devices": vulkan,
        "numba_threading_layer": str(numba.threading_layer()),
        "numba_threads": str(numba.get_num_threads()),
        "cpu_model": rec["cpu"],
    }


# ------------------------------------------------------------------ machine identity
# A machine name's results folder is bound to the hardware that made its results: asv
# rewrites <results>/<name>/machine.json on every run under that name, so a second
# machine with the same name (cloud VMs, containers and CI runners share hostnames)
# would relabel the first one's results.  `make bench-machine` refuses it instead.
HOME_MACHINE_FILE = "~/.asv-machine.json"

# A machine name is one folder of the results (<results>/<name>/) and an argument of
# `asv machine`/`asv run`: one path component of these characters, starting with a letter
# or digit (so never ".", "..", an option such as "-h", a space or a separator)
MACHINE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
MACHINE_NAME_MAX = 100  # characters: room for suggest_name's suffixes under a 255-byte file name
MACHINE_CHARS = "letters, digits, '.', '_' and '-', starting with a letter or digit"


def machine_name(name, what: str = "MACHINE") -> str:
    """``name`` if it is a safe machine name (:data:`MACHINE_NAME`, at most
    :data:`MACHINE_NAME_MAX` characters), else ``ValueError`` naming it (``what``: the
    variable it came from) and the characters allowed; nothing is registered then."""
    text = str(name)
    if not MACHINE_NAME.fullmatch(text) or len(text) > MACHINE_NAME_MAX:
        shown = safeio.show(text if len(text) <= 60 else text[:60] + "...")
        raise ValueError(
            f"{what} {shown!r} is not a machine name: it must be one folder name of {MACHINE_CHARS}, "
            f"at most {MACHINE_NAME_MAX} characters ({len(text)} given); give e.g. {what}=my-machine"
        )
    return text


def _slug(text: str) -> str:
    return "-".join(re.findall(r"[a-z0-9]+", text.casefold()))


def cpu_slug(cpu) -> str:
    """A short name part for a CPU model: vendor, family and model number
    (``AMD EPYC 7763 64-Core Processor`` -> ``amd-epyc-7763``)."""
    text = re.sub(r"\((?:r|tm|c)\)", " ", str(cpu or ""), flags=re.I)
    text = re.split(r"@|\bwith\b", text, maxsplit=1)[0]
    text = re.sub(r"\b(?:\d+-core|cpu|processor)\b", " ", text, flags=re.I)
    return "-".join(_slug(text).split("-")[:4]) or "unknown-cpu"


def suggest_name(name: str, current: dict, differ=("cpu",), taken=None) -> str:
    """A machine name for ``current`` derived from ``name`` and its hardware: the CPU slug,
    then as much of cores, RAM and GPU as it takes to name the first of ``differ`` (fields of
    :data:`sph_core.machine.hardware.IDENTITY_FIELDS`), then a number, until a name is free or
    bound to the same hardware (``taken(name)``: that name's stored identities)."""
    parts = [cpu_slug(current.get("cpu"))]
    if current.get("cores") is not None:
        parts.append(f"{current['cores']}c")
    if current.get("ram_gib") is not None:
        parts.append(f"{current['ram_gib']:.0f}gb")
    if current.get("gpu") and current["gpu"] != "none":
        parts.append(_slug(current["gpu"].split(";")[0])[:24].strip("-") or "gpu")
    elif "gpu" in differ:
        parts.append("nogpu")
    order = ("cpu", "cores", "ram_gib", "gpu")
    first = min([order.index(f) for f in differ if f in order] or [0])
    candidates = [f"{name}-{'-'.join(parts[:k])}" for k in range(min(first + 1, len(parts)), len(parts) + 1)]
    candidates += [f"{candidates[-1]}-{i}" for i in range(2, 100)]

    def free(candidate):
        return not any(hardware.identity_differences(s, current) for _, s in (taken or (lambda _: []))(candidate))

    return next((c for c in candidates if free(c)), candidates[-1])


def check_identity(name: str, stored: dict, current: dict, source: str = "the stored record", taken=None) -> None:
    """``ValueError`` (one line: both machines, what differs, a free ``MACHINE=`` name) when
    ``current`` is not the hardware ``stored`` for machine ``name`` (identities as
    :func:`sph_core.machine.hardware.identity`: CPU model, cores, RAM within
    :data:`sph_core.machine.hardware.RAM_TOLERANCE`, GPU)."""
    differ = hardware.identity_differences(stored, current)
    if not differ:
        return
    what = ", ".join(hardware.IDENTITY_FIELDS[f] for f in differ) + (" differs" if len(differ) == 1 else " differ")
    suggestion = suggest_name(name, current, differ, taken)
    raise ValueError(
        f"machine name {name!r} belongs to other hardware: {source} has {hardware.describe(stored)}; "
        f"this machine has {hardware.describe(current)} ({what}); results under one name "
        f"must come from one machine, so nothing was registered: run again with MACHINE={suggestion}"
    )


def _read_json(path: str):
    try:
        with open(path) as f:
            return json.load(f)
    except ValueError as exc:
        raise ValueError(f"{path}: not JSON ({exc}); fix or delete it") from None


def stored_identities(name: str, results: str | None, home_file: str) -> list:
    """(source, identity) of every record of machine ``name``: ``<results>/<name>/machine.json``
    and its entry in ``home_file`` (asv's ~/.asv-machine.json), where they exist."""
    out = []
    if results:
        path = os.path.join(results, name, "machine.json")
        if os.path.exists(path):
            entry = _read_json(path)
            if not isinstance(entry, dict):
                raise ValueError(f"{path}: not a JSON object; fix or delete it")
            out.append((path, hardware.machine_identity(entry)))
    if os.path.exists(home_file):
        data = _read_json(home_file)
        if not isinstance(data, dict):
            raise ValueError(f"{home_file}: not a JSON object; fix or delete it")
        if isinstance(data.get(name), dict):
            out.append((f"{home_file} [{name!r}]", hardware.machine_identity(data[name])))
    return out


def check_machine(name: str, results: str | None, home_file: str, current: dict | None = None) -> None:
    """:func:`check_identity` of this machine (``current``: :func:`sph_core.machine.hardware.current_identity`)
    against every stored record of ``name`` (:func:`stored_identities`)."""
    current = hardware.current_identity() if current is None else current
    for source, stored in stored_identities(name, results, home_file):
        check_identity(name, stored, current, source, taken=lambda n: stored_identities(n, results, home_file))


def register_machine(machine: str | None = None, asv: str | None = None, results: str | None = None) -> dict:
    """``asv machine --yes`` plus :func:`machine_extras` merged into ~/.asv-machine.json,
    after :func:`check_machine` (``ValueError`` where the name belongs to other hardware;
    nothing is written then).  ``results``: the asv results folder
    (default ``SPHBENCH_RESULTS_DIR``, else asv.conf.json's in the current folder)."""
    import shutil
    import sys

    given = machine is not None
    name = machine_name(
        machine if given else platform.node(), "MACHINE" if given else "the host name (MACHINE's default)"
    )
    path = os.path.expanduser(HOME_MACHINE_FILE)
    results = results or os.environ.get("SPHBENCH_RESULTS_DIR") or results_dir(os.getcwd())
    check_machine(name, results, path)
    asv = asv or shutil.which("asv", path=os.path.dirname(sys.executable)) or "asv"
    cmd = [asv, "machine", "--yes"] + (["--machine", name] if given else [])
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(path) as f:
        try:
            data = json.load(f)
        except ValueError as exc:
            raise ValueError(f"{path}: not JSON ({exc}); fix or delete it") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a JSON object; fix or delete it")
    extras = machine_extras()
    entry = data.setdefault(name, {})
    # `asv machine --yes` records nothing for a name it has not seen: asv's own defaults
    # (os, arch, cpu, num_cpu, ram) where missing, so every machine file has them
    try:
        from asv.machine import Machine

        for key, value in Machine.get_defaults().items():
            if key != "machine":
                entry.setdefault(key, value)
    except Exception:  # noqa: BLE001 - asv internals may change: the extras still go in
        pass
    entry["machine"] = name
    entry.update(extras)
    with safeio.atomic_file(path, "w") as f:
        json.dump(data, f, indent=4)
    return {name: data[name]}


def main(argv=None) -> int:
    """``python -m benchmarks.common [MACHINE]`` (``make bench-machine``): check the
    SPHBENCH_* settings and that the name is free or bound to this hardware
    (:func:`check_machine`), then register the machine; one line and exit 2 on a failure."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    try:
        check_threads(Settings.from_env().check())
        print(json.dumps(register_machine(argv[0] if argv else None), indent=2))
    except subprocess.CalledProcessError as exc:
        print(f"benchmarks.common: `{' '.join(exc.cmd)}` failed (exit {exc.returncode})", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"benchmarks.common: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
