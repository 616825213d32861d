"""The driver interface every backend implements (see DESIGN.md)."""

from __future__ import annotations

import abc
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sph_core.sim import physics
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

    @abc.abstractmethod
    def state(self) -> State:
        """The current state; rho and p are evaluated for the returned x."""

    @abc.abstractmethod
    def neighbours_mean(self) -> float:
        """Mean number of neighbours (0 < r < h) per particle in the last density pass."""

    def info(self) -> dict:
        """What ran: driver, backend, arch actually used, precision, threads."""
        return {"driver": self.name, "precision": self.scene.precision, "hash": self.scene.hash}

    def warm_up(self) -> None:
        """Compile everything a step needs, outside any clock, without changing the state."""
        saved = self.state()
        self.step(1)
        self.sync()
        self.set_state(saved.x, saved.v, saved.rho)
        self.steps_done = 0
        self.time = 0.0
        self.last_dt = self.scene.dt

    @abc.abstractmethod
    def set_state(self, x: np.ndarray, v: np.ndarray, rho: np.ndarray | None = None) -> None:
        """Replace positions and velocities (particle order), and the density where the
        model carries it (continuity; default: the scene's initial density for x)."""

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
