"""The driver interface every backend implements (see DESIGN.md)."""

from __future__ import annotations

import abc
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sph_core.sim import model as _model
from sph_core.sim import physics
from sph_core.sim import walls as _walls
from sph_core.sim.scene import Scene


@dataclass
class State:
    """A snapshot in particle order: positions, velocities, and density and
    pressure evaluated at those positions (NumPy arrays in the driver's precision)."""

    x: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    p: np.ndarray


def in_particle_order(ids: np.ndarray, *arrays: np.ndarray) -> list[np.ndarray]:
    """Arrays stored in sorted slots (``ids[s]`` = particle in slot s) back in particle order."""
    out = []
    for a in arrays:
        b = np.empty_like(a)
        b[ids] = a
        out.append(b)
    return out


class DriverUnavailable(RuntimeError):
    """This driver (or the requested backend) cannot run on this machine."""


class Driver(abc.ABC):
    """One SPH backend.

    ``make_driver(name, scene)`` validates, allocates and compiles; ``step(n)``
    advances n steps (asynchronously on a GPU); ``sync()`` waits for the
    device; ``state()`` returns a :class:`State`; ``info()`` says what really
    ran (backend, arch, precision, threads).

    A step is a fixed sequence of named *stages* (``grid``, ``density``,
    ``forces``, ``integrate``); ``step`` runs them in order, and the protocol
    can time them one by one.

    Particles: the scene's ``n`` fluid particles, then (a boundary made of particles,
    flag ``PARTICLE_WALLS``) its fixed wall particles (:func:`sph_core.sim.walls.of_scene`):
    ``n_total = n_fluid + n_wall`` in every array of a backend.  :meth:`state` is the
    fluid's, :meth:`wall_state` the walls'; a backend implements :meth:`_state_all` and
    :meth:`_set_all` over all of them, particle ids ``>= n_fluid`` being walls.
    """

    name: ClassVar[str]
    description: ClassVar[str] = ""

    def __init__(self, scene: Scene):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene must be a Scene, got {type(scene).__name__}")
        self.scene = scene
        self.steps_done = 0
        self.time = 0.0  # simulated seconds
        self.last_dt = scene.dt
        self.wall_x = _walls.of_scene(scene)
        self.n_fluid = scene.n
        self.n_wall = len(self.wall_x)
        self.n_total = self.n_fluid + self.n_wall
        self.continuity = _model.resolve(scene).flag("CONTINUITY")

    # ---------------------------------------------- time-dependent parameters
    def gravity_now(self) -> tuple[float, float, float]:
        """Gravity at the current simulated time (physics.gravity_at)."""
        return physics.gravity_at(self.scene, self.time)

    def dt_now(self, v_max: float, a_max: float) -> float:
        """This step's dt (physics.step_dt)."""
        return physics.step_dt(self.scene, v_max, a_max)

    def _advance_clock(self, dt: float) -> None:
        self.time += dt
        self.last_dt = dt

    # ------------------------------------------------------------ interface
    def stages(self) -> list[tuple[str, Callable[[], None]]]:
        """The stages of one step, in order, as (name, callable) pairs."""
        return [
            ("grid", self._grid),
            ("density", self._density),
            ("forces", self._forces),
            ("integrate", self._integrate),
        ]

    @abc.abstractmethod
    def _grid(self) -> None:
        """Cell keys, sort, cell table."""

    @abc.abstractmethod
    def _density(self) -> None:
        """Density and pressure."""

    @abc.abstractmethod
    def _forces(self) -> None:
        """Accelerations (gravity, pressure, viscosity)."""

    @abc.abstractmethod
    def _integrate(self) -> None:
        """Symplectic Euler, box collisions, the clock."""

    def step(self, n: int = 1) -> None:
        """Advance ``n`` time steps (asynchronous on a device: call :meth:`sync`)."""
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        stages = self.stages()
        for _ in range(n):
            for _name, run in stages:
                run()
            self.steps_done += 1

    def sync(self) -> None:
        """Wait for queued device work (no-op on the CPU)."""

    def state(self) -> State:
        """The fluid's current state (particle order); rho and p are evaluated for the
        returned x."""
        return self.states()[0]

    def wall_state(self) -> State:
        """The wall particles' current state (their fixed x, zero v, density, pressure);
        empty arrays where the walls are not particles."""
        return self.states()[1]

    def states(self) -> tuple[State, State]:
        """(:meth:`state`, :meth:`wall_state`) from one evaluation."""
        s = self._state_all()
        n = self.n_fluid
        return State(s.x[:n], s.v[:n], s.rho[:n], s.p[:n]), State(s.x[n:], s.v[n:], s.rho[n:], s.p[n:])

    @abc.abstractmethod
    def _state_all(self) -> State:
        """Every particle's state (fluid, then walls; particle order), rho and p evaluated
        for x."""

    @abc.abstractmethod
    def neighbours_mean(self) -> float:
        """Mean number of neighbours (0 < r < h) per particle in the last density pass."""

    def info(self) -> dict:
        """What ran: driver, backend, arch actually used, precision, threads, and the
        particles (``n_fluid``, ``n_wall``: fixed wall particles, 0 unless the walls are
        particles)."""
        return {
            "driver": self.name,
            "precision": self.scene.precision,
            "hash": self.scene.hash,
            "n_fluid": self.n_fluid,
            "n_wall": self.n_wall,
        }

    def warm_up(self) -> None:
        """Compile everything a step needs, outside any clock, without changing the state."""
        saved, walls = self.states()
        self.step(1)
        self.sync()
        self.set_state(saved.x, saved.v, saved.rho, walls.rho)
        self.steps_done = 0
        self.time = 0.0
        self.last_dt = self.scene.dt

    def set_state(self, x: np.ndarray, v: np.ndarray, rho=None, wall_rho=None) -> None:
        """Replace the fluid's positions and velocities (particle order, shape (n, 3)), and
        the densities where the model carries them (continuity): the fluid's ``rho``
        (default: the scene's initial density for x, :func:`~sph_core.sim.physics.initial_density`)
        and the wall particles' ``wall_rho`` (default:
        :func:`~sph_core.sim.physics.wall_density`).  The walls stay where they are."""
        x = np.asarray(x, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        for name, a in (("x", x), ("v", v)):
            if a.shape != (self.n_fluid, 3):
                raise ValueError(f"{name} must have shape ({self.n_fluid}, 3), got {a.shape}")
        rho_all = None
        if self.continuity:
            rho = physics.initial_density(self.scene, x) if rho is None else np.asarray(rho, np.float64)
            if wall_rho is None:
                wall_rho = physics.wall_density(self.scene, x, self.wall_x)
            wall_rho = np.asarray(wall_rho, np.float64)
            for name, a, n in (("rho", rho, self.n_fluid), ("wall_rho", wall_rho, self.n_wall)):
                if a.shape != (n,):
                    raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
            rho_all = np.concatenate([rho, wall_rho])
        self._set_all(np.concatenate([x, self.wall_x]), np.concatenate([v, np.zeros_like(self.wall_x)]), rho_all)

    @abc.abstractmethod
    def _set_all(self, x: np.ndarray, v: np.ndarray, rho: np.ndarray | None) -> None:
        """Replace every particle's position and velocity (float64, shape (n_total, 3),
        fluid then walls) and, with continuity density, its density (else None: the
        density pass fills it)."""

    def timed_stages(self) -> dict[str, float]:
        """Run one step stage by stage with a sync after each; seconds per stage."""
        out = {}
        for name, run in self.stages():
            self.sync()
            t0 = time.perf_counter()
            run()
            self.sync()
            out[name] = time.perf_counter() - t0
        self.steps_done += 1
        return out
