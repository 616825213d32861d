"""Driver registry: every backend by name, whether it can run here, and why not."""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from sph_core.sim.drivers.base import Driver, DriverUnavailable, State
from sph_core.sim.scene import Scene

__all__ = ["Driver", "DriverUnavailable", "State", "DRIVERS", "make_driver", "availability"]


@dataclass(frozen=True)
class _Entry:
    module: str  # relative to this package, so the registry does not name where it lives
    cls: str
    kind: str  # "cpu" or "gpu": which thesis table the driver belongs to


DRIVERS: dict[str, _Entry] = {
    "numba-serial": _Entry(".numba_cpu", "NumbaSerial", "cpu"),
    "numba-parallel": _Entry(".numba_cpu", "NumbaParallel", "cpu"),
    "taichi-hostsort": _Entry(".taichi_gpu", "TaichiHostSort", "gpu"),
    "taichi": _Entry(".taichi_gpu", "TaichiDevice", "gpu"),
}


def _class(name: str):
    if name not in DRIVERS:
        raise ValueError(f"unknown driver {name!r}; choose from {', '.join(DRIVERS)}")
    entry = DRIVERS[name]
    try:
        module = importlib.import_module(entry.module, __package__)
    except ImportError as exc:
        raise DriverUnavailable(f"{name}: cannot import {entry.module}: {exc}") from exc
    return getattr(module, entry.cls)


def availability(name: str, **options) -> tuple[bool, str]:
    """(available, reason) for a driver on this machine, without building one."""
    try:
        cls = _class(name)
    except DriverUnavailable as exc:
        return False, str(exc)
    probe = getattr(cls, "available", None)
    if probe is None:
        return True, "available"
    return probe(**options)


def make_driver(name: str, scene: Scene, **options) -> Driver:
    """Build, allocate and compile driver ``name`` for ``scene``.

    Raises ``ValueError`` for an unknown name or bad option and
    :class:`DriverUnavailable` when the backend cannot run here.
    """
    return _class(name)(scene, **options)
